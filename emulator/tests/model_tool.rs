//! `puma-plant model` end to end: the binary, its output format, and its error reporting.

use std::io::Write;
use std::process::{Command, Stdio};

fn run(input: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_puma-plant"))
        .arg("model")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("puma-plant starts");
    child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(items) => items.iter().flat_map(numbers).collect(),
        serde_json::Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("expected numbers, got {other}"),
    }
}

#[test]
fn answers_every_field_in_si_units() {
    let (code, out, err) = run("{\"q\":[0,0,0],\"qd\":[0,0,0],\"qdd\":[0,0,0]}\n");
    assert_eq!(code, 0, "stderr: {err}");
    let answer: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let object = answer.as_object().unwrap();
    let expected = [
        ("tau_rigid", 3),
        ("tau", 3),
        ("mass_matrix", 9),
        ("mass_matrix_rigid", 9),
        ("gravity", 3),
        ("coriolis", 3),
        ("friction", 3),
        ("wrist_position", 3),
        ("jacobian", 9),
    ];
    for (key, len) in expected {
        assert_eq!(numbers(&object[key]).len(), len, "{key}");
    }
    assert_eq!(object.len(), expected.len(), "no qdd without tau: {out}");
    let g = numbers(&object["gravity"]);
    assert!((g[1] - 37.48).abs() < 0.01 && (g[2] - 0.249).abs() < 0.001, "{g:?}");
    assert_eq!(numbers(&object["wrist_position"]), vec![0.4521, -0.15005, 0.4318]);
    // Matrices are row-major: the Jacobian's first row is dX/dq.
    assert_eq!(object["jacobian"][1], serde_json::json!([0.4521, 0.0, 0.0]));
    let m = numbers(&object["mass_matrix"]);
    let m_rigid = numbers(&object["mass_matrix_rigid"]);
    // The difference is diag(Jm G^2).
    assert!((m[4] - m_rigid[4] - 0.0002 * 107.815f64.powi(2)).abs() < 1e-9);
    assert_eq!(m[1], m_rigid[1]);
}

#[test]
fn forward_dynamics_only_when_tau_is_given_and_it_inverts_tau() {
    let (code, out, _) = run("{\"q\":[0.1,0.9,-0.8],\"qd\":[0.3,-0.2,0.5],\"qdd\":[1,2,3]}\n");
    assert_eq!(code, 0);
    let a: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let tau = numbers(&a["tau"]);
    let query = format!(
        "{{\"q\":[0.1,0.9,-0.8],\"qd\":[0.3,-0.2,0.5],\"qdd\":[0,0,0],\"tau\":[{},{},{}]}}\n",
        tau[0], tau[1], tau[2]
    );
    let (code, out, _) = run(&query);
    assert_eq!(code, 0);
    let b: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let qdd = numbers(&b["qdd"]);
    for (got, want) in qdd.iter().zip([1.0, 2.0, 3.0]) {
        assert!((got - want).abs() < 1e-9, "{qdd:?}");
    }
    // Friction opposes the motion.
    let f = numbers(&a["friction"]);
    assert!(f[0] < 0.0 && f[1] > 0.0 && f[2] < 0.0, "{f:?}");
}

#[test]
fn bad_lines_are_named_by_number_and_good_lines_still_answered() {
    let input = [
        "{\"q\":[0,0,0],\"qd\":[0,0,0],\"qdd\":[0,0,0]}",
        "{\"q\":[0,0],\"qd\":[0,0,0],\"qdd\":[0,0,0]}",
        "not json",
        "",
        "{\"q\":[0,0,0],\"qd\":[0,0,0]}",
        "{\"q\":[0,0,1e999],\"qd\":[0,0,0],\"qdd\":[0,0,0]}",
        "{\"q\":[0,0,0],\"qd\":[0,\"x\",0],\"qdd\":[0,0,0]}",
        "{\"q\":[0,0,0],\"qd\":[0,0,0],\"qdd\":[0,0,0],\"extra\":1}",
        "[1,2,3]",
        "{\"q\":[0,0,0],\"qd\":[0,0,0],\"qdd\":[0,0,0],\"tau\":[1,2,3]}",
    ]
    .join("\n");
    let (code, out, err) = run(&input);
    assert_eq!(code, 1, "non-zero exit once input ends");
    assert_eq!(out.lines().count(), 2, "the two valid lines are answered: {out}");
    let expect = [
        "line 2: field `q`: expected an array of 3 numbers, got 2 elements",
        "line 3: not valid JSON",
        "line 5: missing field `qdd`",
        "line 6: not valid JSON: number out of range",
        "line 7: field `qd`[1]: expected a number, got \"x\"",
        "line 8: unknown field `extra`",
        "line 9: expected a JSON object",
        "7 line(s) rejected",
    ];
    for e in expect {
        assert!(err.contains(e), "stderr lacks {e:?}:\n{err}");
    }
}

#[test]
fn help_explains_the_tool() {
    let out = Command::new(env!("CARGO_BIN_EXE_puma-plant")).args(["model", "--help"]).output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success());
    for word in ["tau_rigid", "mass_matrix", "wrist_position", "jacobian", "stdin"] {
        assert!(text.contains(word), "help lacks {word}:\n{text}");
    }
}
