//! Read-only telemetry over Zenoh, on loopback only: explicit 127.0.0.1 endpoints, multicast
//! scouting off. A real-time trio's monitor listens and publishes; a second puma-monitor, in
//! another process, connects as a viewer and prints what it receives. Needs puma-monitor built
//! with the feature: `cargo build --release -p monitor --features zenoh`, then
//! `cargo test --release -p system-tests --features zenoh --test zenoh`.
#![cfg(feature = "zenoh")]

use std::collections::HashMap;
use std::time::Duration;
use system_tests::{Proc, SIGINT, bin, namespace, out_dir, read_json, take_turn};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Runs plant and controller for 3 s on `ns`, then stops the recording monitor.
/// The monitor's line saying that a viewer's subscription has reached its publisher.
fn viewer_subscribed(line: &str) -> bool {
    line.starts_with("puma-monitor: a Zenoh viewer subscribes to ")
}

fn loops_for_3_s(ns: &str, out: &std::path::Path, monitor: &mut Proc) {
    let loops = ["--ns", ns, "--out", out.to_str().unwrap(), "--duration", "3"];
    let mut plant =
        Proc::start("plant", &bin("puma-plant"), &[&["run"], &loops[..]].concat(), &out.join("plant.log"));
    let mut controller = Proc::start(
        "controller",
        &bin("puma-controller"),
        &[&["run"], &loops[..]].concat(),
        &out.join("controller.log"),
    );
    assert!(plant.wait(Duration::from_secs(60)).success());
    assert!(controller.wait(Duration::from_secs(60)).success());
    monitor.signal(SIGINT);
    assert!(monitor.wait(Duration::from_secs(60)).success());
}

#[test]
fn a_viewer_on_another_process_receives_the_telemetry_status_and_summary() {
    let _turn = take_turn();
    let ns = namespace("zenoh");
    let out = out_dir("zenoh");
    let o = out.to_str().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut monitor = Proc::start(
        "monitor",
        &bin("puma-monitor"),
        // Full rate: every published point is checked against its trace row.
        &["--ns", &ns, "--out", o, "--quiet", "--record-every", "1", "--zenoh-listen", &endpoint],
        &out.join("monitor.log"),
    );
    monitor.wait_ready(Duration::from_secs(20));
    let mut viewer = Proc::start(
        "viewer",
        &bin("puma-monitor"),
        &["--ns", &ns, "--zenoh-connect", &endpoint, "--quiet"],
        &out.join("viewer.log"),
    );
    viewer.wait_ready(Duration::from_secs(20));
    // The loops start once the publisher's side knows of the viewer's subscription.
    monitor.wait_for_line(viewer_subscribed, "seen by a viewer", Duration::from_secs(20));
    loops_for_3_s(&ns, &out, &mut monitor);
    // The viewer ends by itself once the summary has arrived.
    assert!(viewer.wait(Duration::from_secs(30)).success(), "the viewer did not see the summary");

    let summary = read_json(&out.join("summary.json"));
    let log = std::fs::read_to_string(out.join("viewer.log")).unwrap();
    let mut by_key: HashMap<String, Vec<serde_json::Value>> = HashMap::new();
    for line in log.lines().filter(|l| l.starts_with('{')) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        by_key.entry(v["key"].as_str().unwrap().to_owned()).or_default().push(v["value"].clone());
    }
    let published = summary["monitor"]["telemetry_points"].as_u64().unwrap();
    let telemetry = by_key.get("telemetry").map_or(&[][..], Vec::as_slice);
    assert!(published > 250, "3 s at 100 Hz: {published}");
    assert!(
        telemetry.len() as f64 >= 0.95 * published as f64,
        "received {} of {published} telemetry samples",
        telemetry.len()
    );
    assert!(!by_key["status"].is_empty(), "a status each second");
    assert_eq!(by_key["summary"].len(), 1);
    assert_eq!(by_key["summary"][0], summary, "the summary as written");

    // The values are the local trace's, to the bit.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: HashMap<u64, Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect::<Vec<f64>>())
        .map(|r| (r[col("t_s")].to_bits(), r))
        .collect();
    let three = |v: &serde_json::Value| -> Vec<f64> { (0..3).map(|j| v[j].as_f64().unwrap()).collect() };
    for p in telemetry {
        let t = p["t_s"].as_f64().unwrap();
        let row = rows.get(&t.to_bits()).unwrap_or_else(|| panic!("no trace row at t = {t}"));
        let pick = |prefix: &str, suffix: &str| -> Vec<f64> {
            ["x", "y", "z"].iter().map(|a| row[col(&format!("{prefix}{a}{suffix}"))]).collect()
        };
        assert_eq!(three(&p["x"]), pick("", "_true_m"), "x at t = {t}");
        assert_eq!(three(&p["x_d"]), pick("ref_", "_m"), "x_d at t = {t}");
        let command: Vec<f64> = (1..=3).map(|j| row[col(&format!("command{j}"))]).collect();
        assert_eq!(three(&p["effort"]), command, "effort at t = {t}");
    }
}

#[test]
fn the_viewer_refuses_a_namespace_that_is_not_a_key_and_needs_an_endpoint() {
    let out = std::process::Command::new(bin("puma-monitor"))
        .args(["--ns", "a*b", "--zenoh-connect", "tcp/127.0.0.1:1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--ns `a*b`"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = std::process::Command::new(bin("puma-monitor")).args(["--ns", "x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--zenoh-connect"));
}

/// A network of the test's own: two network namespaces joined by a veth pair (10.77.N.1 in
/// `a`, 10.77.N.2 in `b`), removed when dropped. Nothing here reaches another address.
struct Netns {
    a: String,
    b: String,
    ip_a: String,
}

impl Netns {
    fn new(n: u8) -> Self {
        let tag = format!("{}-{n}", std::process::id());
        let (a, b) = (format!("puma-a-{tag}"), format!("puma-b-{tag}"));
        let ip = |args: &[&str]| {
            let o = std::process::Command::new("ip").args(args).output().expect("ip (iproute2) runs");
            assert!(o.status.success(), "ip {args:?}: {}", String::from_utf8_lossy(&o.stderr));
        };
        let (va, vb) = (
            format!("pa{n}-{}", std::process::id() % 10000),
            format!("pb{n}-{}", std::process::id() % 10000),
        );
        for ns in [&a, &b] {
            ip(&["netns", "add", ns]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        ip(&["link", "add", &va, "netns", &a, "type", "veth", "peer", "name", &vb, "netns", &b]);
        let (ip_a, ip_b) = (format!("10.77.{n}.1"), format!("10.77.{n}.2"));
        ip(&["-n", &a, "addr", "add", &format!("{ip_a}/24"), "dev", &va]);
        ip(&["-n", &b, "addr", "add", &format!("{ip_b}/24"), "dev", &vb]);
        ip(&["-n", &a, "link", "set", &va, "up"]);
        ip(&["-n", &b, "link", "set", &vb, "up"]);
        Self { a, b, ip_a }
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for ns in [&self.a, &self.b] {
            let _ = std::process::Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// A CA, a server certificate for `server_ip` and a client certificate, made with openssl in
/// `dir`.
fn certificates(dir: &std::path::Path, server_ip: &str) {
    let openssl = |args: &[&str]| {
        let o =
            std::process::Command::new("openssl").args(args).current_dir(dir).output().expect("openssl runs");
        assert!(o.status.success(), "openssl {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    let ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"];
    openssl(
        &[
            &["req", "-x509"],
            &ec[..],
            &["-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=puma-test-ca"],
        ]
        .concat(),
    );
    for (who, ext) in [
        ("server", format!("subjectAltName=IP:{server_ip}\nextendedKeyUsage=serverAuth\n")),
        ("client", "subjectAltName=DNS:operator\nextendedKeyUsage=clientAuth\n".to_owned()),
    ] {
        std::fs::write(dir.join(format!("{who}.ext")), ext).unwrap();
        let (key, csr, pem, extf) =
            (format!("{who}.key"), format!("{who}.csr"), format!("{who}.pem"), format!("{who}.ext"));
        openssl(
            &[&["req"], &ec[..], &["-keyout", &key, "-out", &csr, "-subj", &format!("/CN={who}")]].concat(),
        );
        openssl(&[
            "x509",
            "-req",
            "-in",
            &csr,
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca.key",
            "-CAcreateserial",
            "-out",
            &pem,
            "-days",
            "2",
            "-extfile",
            &extf,
        ]);
    }
}

/// Mutual TLS, between two network namespaces: the monitor listens with TLS and asks every
/// peer for a certificate of the test's CA (`--zenoh-config`); a viewer with one receives every
/// sample, a viewer without one is refused and receives nothing. Run as root (CI is): it makes
/// its own namespaces, and fails, never skips, when it cannot.
#[test]
fn mutual_tls_between_namespaces_refuses_a_peer_without_a_certificate() {
    let _turn = take_turn();
    // SAFETY: geteuid has no preconditions.
    assert_eq!(
        unsafe { libc::geteuid() },
        0,
        "this test makes network namespaces: it runs as root (CI does)"
    );
    let ns = namespace("mtls");
    let out = out_dir("mtls");
    let net = Netns::new(1);
    certificates(&out, &net.ip_a);
    let tls = |listen: bool, with_cert: bool| {
        let mut t = serde_json::json!({ "root_ca_certificate": out.join("ca.pem") });
        if listen {
            t["listen_private_key"] = serde_json::json!(out.join("server.key"));
            t["listen_certificate"] = serde_json::json!(out.join("server.pem"));
            t["enable_mtls"] = serde_json::json!(true);
        } else if with_cert {
            t["connect_private_key"] = serde_json::json!(out.join("client.key"));
            t["connect_certificate"] = serde_json::json!(out.join("client.pem"));
            t["enable_mtls"] = serde_json::json!(true);
        }
        serde_json::json!({ "transport": { "link": { "tls": t } } }).to_string()
    };
    for (name, text) in
        [("server", tls(true, false)), ("client", tls(false, true)), ("nocert", tls(false, false))]
    {
        std::fs::write(out.join(format!("{name}.json5")), text).unwrap();
    }
    let endpoint = format!("tls/{}:7447", net.ip_a);
    let o = out.to_str().unwrap();
    let exec = |netns: &str, name: &str, args: &[&str]| {
        let monitor = bin("puma-monitor");
        let mut all = vec!["netns", "exec", netns, monitor.to_str().unwrap()];
        all.extend_from_slice(args);
        Proc::start(name, &std::path::PathBuf::from("ip"), &all, &out.join(format!("{name}.log")))
    };
    let server = out.join("server.json5");
    let mut monitor = exec(
        &net.a,
        "monitor",
        &[
            "--ns",
            &ns,
            "--out",
            o,
            "--quiet",
            "--zenoh-config",
            server.to_str().unwrap(),
            "--zenoh-listen",
            &endpoint,
        ],
    );
    monitor.wait_ready(Duration::from_secs(20));
    let (client, nocert) = (out.join("client.json5"), out.join("nocert.json5"));
    let mut viewer = exec(
        &net.b,
        "viewer",
        &["--ns", &ns, "--quiet", "--zenoh-config", client.to_str().unwrap(), "--zenoh-connect", &endpoint],
    );
    let mut intruder = exec(
        &net.b,
        "intruder",
        &["--ns", &ns, "--quiet", "--zenoh-config", nocert.to_str().unwrap(), "--zenoh-connect", &endpoint],
    );
    viewer.wait_ready(Duration::from_secs(20));
    intruder.wait_ready(Duration::from_secs(20));
    monitor.wait_for_line(viewer_subscribed, "seen by the certified viewer", Duration::from_secs(20));
    loops_for_3_s(&ns, &out, &mut monitor);
    assert!(viewer.wait(Duration::from_secs(30)).success(), "the certified viewer did not see the summary");
    intruder.signal(SIGINT);
    intruder.wait(Duration::from_secs(30));
    let summary = read_json(&out.join("summary.json"));
    let published = summary["monitor"]["telemetry_points"].as_u64().unwrap();
    let count = |log: &str| {
        std::fs::read_to_string(out.join(log))
            .unwrap()
            .lines()
            .filter(|l| l.starts_with("{\"key\":\"telemetry\""))
            .count()
    };
    let (seen, stolen) = (count("viewer.log"), count("intruder.log"));
    eprintln!(
        "mTLS: published {published}, the certified viewer received {seen}, the one without a certificate {stolen}"
    );
    assert!(published > 250 && seen as f64 >= 0.95 * published as f64, "received {seen} of {published}");
    assert_eq!(stolen, 0, "a peer without a certificate received {stolen} samples");
}

/// The monitor's own settings win over a configuration file: a file that turns scouting on,
/// raises the message bound or listens everywhere changes none of it; keys from the network
/// are printed without their control characters.
#[test]
fn a_configuration_file_cannot_turn_scouting_on_or_lift_the_bounds() {
    let out = out_dir("zenoh-config");
    let file = out.join("loose.json5");
    std::fs::write(
        &file,
        r#"{ scouting: { multicast: { enabled: true }, gossip: { enabled: true } },
             transport: { link: { rx: { max_message_size: 1073741824 } } },
             listen: { endpoints: ["tcp/0.0.0.0:7447"] } }"#,
    )
    .unwrap();
    let e = monitor::remote::Endpoints {
        listen: vec!["tcp/127.0.0.1:7447".into()],
        connect: vec![],
        config: Some(file),
    };
    let c = monitor::remote::config(&e).unwrap();
    let get = |key: &str| c.get_json(key).unwrap();
    assert_eq!(get("scouting/multicast/enabled"), "false");
    assert_eq!(get("scouting/gossip/enabled"), "false");
    assert_eq!(get("transport/link/rx/max_message_size"), monitor::remote::MAX_MESSAGE_BYTES.to_string());
    assert_eq!(get("listen/endpoints"), r#"["tcp/127.0.0.1:7447"]"#, "only where named");
    // Without a file and without --zenoh-listen, no listener at all.
    let none = monitor::remote::config(&monitor::remote::Endpoints::default()).unwrap();
    assert_eq!(none.get_json("listen/endpoints").unwrap(), "[]");
    assert_eq!(monitor::remote::printable("puma/x/\u{1b}[2Jtelemetry\u{7}"), "puma/x/?[2Jtelemetry?");
}
