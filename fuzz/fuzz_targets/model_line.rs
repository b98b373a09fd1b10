//! One input line of `puma-plant model`: an answer or an error message, never a panic, and
//! every number in an answer finite.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(line) = std::str::from_utf8(data) else { return };
    let dynamics = plant::Dynamics::puma560();
    if let Ok(answer) = emulator::model_tool::answer_line(&dynamics, line) {
        assert!(answer.tau.iter().chain(&answer.tau_rigid).chain(&answer.gravity).all(|x| x.is_finite()));
    }
});
