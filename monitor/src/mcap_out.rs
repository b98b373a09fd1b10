//! `run.mcap`: every sample of the three channels, as the monitor receives them, in the
//! container that Foxglove and the ROS 2 tools open.
//!
//! - Topics `/puma/state`, `/puma/command` and `/puma/telemetry`, one channel each, and
//!   `/puma/estop` and `/puma/estop_ack`, every e-stop request and the plant's answer to it
//!   (these at any recording rate), and `/puma/lateness`, each late event and its cause
//!   (`--why`).
//! - Message encoding `json`, schema encoding `jsonschema`: Foxglove decodes the fields
//!   without a plugin. Field names are those of `wire::payload`, in the same units.
//! - Log and publish times are the sample's own stamps (the plant's sampling time, the
//!   controller's publish time) on CLOCK_MONOTONIC, moved onto the Unix epoch by the offset
//!   between the two clocks taken once when the file is opened, so tools show wall-clock times.
//! - Chunks of 768 KiB compressed with zstd at level 1 on the recording thread (no worker
//!   threads next to the loop processes), and a summary section (statistics, chunk and message
//!   indexes). The writer holds one chunk in memory at a time. Level 1 against zstd's default 3,
//!   30 s of lockstep D: 14.3 MB against 15.6 MB, and about half the CPU time; lz4 made 26.5 MB.

use mcap::records::MessageHeader;
use serde::Serialize;
use serde_json::json;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use wire::payload::{CommandV1, EstopAckV1, EstopAction, EstopSource, EstopV1, StateV1, TelemetryV2};

/// The topics.
pub const STATE_TOPIC: &str = "/puma/state";
/// The topics.
pub const COMMAND_TOPIC: &str = "/puma/command";
/// The topics.
pub const TELEMETRY_TOPIC: &str = "/puma/telemetry";
/// The topics.
pub const ESTOP_TOPIC: &str = "/puma/estop";
/// The topics.
pub const ESTOP_ACK_TOPIC: &str = "/puma/estop_ack";
/// The topics: each late event and its cause (`--why`), at the moment it happened.
pub const LATENESS_TOPIC: &str = "/puma/lateness";

const CHANNELS: usize = 6;

#[derive(Serialize)]
struct EstopMsg {
    seq: u64,
    publish_ns: u64,
    action: &'static str,
    source: &'static str,
    pid: u32,
}

#[derive(Serialize)]
struct EstopAckMsg {
    request_seq: u64,
    request_publish_ns: u64,
    received_ns: u64,
    tick: u64,
    plant_time_s: f64,
    action: &'static str,
    source: &'static str,
    pid: u32,
    accepted: bool,
    engaged: bool,
}

#[derive(Serialize)]
struct StateMsg<'a> {
    seq: u64,
    plant_time_s: f64,
    tick_epoch_ns: u64,
    sampled_ns: u64,
    publish_ns: u64,
    q: &'a [f64; 3],
    qd: &'a [f64; 3],
    x: &'a [f64; 3],
    xd: &'a [f64; 3],
    q_true: &'a [f64; 3],
    motor_current_a: &'a [f64; 3],
    motor_voltage_v: &'a [f64; 3],
    joint_torque_nm: &'a [f64; 3],
    applied_effort: &'a [f64; 3],
    command_seq: u64,
    command_applied_ns: u64,
    faults: u32,
    saturated_joints: u32,
}

#[derive(Serialize)]
struct CommandMsg<'a> {
    seq: u64,
    state_seq: u64,
    state_sampled_ns: u64,
    publish_ns: u64,
    effort: &'a [f64; 3],
    kind: u32,
    mode: u32,
    flags: u32,
}

#[derive(Serialize)]
struct TelemetryMsg<'a> {
    cycle: u64,
    time_s: f64,
    state_seq: u64,
    deadline_ns: u64,
    wake_latency_us: f64,
    compute_us: f64,
    reference: &'a [f64; 3],
    x_used: &'a [f64; 3],
    task_error: &'a [f64; 3],
    e: &'a [f64; 3],
    edot: &'a [f64; 3],
    effort: &'a [f64; 3],
    theta: &'a [[f64; 9]; 3],
    factors: &'a [f64; 4],
    late_cycles: u64,
    skipped_periods: u64,
    stale_state_cycles: u64,
    rejected_states: u64,
    flags: u32,
}

fn vec3(what: &str) -> serde_json::Value {
    json!({ "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": what })
}

fn integer(what: &str) -> serde_json::Value {
    json!({ "type": "integer", "description": what })
}

fn number(what: &str) -> serde_json::Value {
    json!({ "type": "number", "description": what })
}

fn object(title: &str, properties: serde_json::Value) -> Vec<u8> {
    let schema = json!({ "$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "type": "object", "properties": properties });
    serde_json::to_vec_pretty(&schema).expect("a JSON value serializes")
}

fn state_schema() -> Vec<u8> {
    object(
        "puma.State",
        json!({
            "seq": integer("tick sequence number, from 0 per plant start"),
            "plant_time_s": number("plant time (s)"),
            "tick_epoch_ns": integer("the plant's start (CLOCK_MONOTONIC ns); changes on a restart"),
            "sampled_ns": integer("when the state was sampled (CLOCK_MONOTONIC ns)"),
            "publish_ns": integer("when it was published (CLOCK_MONOTONIC ns)"),
            "q": vec3("measured joint angles (rad)"),
            "qd": vec3("joint speeds (rad/s)"),
            "x": vec3("measured wrist-centre position (m)"),
            "xd": vec3("wrist-centre velocity (m/s)"),
            "q_true": vec3("true joint angles (rad)"),
            "motor_current_a": vec3("motor currents (A)"),
            "motor_voltage_v": vec3("motor voltages (V)"),
            "joint_torque_nm": vec3("torque of the drives at the joints (N m)"),
            "applied_effort": vec3("effort applied over the last tick, after saturation (V or N m)"),
            "command_seq": integer("sequence number of the command in force"),
            "command_applied_ns": integer("when that command was applied (CLOCK_MONOTONIC ns)"),
            "faults": integer("fault bits (wire::payload::faults)"),
            "saturated_joints": integer("bit j: drive j at its limit"),
        }),
    )
}

fn command_schema() -> Vec<u8> {
    object(
        "puma.Command",
        json!({
            "seq": integer("command sequence number"),
            "state_seq": integer("the state it answers"),
            "state_sampled_ns": integer("that state's sampling time (CLOCK_MONOTONIC ns)"),
            "publish_ns": integer("when it was published (CLOCK_MONOTONIC ns)"),
            "effort": vec3("effort per joint (V or N m)"),
            "kind": integer("0 voltage, 1 torque"),
            "mode": integer("0 run, 1 hold"),
            "flags": integer("fault bits (wire::payload::faults)"),
        }),
    )
}

fn telemetry_schema() -> Vec<u8> {
    object(
        "puma.Telemetry",
        json!({
            "cycle": integer("controller cycle"),
            "time_s": number("time of the state answered (s)"),
            "state_seq": integer("the state answered"),
            "deadline_ns": integer("the cycle's wake-up deadline (CLOCK_MONOTONIC ns)"),
            "wake_latency_us": number("wake-up minus deadline (us)"),
            "compute_us": number("drained to command ready (us)"),
            "reference": vec3("reference position (m) or angles (rad)"),
            "x_used": vec3("position the controller used (m)"),
            "task_error": vec3("reference minus x_used (m)"),
            "e": vec3("joint errors (rad)"),
            "edot": vec3("joint error rates (rad/s)"),
            "effort": vec3("command before saturation (V or N m)"),
            "theta": { "type": "array", "description": "rule centres, 9 per joint",
                       "items": { "type": "array", "items": { "type": "number" }, "minItems": 9, "maxItems": 9 } },
            "factors": { "type": "array", "items": { "type": "number" }, "minItems": 4, "maxItems": 4,
                         "description": "the controller's model factors (a2, a3, d3, d4): the estimate, or the configured ones" },
            "late_cycles": integer("deadline misses so far"),
            "skipped_periods": integer("periods skipped so far"),
            "stale_state_cycles": integer("cycles without a fresh state so far"),
            "rejected_states": integer("states rejected so far"),
            "flags": integer("fault bits (wire::payload::faults)"),
        }),
    )
}

/// Offset from CLOCK_MONOTONIC to the Unix epoch (ns), read once.
fn estop_schema() -> Vec<u8> {
    object(
        "puma.Estop",
        json!({
            "seq": integer("the sender's request number"),
            "publish_ns": integer("when it was sent (CLOCK_MONOTONIC ns)"),
            "action": { "type": "string", "description": "engage or release" },
            "source": { "type": "string", "description": "puma-estop, dashboard, c or other" },
            "pid": integer("the sender's process id"),
        }),
    )
}

fn estop_ack_schema() -> Vec<u8> {
    object(
        "puma.EstopAck",
        json!({
            "request_seq": integer("the request's number"),
            "request_publish_ns": integer("when the request was sent"),
            "received_ns": integer("when the plant took it, at the latch of `tick`"),
            "tick": integer("the tick from whose latch it acts"),
            "plant_time_s": number("plant time of that tick (s)"),
            "action": { "type": "string", "description": "engage or release" },
            "source": { "type": "string", "description": "puma-estop, dashboard, c or other" },
            "pid": integer("the sender's process id"),
            "accepted": { "type": "boolean", "description": "done (false: refused)" },
            "engaged": { "type": "boolean", "description": "the e-stop is engaged after it" },
        }),
    )
}

fn lateness_schema() -> Vec<u8> {
    serde_json::to_vec_pretty(&schemars::schema_for!(lateness::trio::LateEvent)).expect("a schema serializes")
}

fn monotonic_to_unix_ns() -> u64 {
    let unix =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    unix.saturating_sub(realtime::monotonic_ns())
}

/// The MCAP recording, open.
pub struct McapSink {
    writer: mcap::Writer<BufWriter<File>>,
    channels: [u16; CHANNELS],
    sequence: [u32; CHANNELS],
    offset_ns: u64,
    buf: Vec<u8>,
}

impl McapSink {
    /// Creates `path` with its schemas and channels.
    pub fn create(path: &Path, scenario: &str, namespace: &str) -> mcap::McapResult<Self> {
        let file = BufWriter::with_capacity(1 << 16, safefile::create(path).map_err(std::io::Error::other)?);
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .profile("")
            .library(concat!("puma-monitor ", env!("CARGO_PKG_VERSION")))
            .create(file)?;
        let mut metadata = BTreeMap::new();
        metadata.insert("scenario".to_owned(), scenario.to_owned());
        metadata.insert("namespace".to_owned(), namespace.to_owned());
        writer.write_metadata(&mcap::records::Metadata { name: "run".into(), metadata: metadata.clone() })?;
        let mut channels = [0u16; CHANNELS];
        for (k, (topic, name, schema)) in [
            (STATE_TOPIC, "puma.State", state_schema()),
            (COMMAND_TOPIC, "puma.Command", command_schema()),
            (TELEMETRY_TOPIC, "puma.Telemetry", telemetry_schema()),
            (ESTOP_TOPIC, "puma.Estop", estop_schema()),
            (ESTOP_ACK_TOPIC, "puma.EstopAck", estop_ack_schema()),
            (LATENESS_TOPIC, "puma.LateEvent", lateness_schema()),
        ]
        .into_iter()
        .enumerate()
        {
            let schema = writer.add_schema(name, "jsonschema", &schema)?;
            channels[k] = writer.add_channel(schema, topic, "json", &BTreeMap::new())?;
        }
        Ok(Self {
            writer,
            channels,
            sequence: [0; CHANNELS],
            offset_ns: monotonic_to_unix_ns(),
            buf: Vec::with_capacity(4096),
        })
    }

    fn write(&mut self, k: usize, log_ns: u64, publish_ns: u64) -> mcap::McapResult<()> {
        let header = MessageHeader {
            channel_id: self.channels[k],
            sequence: self.sequence[k],
            log_time: log_ns + self.offset_ns,
            publish_time: publish_ns + self.offset_ns,
        };
        self.sequence[k] = self.sequence[k].wrapping_add(1);
        self.writer.write_to_known_channel(&header, &self.buf)
    }

    fn encode(&mut self, msg: &impl Serialize) {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).expect("plain data serializes");
    }

    /// Records a state.
    pub fn state(&mut self, s: &StateV1) -> mcap::McapResult<()> {
        self.encode(&StateMsg {
            seq: s.seq,
            plant_time_s: s.plant_time_s,
            tick_epoch_ns: s.tick_epoch_ns,
            sampled_ns: s.sampled_ns,
            publish_ns: s.publish_ns,
            q: &s.q,
            qd: &s.qd,
            x: &s.x,
            xd: &s.xd,
            q_true: &s.q_true,
            motor_current_a: &s.motor_current_a,
            motor_voltage_v: &s.motor_voltage_v,
            joint_torque_nm: &s.joint_torque_nm,
            applied_effort: &s.applied_effort,
            command_seq: s.command_seq,
            command_applied_ns: s.command_applied_ns,
            faults: s.faults,
            saturated_joints: s.saturated_joints,
        });
        self.write(0, s.sampled_ns, s.publish_ns)
    }

    /// Records a command.
    pub fn command(&mut self, c: &CommandV1) -> mcap::McapResult<()> {
        self.encode(&CommandMsg {
            seq: c.seq,
            state_seq: c.state_seq,
            state_sampled_ns: c.state_sampled_ns,
            publish_ns: c.publish_ns,
            effort: &c.effort,
            kind: c.kind,
            mode: c.mode,
            flags: c.flags,
        });
        self.write(1, c.publish_ns, c.publish_ns)
    }

    /// Records a telemetry sample.
    pub fn telemetry(&mut self, t: &TelemetryV2) -> mcap::McapResult<()> {
        let us = crate::elapsed_us;
        self.encode(&TelemetryMsg {
            cycle: t.cycle,
            time_s: t.time_s,
            state_seq: t.state_seq,
            deadline_ns: t.deadline_ns,
            wake_latency_us: us(t.wake_ns, t.deadline_ns),
            compute_us: us(t.computed_ns, t.drained_ns),
            reference: &t.reference,
            x_used: &t.x_used,
            task_error: &t.task_error,
            e: &t.e,
            edot: &t.edot,
            effort: &t.effort,
            theta: &t.theta,
            factors: &t.factors,
            late_cycles: t.late_cycles,
            skipped_periods: t.skipped_periods,
            stale_state_cycles: t.stale_state_cycles,
            rejected_states: t.rejected_states,
            flags: t.flags,
        });
        self.write(2, t.published_ns, t.published_ns)
    }

    /// Records an e-stop request.
    pub fn estop(&mut self, r: &EstopV1) -> mcap::McapResult<()> {
        self.encode(&EstopMsg {
            seq: r.seq,
            publish_ns: r.publish_ns,
            action: EstopAction::from_wire(r.action).map_or("unknown", |a| a.name()),
            source: EstopSource::from_wire(r.source).name(),
            pid: r.pid,
        });
        self.write(3, r.publish_ns, r.publish_ns)
    }

    /// Records the plant's answer to an e-stop request.
    pub fn estop_ack(&mut self, a: &EstopAckV1) -> mcap::McapResult<()> {
        self.encode(&EstopAckMsg {
            request_seq: a.request_seq,
            request_publish_ns: a.request_publish_ns,
            received_ns: a.received_ns,
            tick: a.tick,
            plant_time_s: a.plant_time_s,
            action: EstopAction::from_wire(a.action).map_or("unknown", |x| x.name()),
            source: EstopSource::from_wire(a.source).name(),
            pid: a.pid,
            accepted: a.accepted != 0,
            engaged: a.engaged != 0,
        });
        self.write(4, a.received_ns, a.received_ns)
    }

    /// Records a late event and its cause (`--why`), at the moment it happened (its log time
    /// earlier than the samples around it: the reader classifies it after the fact).
    pub fn late_event(&mut self, e: &lateness::trio::LateEvent) -> mcap::McapResult<()> {
        self.encode(e);
        self.write(5, e.at_ns, e.at_ns)
    }

    /// Writes the summary section and closes the file.
    pub fn finish(mut self) -> mcap::McapResult<()> {
        self.writer.finish()?;
        Ok(())
    }
}
