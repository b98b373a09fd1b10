//! Helpers for the trio's tests: the workspace's binaries, a namespace per test, and child
//! processes that are always reaped (a watchdog kills what outlives its time).

#![warn(missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The folder of the workspace's binaries (`target/<profile>`), next to the test executable.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent().and_then(|deps| deps.parent()).expect("target/<profile>/deps/<test>").to_path_buf()
}

/// A binary of the workspace, by name; panics with a hint when it is not built.
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(path.exists(), "{} is not built: run `cargo build --release` (or `./test.sh`)", path.display());
    path
}

/// The repository's root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the repository").to_path_buf()
}

/// `run.sh`, once what it builds is built: the launcher, then the trio as the launcher builds
/// it (`launcher::trio_build`), once per test binary. A build on a fresh 2-core machine takes
/// minutes, and has no deadline here; a test's deadlines on `run.sh` then count only its run
/// (cargo's own check of a fresh build takes a second or two). Panics when a build fails.
pub fn run_sh() -> PathBuf {
    static BUILT: std::sync::Once = std::sync::Once::new();
    BUILT.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let launcher = ["build", "--release", "-q", "-p", "launcher"];
        for args in [&launcher[..], &launcher::trio_build(false)] {
            let status = Command::new(&cargo).args(args).current_dir(repo_root()).status();
            assert!(status.is_ok_and(|s| s.success()), "cargo {} failed", args.join(" "));
        }
    });
    repo_root().join("run.sh")
}

/// The tests of one test binary take turns: a trio keeps both cores busy, which would starve a
/// real-time run beside it on a 2-core machine (cargo runs the test binaries one after another).
pub fn take_turn() -> std::sync::MutexGuard<'static, ()> {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE_AT_A_TIME.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// What each process of a trio gets besides `--ns` and `--out`.
#[derive(Debug, Clone, Copy, Default)]
pub struct TrioArgs<'a> {
    /// The monitor's.
    pub monitor: &'a [&'a str],
    /// The plant's and the controller's (`--lockstep`, `--duration`).
    pub loops: &'a [&'a str],
    /// The controller's only.
    pub controller: &'a [&'a str],
}

/// Starts monitor, plant and controller on `ns`, the monitor first and ready; `plant` is the
/// plant's program and its leading arguments (`puma-plant run`, or the C bridge). Their logs go
/// to `<out>/<name>.log`; returns them in that order.
pub fn start_trio(
    ns: &str,
    out: &std::path::Path,
    plant: (PathBuf, &[&str]),
    args: TrioArgs,
) -> (Proc, Proc, Proc) {
    let o = out.to_str().expect("a UTF-8 path");
    let common = ["--ns", ns, "--out", o];
    let with = |first: &[&str], rest: &[&[&str]]| -> Vec<String> {
        first.iter().chain(&common).chain(rest.iter().flat_map(|r| r.iter())).map(|s| s.to_string()).collect()
    };
    let start = |name: &str, program: &PathBuf, args: Vec<String>| {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        Proc::start(name, program, &args, &out.join(format!("{name}.log")))
    };
    let mut monitor = start("monitor", &bin("puma-monitor"), with(&[], &[&["--quiet"], args.monitor]));
    monitor.wait_ready(Duration::from_secs(20));
    let plant = start("plant", &plant.0, with(plant.1, &[args.loops]));
    let controller =
        start("controller", &bin("puma-controller"), with(&["run"], &[args.loops, args.controller]));
    (monitor, plant, controller)
}

/// A system test's start: its turn ([`take_turn`]), and a namespace and an output folder of its
/// own, both named after `test`.
pub fn begin(test: &str) -> (std::sync::MutexGuard<'static, ()>, String, OutDir) {
    (take_turn(), namespace(test), out_dir(test))
}

/// A namespace no other test (or run) uses.
pub fn namespace(test: &str) -> String {
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    format!("t{}-{test}-{nanos}", std::process::id())
}

/// A fresh output folder under the system's temporary folder ([`out_dir`]), removed with the
/// `.stderr` file a test may keep beside it when the test ends, unless it is failing: then both
/// stay for a look, and the failure's output names the folder.
#[derive(Debug)]
pub struct OutDir(PathBuf);

impl std::ops::Deref for OutDir {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for OutDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept {} for a look", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
        let _ = std::fs::remove_file(self.0.with_extension("stderr"));
    }
}

/// A fresh output folder under the system's temporary folder, gone when the test passes.
pub fn out_dir(test: &str) -> OutDir {
    let dir = std::env::temp_dir().join(namespace(test));
    std::fs::create_dir_all(&dir).expect("temporary folder");
    OutDir(dir)
}

/// A child process that is killed when dropped, so a failing test leaves nothing behind.
pub struct Proc {
    /// Its name, for messages.
    pub name: String,
    child: Option<Child>,
    log: PathBuf,
}

impl Proc {
    /// Starts `program` with `args`, stdout and stderr to `log` (a file path).
    pub fn start(name: &str, program: &PathBuf, args: &[&str], log: &PathBuf) -> Self {
        let file = std::fs::File::create(log).expect("log file");
        let err = file.try_clone().expect("log file");
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(file)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {}: {e}", program.display()));
        Self { name: name.to_owned(), child: Some(child), log: log.clone() }
    }

    /// Waits until the process says on stdout that its ports are open (`<name>: ready`),
    /// instead of sleeping for a guessed time. Panics, naming the log, if it exits first or
    /// says nothing within `timeout`.
    pub fn wait_ready(&mut self, timeout: Duration) -> &mut Self {
        self.wait_for_line(|l| l.ends_with(": ready"), "ready", timeout)
    }

    /// Waits until a line of the process's log satisfies `found` (`what` names it in the
    /// panic). Panics, naming the log, if the process exits first or `timeout` passes.
    pub fn wait_for_line(
        &mut self,
        found: impl Fn(&str) -> bool,
        what: &str,
        timeout: Duration,
    ) -> &mut Self {
        let until = Instant::now() + timeout;
        loop {
            let log = std::fs::read_to_string(&self.log).unwrap_or_default();
            if log.lines().any(&found) {
                return self;
            }
            let child = self.child.as_mut().expect("not yet waited for");
            if let Some(status) = child.try_wait().expect("try_wait") {
                panic!("{} exited ({status}) before it was {what}: {}", self.name, log.trim());
            }
            assert!(
                Instant::now() < until,
                "{} was not {what} within {timeout:?}: {}",
                self.name,
                log.trim()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The process id.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, |c| c.id() as i32)
    }

    /// Sends a signal.
    pub fn signal(&self, sig: i32) {
        if let Some(c) = &self.child {
            // SAFETY: kill(2) with a pid we own.
            unsafe { libc_kill(c.id() as i32, sig) };
        }
    }

    /// Waits for the exit, at most `timeout`; then kills it and panics.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let until = Instant::now() + timeout;
        let child = self.child.as_mut().expect("not yet waited for");
        loop {
            if let Some(status) = child.try_wait().expect("try_wait") {
                self.child = None;
                return status;
            }
            if Instant::now() > until {
                let _ = child.kill();
                let _ = child.wait();
                self.child = None;
                panic!("{} did not exit within {timeout:?} (watchdog killed it)", self.name);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// SIGINT.
pub const SIGINT: i32 = 2;
/// SIGKILL.
pub const SIGKILL: i32 = 9;

/// Reads a JSON file.
pub fn read_json(path: &PathBuf) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// Names of the iceoryx2 nodes of namespace `ns` (alive or dead) still registered.
pub fn nodes_of(ns: &str) -> Vec<String> {
    use iceoryx2::node::NodeView;
    use iceoryx2::prelude::*;
    let prefix = format!("{ns}/");
    let mut names = Vec::new();
    let config = wire::channels::config().expect("the trio's runtime directory");
    let _ = Node::<ipc::Service>::list(&config, |state| {
        let name = match &state {
            NodeState::Alive(v) => v.details().as_ref().map(|d| d.name().as_str().to_owned()),
            NodeState::Dead(v) => v.details().as_ref().map(|d| d.name().as_str().to_owned()),
            _ => None,
        };
        if let Some(n) = name.filter(|n| n.starts_with(&prefix)) {
            names.push(n);
        }
        CallbackProgression::Continue
    });
    names
}

/// Test-only peers that speak the wire contract from inside the test process: a fake plant
/// or a fake controller (each the one publisher of its channel), and a probe that watches.
pub mod peers {
    use iceoryx2::port::publisher::Publisher;
    use iceoryx2::port::subscriber::Subscriber;
    use wire::channels::Ipc;
    use wire::payload::{CommandV1, StateV1, TelemetryV2};
    use wire::{Channels, Role};

    /// The test's own ports on a namespace.
    pub struct Peer {
        /// The channels (keeps the node alive).
        pub channels: Channels,
    }

    impl Peer {
        /// Opens namespace `ns` as a probe.
        pub fn open(ns: &str) -> Self {
            Self { channels: Channels::open(ns, Role::Probe).expect("opening the namespace") }
        }

        /// A state publisher (the test plays the plant).
        pub fn state_publisher(&self) -> Publisher<Ipc, StateV1, ()> {
            self.channels.state_publisher().expect("state publisher")
        }

        /// A command publisher (the test plays the controller).
        pub fn command_publisher(&self) -> Publisher<Ipc, CommandV1, ()> {
            self.channels.command_publisher().expect("command publisher")
        }

        /// A state subscriber with a large buffer.
        pub fn states(&self) -> Subscriber<Ipc, StateV1, ()> {
            self.channels.state_subscriber(wire::channels::MAX_BUFFER).expect("state subscriber")
        }

        /// A telemetry subscriber with a large buffer.
        pub fn telemetry(&self) -> Subscriber<Ipc, TelemetryV2, ()> {
            self.channels.telemetry_subscriber(wire::channels::MAX_BUFFER).expect("telemetry subscriber")
        }
    }

    /// Waits until the trio on `ns` has run `plant_s` seconds of plant time (a state that
    /// late), at most 60 s of wall time: a test that needs the trio to have run a while waits
    /// for that, not for a guessed time, so that a slow machine only makes it slower. The
    /// plant time reached.
    pub fn until_plant_time(ns: &str, plant_s: f64) -> f64 {
        let probe = Peer::open(ns);
        let states = probe.states();
        let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
        loop {
            if let Some(t) = drain(&states).iter().map(|s| s.plant_time_s).reduce(f64::max)
                && t >= plant_s
            {
                return t;
            }
            assert!(
                std::time::Instant::now() < until,
                "the trio on {ns} did not reach {plant_s} s of plant time within 60 s"
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    /// The next `n` samples on `sub` (states are ticks, telemetry cycles), however long the
    /// machine takes to make them; at most 60 s, then it panics.
    pub fn collect<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy>(
        sub: &Subscriber<Ipc, T, ()>,
        n: usize,
    ) -> Vec<T> {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
        let mut out = Vec::new();
        while out.len() < n {
            assert!(std::time::Instant::now() < until, "{} of {n} samples within 60 s", out.len());
            out.extend(drain(sub));
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        out
    }

    /// Everything waiting on a subscriber.
    pub fn drain<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy>(
        sub: &Subscriber<Ipc, T, ()>,
    ) -> Vec<T> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = sub.receive() {
            out.push(*s);
        }
        out
    }
}

/// `examples/c/plant_bridge.c`, built once per test run: the C library with all its parts by
/// cargo (a no-op when fresh), then the `cc` line of run.sh, into the binaries' folder. Panics with the compiler's
/// output when it fails.
pub fn c_plant_bridge() -> &'static std::path::Path {
    static BRIDGE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BRIDGE.get_or_init(|| {
        let dir = bin_dir();
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        build.args(["build", "-q", "-p", "afc-capi", "--features", "full"]).current_dir(repo_root());
        if release {
            build.arg("--release");
        }
        assert!(
            build.status().expect("cargo runs").success(),
            "cargo build -p afc-capi --features full failed"
        );
        let out = dir.join("plant_bridge");
        let cc = Command::new("cc")
            .args(["-O2", "-Wall", "-Wextra", "-Werror", "examples/c/plant_bridge.c", "-Icapi/include"])
            .args(["-DAFC_FEATURE_SCENARIO", "-DAFC_FEATURE_EMULATOR", "-DAFC_FEATURE_WIRE"])
            .arg(dir.join("libafc_capi.a"))
            .args(["-lm", "-lpthread", "-ldl", "-o"])
            .arg(&out)
            .current_dir(repo_root())
            .output()
            .expect("cc runs (a C compiler is needed)");
        assert!(cc.status.success(), "cc failed on plant_bridge.c:\n{}", String::from_utf8_lossy(&cc.stderr));
        out
    })
}
