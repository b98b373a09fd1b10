//! The scenario parser on arbitrary text, with and without an override: it must return a
//! scenario or an error, never panic or hang.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = scenario::Scenario::<plant::PlantConfig>::parse("fuzz.toml", text, &[]);
    // The first line, used as an override, exercises the key=value path too.
    if let Some(line) = text.lines().next() {
        let _ = scenario::Scenario::<plant::PlantConfig>::parse("fuzz.toml", include_str!("../../scenarios/D.toml"), &[line.to_owned()]);
    }
});
