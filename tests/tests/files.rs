//! Files the way a `/tmp` race does not want them: outputs refuse a planted link, an output
//! folder of another user or one others can write is refused, private files are 0600, a
//! crafted checkpoint or snapshot is refused naming the field, and unbounded or blocking inputs
//! (`/dev/zero`, a FIFO) and overflowing numbers are refused at once. Run as root (CI is), with
//! user `nobody` for the other user; they fail, never skip, without root.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use system_tests::{bin, namespace, out_dir, take_turn};

/// Runs `program` with `args`, killed after 20 s; its output and how long it took.
fn run(program: &Path, args: &[&str]) -> (Output, Duration) {
    let started = Instant::now();
    let child = Command::new("timeout").arg("20").arg(program).args(args).output().expect("timeout runs");
    (child, started.elapsed())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn chown_to_nobody(path: &Path) {
    // SAFETY: geteuid has no preconditions.
    assert_eq!(unsafe { libc::geteuid() }, 0, "this test runs as root (CI does), to act as another user");
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: a valid C string naming a path the test made.
    assert_eq!(unsafe { libc::lchown(c.as_ptr(), 65534, 65534) }, 0, "chown to nobody");
}

#[test]
fn unbounded_or_blocking_inputs_and_overflowing_numbers_are_refused_at_once() {
    let out = out_dir("inputs");
    let fifo = out.join("scenario.fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid C string.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let o = out.join("o").to_str().unwrap().to_owned();
    for (input, says) in [("/dev/zero", "a device, not a regular file"), (fifo.to_str().unwrap(), "a FIFO")] {
        let (r, took) = run(&bin("puma-sim"), &["run", input, "--out", &o]);
        assert!(!r.status.success() && stderr(&r).contains(says), "{input}: {}", stderr(&r));
        assert!(stderr(&r).contains(input), "names the file: {}", stderr(&r));
        assert!(took < Duration::from_secs(1), "{input} refused in {took:?}");
        eprintln!("puma-sim run {input}: refused in {took:?}: {}", stderr(&r).trim());
    }
    let big = out.join("big.toml");
    std::fs::write(&big, vec![b'#'; (scenario::MAX_SCENARIO_BYTES + 1) as usize]).unwrap();
    let (r, _) = run(&bin("puma-sim"), &["run", big.to_str().unwrap(), "--out", &o]);
    assert!(
        !r.status.success() && stderr(&r).contains("larger than the 1048576 bytes allowed"),
        "{}",
        stderr(&r)
    );
    for (flag, value) in [("--offset-us", "18446744073709552"), ("--extra-load-us", "18446744073709552")] {
        let (r, took) = run(&bin("puma-controller"), &["run", "--ns", &namespace("overflow"), flag, value]);
        assert!(!r.status.success() && stderr(&r).contains(flag), "{flag}: {}", stderr(&r));
        assert!(stderr(&r).contains("not in 0..=1000000"), "{flag}: {}", stderr(&r));
        assert!(took < Duration::from_secs(1), "{flag} refused in {took:?}");
    }
}

#[test]
fn an_output_folder_of_another_user_or_one_others_can_write_is_refused() {
    let _turn = take_turn();
    let out = out_dir("foreign-out");
    let theirs = out.join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    chown_to_nobody(&theirs);
    let (r, _) = run(&bin("puma-sim"), &["run", "A", "--duration", "0.1", "--out", theirs.to_str().unwrap()]);
    assert!(!r.status.success() && stderr(&r).contains("owned by uid 65534"), "{}", stderr(&r));
    assert_eq!(std::fs::read_dir(&theirs).unwrap().count(), 0, "nothing written into it");
    let open = out.join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let (r, _) = run(&bin("puma-sim"), &["run", "A", "--duration", "0.1", "--out", open.to_str().unwrap()]);
    assert!(!r.status.success() && stderr(&r).contains("mode 777"), "{}", stderr(&r));
    // A new one is made owner-only.
    let new = out.join("new");
    let (r, _) = run(&bin("puma-sim"), &["run", "A", "--duration", "0.1", "--out", new.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(std::fs::metadata(&new).unwrap().mode() & 0o777, 0o700);
}

#[test]
fn a_link_planted_in_an_output_folder_is_not_followed() {
    let _turn = take_turn();
    let out = out_dir("planted");
    let victim = out.join("victim");
    std::fs::write(&victim, b"precious").unwrap();
    let run_dir = out.join("run");
    std::fs::create_dir(&run_dir).unwrap();
    std::fs::set_permissions(&run_dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    std::os::unix::fs::symlink(&victim, run_dir.join("summary.json")).unwrap();
    let (r, _) =
        run(&bin("puma-sim"), &["run", "A", "--duration", "0.1", "--out", run_dir.to_str().unwrap()]);
    assert!(!r.status.success(), "{}", stderr(&r));
    assert!(stderr(&r).contains("summary.json: a symbolic link, refused"), "{}", stderr(&r));
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious", "the link's target is untouched");
}

#[test]
fn a_crafted_checkpoint_is_refused_naming_the_field() {
    let _turn = take_turn();
    let out = out_dir("crafted");
    let scenario = scenario::Scenario::<plant::PlantConfig>::load("A", &[]).unwrap();
    let q0: [f64; 3] = scenario.plant.q0.into();
    let good = emulator::checkpoint::Checkpoint {
        ticks: 1000,
        time_s: 1.0,
        q: q0,
        qd: [0.0; 3],
        braked: 0,
        estop: false,
        limits: plant::LimitTrips::default(),
    };
    // Scenario A has joint 2's and 3's end stops on.
    let crafted = [
        ("resume q2", emulator::checkpoint::Checkpoint { q: [q0[0], 5.0, q0[2]], ..good }),
        (
            "resume ticks",
            emulator::checkpoint::Checkpoint { ticks: 1 << 60, time_s: (1u64 << 60) as f64 * 1e-3, ..good },
        ),
        ("resume time_s", emulator::checkpoint::Checkpoint { time_s: 1e6, ..good }),
    ];
    for (field, c) in crafted {
        let path = out.join("crafted.checkpoint");
        emulator::checkpoint::CheckpointFile::create(&path).unwrap().write(&c);
        assert_eq!(std::fs::metadata(&path).unwrap().mode() & 0o777, 0o600, "private");
        let args = [
            "run",
            "--scenario",
            "A",
            "--ns",
            &namespace("crafted"),
            "--lockstep",
            "--checkpoint",
            path.to_str().unwrap(),
            "--resume",
            "--duration",
            "0.1",
        ];
        let (r, took) = run(&bin("puma-plant"), &args);
        assert!(!r.status.success() && stderr(&r).contains(field), "{field}: {}", stderr(&r));
        assert!(took < Duration::from_secs(5));
    }
    // A checkpoint another user could have written is not read: the plant does not resume
    // from it, and starts e-stopped, since the latch it may hold is unknown.
    let path = out.join("theirs.checkpoint");
    emulator::checkpoint::CheckpointFile::create(&path).unwrap().write(&good);
    chown_to_nobody(&path);
    assert!(matches!(
        emulator::checkpoint::CheckpointFile::read(&path),
        Err(emulator::checkpoint::CheckpointError::File(safefile::FileError::ForeignOwner {
            owner: 65534,
            ..
        }))
    ));
}

#[test]
fn a_snapshot_beyond_the_drives_bound_is_refused_naming_the_field() {
    let scenario = scenario::Scenario::<plant::PlantConfig>::load("D", &[]).unwrap();
    let controller = afc::Controller::new(scenario.controller).unwrap();
    let mut s = controller.snapshot();
    assert!(controller::restore::check_bounds(&s, Some([40.0; 3])).is_ok());
    s.theta[1][4] = 40.0 * 1000.0 * 1.01;
    let e = controller::restore::check_bounds(&s, Some([40.0; 3])).unwrap_err();
    assert_eq!((e.field, e.joint), ("theta[4]", 2), "{e}");
    assert!(e.to_string().contains("theta[4] (joint 2)"), "{e}");
    // The bound is the drive's own acceptance bound.
    assert_eq!(controller::restore::MAX_EFFORT_FACTOR, plant::drive::ABSURD_FACTOR);
}
