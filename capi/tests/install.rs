//! The library as a C or C++ user meets it: installed into a temporary prefix by
//! `tools/install-capi.sh` (cargo-c's layout), found by `pkg-config` and CMake's
//! `find_package(afc)`, and the programs built against it run.
//!
//! Needs what a C/C++ user has: `cc`, `c++`, `cmake`, `pkg-config` and binutils (`nm`,
//! `readelf`); CI installs them.

mod common;

use common::{assert_equals_puma_sim_d, profile_dir, repo_root};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh directory under the system's temporary one, removed when dropped.
struct Prefix(PathBuf);

impl Prefix {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("afc-install-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        Prefix(dir)
    }
    fn lib(&self) -> PathBuf {
        self.0.join("lib")
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run(command: &mut Command) -> Output {
    let out =
        command.output().unwrap_or_else(|e| panic!("{command:?} does not start ({e}): is it installed?"));
    assert!(
        out.status.success(),
        "{command:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn stdout(command: &mut Command) -> String {
    String::from_utf8(run(command).stdout).expect("UTF-8")
}

/// Installs the library built with `features` and `profile` into `prefix`.
fn install(prefix: &Prefix, features: &str, profile: &str) {
    let mut script = Command::new(repo_root().join("tools/install-capi.sh"));
    script.args(["--without-cargo-c", "--prefix"]).arg(&prefix.0).args(["--profile", profile]);
    if !features.is_empty() {
        script.args(["--features", features]);
    }
    if let Ok(cargo) = std::env::var("CARGO") {
        // The cargo running this test, first on the script's PATH.
        let dir = Path::new(&cargo).parent().expect("cargo's directory").to_path_buf();
        let path = std::env::var_os("PATH").unwrap_or_default();
        let mut dirs = vec![dir];
        dirs.extend(std::env::split_paths(&path));
        script.env("PATH", std::env::join_paths(dirs).expect("a PATH"));
    }
    run(&mut script);
}

fn pkg_config(prefix: &Prefix, args: &[&str]) -> Vec<String> {
    let out = stdout(
        Command::new("pkg-config")
            .args(args)
            .arg("afc")
            .env("PKG_CONFIG_PATH", prefix.lib().join("pkgconfig")),
    );
    out.split_whitespace().map(str::to_owned).collect()
}

/// The profile this test was built in, as cargo names it.
fn own_profile() -> &'static str {
    if profile_dir().file_name().is_some_and(|n| n == "release") { "release" } else { "dev" }
}

#[test]
fn the_controller_alone_installs_small_versioned_and_exporting_only_the_c_api() {
    let prefix = Prefix::new("controller");
    install(&prefix, "", "capi");
    let lib = prefix.lib();
    let version = env!("CARGO_PKG_VERSION");
    let (major, minor) = (env!("CARGO_PKG_VERSION_MAJOR"), env!("CARGO_PKG_VERSION_MINOR"));
    let sover = if major == "0" { format!("0.{minor}") } else { major.to_owned() };

    // Small: the controller, kinematics and the Rust runtime it reaches.
    let size = |name: &str| std::fs::metadata(lib.join(name)).unwrap_or_else(|e| panic!("{name}: {e}")).len();
    let (archive, shared) = (size("libafc.a"), size(&format!("libafc.so.{version}")));
    eprintln!("libafc.a {archive} B, libafc.so.{version} {shared} B");
    assert!(archive <= 5 << 20, "libafc.a is {archive} B, more than 5 MB");
    assert!(shared <= 3 << 19, "libafc.so is {shared} B, more than 1.5 MB");

    // Versioned as cargo-c versions it.
    let dynamic = stdout(Command::new("readelf").arg("-d").arg(lib.join("libafc.so")));
    assert!(dynamic.contains(&format!("Library soname: [libafc.so.{sover}]")), "{dynamic}");
    for link in [format!("libafc.so.{sover}"), "libafc.so".to_owned()] {
        let target = std::fs::read_link(lib.join(&link)).unwrap_or_else(|e| panic!("{link}: {e}"));
        assert_eq!(target, Path::new(&format!("libafc.so.{version}")), "{link}");
    }

    // Only the C API's symbols, and of this build only the controller's.
    let symbols = stdout(Command::new("nm").args(["-D", "--defined-only"]).arg(lib.join("libafc.so")));
    let names: Vec<&str> = symbols.lines().filter_map(|l| l.split_whitespace().nth(2)).collect();
    assert!(names.contains(&"afc_step") && names.contains(&"afc_version"), "{names:?}");
    let foreign: Vec<&&str> = names.iter().filter(|n| !n.starts_with("afc_")).collect();
    assert!(foreign.is_empty(), "exported beside the C API: {foreign:?}");
    assert!(!names.iter().any(|n| n.starts_with("afc_plant_")), "the emulator is not in the default build");

    // pkg-config finds it, and says where.
    let libs = pkg_config(&prefix, &["--libs"]);
    assert_eq!(libs, [format!("-L{}", lib.display()), "-lafc".to_owned()]);
    let cflags = pkg_config(&prefix, &["--cflags"]);
    assert_eq!(cflags, [format!("-I{}", prefix.0.join("include/afc").display())]);
    assert_eq!(pkg_config(&prefix, &["--modversion"]), [version]);

    // The header hides what the build does not hold: a program that drives the emulator does
    // not compile against it, and says why.
    let mut cc = Command::new("cc");
    cc.args(["-c", "-o", "/dev/null"]).arg(repo_root().join("examples/c/closed_loop.c")).args(&cflags);
    let refused = cc.output().expect("cc runs");
    assert!(!refused.status.success(), "closed_loop.c compiled against a library without the emulator");
    let errors = String::from_utf8_lossy(&refused.stderr);
    assert!(errors.contains("afc_plant"), "the error names the missing part: {errors}");

    // find_package(afc COMPONENTS emulator) refuses it, naming the component.
    let build = prefix.0.join("cmake-build");
    let configure = Command::new("cmake")
        .arg("-S")
        .arg(repo_root().join("examples/cpp"))
        .arg("-B")
        .arg(&build)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.0.display()))
        .output()
        .expect("cmake runs");
    assert!(
        !configure.status.success(),
        "find_package(afc COMPONENTS emulator) accepted a controller-only build"
    );
    // (CMake wraps its messages: compare the words.)
    let said = String::from_utf8_lossy(&configure.stderr).split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(said.contains("was built without 'emulator'"), "{said}");
}

#[test]
fn the_installed_library_builds_the_c_and_cpp_examples_and_they_equal_the_simulator() {
    let prefix = Prefix::new("full");
    install(&prefix, "full", own_profile());
    let bin = prefix.0.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let cflags = pkg_config(&prefix, &["--cflags"]);

    // C, as a C user types it: `cc ... $(pkg-config --cflags --libs afc)`, against the shared
    // library (found at run time through the rpath) ...
    let closed_loop = bin.join("closed_loop");
    run(Command::new("cc")
        .args(["-O2", "-Wall", "-Wextra", "-Werror"])
        .arg(repo_root().join("examples/c/closed_loop.c"))
        .args(&cflags)
        .args(pkg_config(&prefix, &["--libs"]))
        .arg(format!("-Wl,-rpath,{}", prefix.lib().display()))
        .arg("-lm")
        .arg("-o")
        .arg(&closed_loop));
    let needed = stdout(Command::new("readelf").arg("-d").arg(&closed_loop));
    assert!(needed.contains("Shared library: [libafc.so.0."), "linked to the versioned library: {needed}");
    let out = run(&mut Command::new(&closed_loop));
    let c: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_equals_puma_sim_d("closed_loop (shared libafc)", &c);

    // ... and the drive bridge statically: `pkg-config --static` adds the system libraries.
    let archive = prefix.lib().join("libafc.a");
    run(Command::new("cc")
        .args(["-O2", "-Wall", "-Wextra", "-Werror"])
        .arg(repo_root().join("examples/c/plant_bridge.c"))
        .args(&cflags)
        .arg(&archive)
        .args(pkg_config(&prefix, &["--static", "--libs-only-l"]).iter().filter(|l| *l != "-lafc"))
        .arg("-o")
        .arg(bin.join("plant_bridge")));

    // C++, through CMake's find_package(afc 0.4 REQUIRED COMPONENTS emulator).
    let build = prefix.0.join("cmake-build");
    run(Command::new("cmake")
        .arg("-S")
        .arg(repo_root().join("examples/cpp"))
        .arg("-B")
        .arg(&build)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.0.display())));
    run(Command::new("cmake").arg("--build").arg(&build));
    let example = build.join("afc_ros2_control_example");
    let out = run(&mut Command::new(&example));
    eprintln!("{}", String::from_utf8_lossy(&out.stderr).trim());
    let cpp: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(cpp["reading"], "sensor");
    assert_equals_puma_sim_d("afc_ros2_control_example", &cpp);

    // Activation holds the pose the arm is in: 2 s with no reference from upstream, then the
    // circle. The gravity load acts from the first period; the adapting controller keeps the
    // wrist centre within a millimetre of where it was.
    let out = run(Command::new(&example).args(["--hold", "2", "--seconds", "4"]));
    let held: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    let drift = held["hold_drift_m"].as_f64().unwrap();
    assert!(drift > 0.0 && drift < 1e-3, "the wrist centre moved {drift} m while held");
    assert_eq!(held["steps"], 4000);

    // A bad argument is named, with the usage.
    let refused = Command::new(&example).args(["--reading", "camera"]).output().unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--reading is sensor or model"));
}
