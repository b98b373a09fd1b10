//! The running trio: its processes started in order on their readiness lines, the one blocking
//! wait on their exits, signals and the stop request, the restarts that
//! [`Supervisor`](crate::supervise::Supervisor) decides, and the stop.

use crate::child::{self, Child, Readiness};
use crate::finish::{End, outage, signal_of};
use crate::messages::{print_tail, say};
use crate::plan::Plan;
use crate::supervise::{Decision, Outage, Process, Supervisor};
use crate::wait;
use anyhow::{Context, Result};
use record::files;
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// How long a process has to say it is ready.
const READY_WITHIN: Duration = Duration::from_secs(20);

/// The trio's processes.
pub struct Trio<'a> {
    plan: &'a Plan,
    /// The newest process of each kind; a dead one stays until it is restarted, with its exit
    /// status.
    children: HashMap<Process, Child>,
    starts: HashMap<Process, u32>,
}

impl<'a> Trio<'a> {
    /// None started yet.
    pub fn new(plan: &'a Plan) -> Self {
        Trio { plan, children: HashMap::new(), starts: HashMap::new() }
    }

    /// The command that starts `process`, and the lines of its output the launcher forwards.
    fn command(&self, process: Process) -> (Command, Option<child::Forward>) {
        let plan = self.plan;
        match process {
            Process::Monitor => {
                let mut c = Command::new("nice");
                c.args(["-n", "10"]).arg(plan.bin.join("puma-monitor")).args(&plan.monitor);
                // Its status line, on the terminal as it comes (about once a second), unless
                // the dashboard owns the terminal.
                let forward: Option<child::Forward> = (!plan.tui).then(|| {
                    Box::new(|line: &str| {
                        if line.starts_with("puma-monitor: t=") {
                            eprintln!("{line}");
                        }
                    }) as child::Forward
                });
                (c, forward)
            }
            Process::Plant => {
                let mut c = Command::new(&plan.plant_cmd[0]);
                c.args(&plan.plant_cmd[1..]).args(&plan.plant);
                (c, None)
            }
            Process::Controller => {
                let mut c = Command::new(plan.bin.join("puma-controller"));
                c.args(&plan.controller);
                (c, None)
            }
        }
    }

    /// Starts `process` with `extra` arguments (its K-th restart logs into NAME.restartK.log)
    /// and waits until it is ready; whether it became so.
    pub fn start(&mut self, process: Process, extra: &[String]) -> Result<bool> {
        let n = self.starts.entry(process).or_insert(0);
        let log = self.plan.out.join(files::log(process.name(), *n));
        *n += 1;
        let (mut command, forward) = self.command(process);
        command.args(extra);
        let mut child = Child::spawn(command, &log, forward)?;
        let ok = match child.wait_ready(READY_WITHIN) {
            Readiness::Ready => true,
            Readiness::Exited => {
                say(format!("{process} exited before it was ready; its log: {}", log.display()));
                print_tail(&log, 20);
                false
            }
            Readiness::TimedOut => {
                say(format!("{process} did not say it was ready within 20 s; its log: {}", log.display()));
                false
            }
        };
        if !ok {
            child.try_status();
        }
        self.children.insert(process, child);
        Ok(ok)
    }

    /// SIGINT to `processes`, then waits 10 s for each; SIGKILL after.
    fn stop(&mut self, processes: &[Process]) {
        for p in processes {
            if let Some(c) = self.children.get_mut(p) {
                c.signal(libc::SIGINT);
            }
        }
        for p in processes {
            if let Some(c) = self.children.get_mut(p)
                && c.wait_until(Instant::now() + Duration::from_secs(10)).is_none()
            {
                say(format!("{p} did not stop within 10 s of SIGINT; killing it"));
                c.signal(libc::SIGKILL);
                c.wait_until(Instant::now() + Duration::from_secs(5));
            }
        }
    }

    /// The loops first, then the monitor (which writes the summary once they have ended).
    pub fn stop_all(&mut self) {
        self.stop(&[Process::Controller, Process::Plant]);
        self.stop(&[Process::Monitor]);
    }

    /// The log of the newest `p`.
    pub fn log_of(&self, p: Process) -> PathBuf {
        self.children
            .get(&p)
            .map(|c| c.log.clone())
            .unwrap_or_else(|| self.plan.out.join(files::log(p.name(), 0)))
    }

    /// Each started process's exit status (0 for one still running or never started).
    pub fn exit_statuses(&self) -> Vec<(Process, i32)> {
        [Process::Plant, Process::Controller, Process::Monitor]
            .into_iter()
            .filter_map(|p| self.children.get(&p).map(|c| (p, c.exit_status().unwrap_or(0))))
            .collect()
    }

    /// The exit status of the newest `p`, once it has ended.
    pub fn exit_status(&self, p: Process) -> Option<i32> {
        self.children.get(&p).and_then(Child::exit_status)
    }

    /// Whether both loops have ended (a lockstep run's end).
    fn loops_finished(&mut self) -> bool {
        [Process::Plant, Process::Controller]
            .iter()
            .all(|p| self.children.get_mut(p).is_none_or(|c| c.try_status().is_some()))
    }

    /// The running processes' pidfds.
    fn live(&self) -> Vec<(Process, i32)> {
        self.children
            .iter()
            .filter(|(_, c)| c.exit_status().is_none())
            .map(|(p, c)| (*p, c.pidfd()))
            .collect()
    }
}

/// A restart that falls due.
struct Pending {
    process: Process,
    at: Instant,
    died_ms: u64,
    exit_status: i32,
}

/// The run between the start and the stop: what to wait for and what to do about it.
pub struct Running<'t, 'a> {
    trio: &'t mut Trio<'a>,
    supervisor: Supervisor,
    signals: &'t wait::Signals,
    stop_watch: Option<wait::Created>,
    started: Instant,
    end_at: Instant,
    pending: Vec<Pending>,
    /// Every outage, in order.
    pub outages: Vec<Outage>,
}

impl<'t, 'a> Running<'t, 'a> {
    /// From now, with the trio started.
    pub fn new(
        trio: &'t mut Trio<'a>,
        signals: &'t wait::Signals,
        stop_watch: Option<wait::Created>,
    ) -> Self {
        let plan = trio.plan;
        let started = Instant::now();
        Running {
            supervisor: Supervisor::new(plan.policy, &plan.supervised),
            trio,
            signals,
            stop_watch,
            started,
            end_at: started + Duration::from_secs_f64(plan.duration_s),
            pending: Vec::new(),
            outages: Vec::new(),
        }
    }

    fn ms(&self, t: Instant) -> u64 {
        t.duration_since(self.started).as_millis() as u64
    }

    /// Whether the run ended with a supervised process that ran out of restarts.
    pub fn gave_up(&self, end: End) -> bool {
        matches!(end, End::Died(p, _) if self.supervisor.supervises(p))
    }

    /// Waits, restarting what dies, until the run ends; how it ended.
    pub fn wait(&mut self) -> Result<End> {
        let lockstep = self.trio.plan.lockstep();
        loop {
            let now = Instant::now();
            if !lockstep && now >= self.end_at {
                return Ok(End::Duration);
            }
            if lockstep && self.trio.loops_finished() {
                return Ok(End::Finished);
            }
            if let Some(i) = self.pending.iter().position(|r| r.at <= now) {
                let due = self.pending.remove(i);
                if let Some(end) = self.restart(due)? {
                    return Ok(end);
                }
                continue;
            }
            if let Some(end) = self.wait_once() {
                return Ok(end);
            }
        }
    }

    /// Restarts a process whose back-off has passed.
    fn restart(&mut self, due: Pending) -> Result<Option<End>> {
        let plan = self.trio.plan;
        let p = due.process;
        let snapshot = plan.out.join(files::SNAPSHOT);
        let copy = if p == Process::Controller && snapshot.exists() {
            // The learned state as it was at the restart (the monitor goes on rewriting it).
            let n = self.trio.starts.get(&p).copied().unwrap_or(1);
            let copy = plan.out.join(format!("restore.{n}.json"));
            std::fs::copy(&snapshot, &copy).context("copying the snapshot")?;
            Some(copy)
        } else {
            None
        };
        if !self.trio.start(p, &plan.restart_args(p, copy.as_deref()))? {
            return Ok(Some(End::Died(p, self.ms(Instant::now()))));
        }
        self.supervisor.restarted(p, due.died_ms);
        let up_ms = self.ms(Instant::now());
        let log = self.trio.children[&p].log.file_name().map(|n| n.to_string_lossy().into_owned());
        self.outages.push(outage(p, due.exit_status, due.died_ms, Some((up_ms, log))));
        say(format!("{p} is back after {} ms", up_ms - due.died_ms));
        Ok(None)
    }

    /// One blocking wait, until an exit, a signal, the stop request or the next thing due,
    /// and what it means.
    fn wait_once(&mut self) -> Option<End> {
        let mut fds = vec![self.signals.fd()];
        if let Some(w) = &self.stop_watch {
            fds.push(w.fd());
        }
        let live = self.trio.live();
        fds.extend(live.iter().map(|&(_, fd)| fd));
        let next = self.pending.iter().map(|r| r.at).min();
        let until = if self.trio.plan.lockstep() {
            next
        } else {
            Some(next.map_or(self.end_at, |n| n.min(self.end_at)))
        };
        let ready = wait::readable(&fds, until.map(|u| u.saturating_duration_since(Instant::now())));
        if ready.contains(&self.signals.fd()) && self.signals.take() {
            return Some(End::Interrupted);
        }
        if let Some(w) = self.stop_watch.as_ref().filter(|w| ready.contains(&w.fd())) {
            w.drain();
            if self.trio.plan.stop_file.exists() {
                say("stop asked from the dashboard; stopping the trio");
                return Some(End::StopAsked);
            }
        }
        for (p, fd) in live {
            if !ready.contains(&fd) {
                continue;
            }
            let Some(rc) = self.trio.children.get_mut(&p).and_then(Child::try_status) else { continue };
            if let Some(end) = self.exited(p, rc) {
                return Some(end);
            }
        }
        None
    }

    /// What to do about `p`'s exit with status `rc`, as the supervisor decides.
    fn exited(&mut self, p: Process, rc: i32) -> Option<End> {
        let died_ms = self.ms(Instant::now());
        match self.supervisor.exited(p, died_ms) {
            Decision::Continue => None,
            // In lockstep the loops end by themselves; the run ends when both have.
            Decision::EndRun if self.trio.plan.lockstep() => None,
            Decision::EndRun => Some(End::Died(p, died_ms)),
            Decision::GiveUp { restarts } => {
                say(format!(
                    "{p} died again (exit status {rc}) after {restarts} restarts within {} s; giving up",
                    self.trio.plan.policy.restart_window_ms / 1000
                ));
                self.outages.push(outage(p, rc, died_ms, None));
                Some(End::Died(p, died_ms))
            }
            Decision::Restart { at_ms, backoff_ms } => {
                let signal = signal_of(rc).map_or(String::new(), |s| format!(", signal {s}"));
                say(format!("{p} died (exit status {rc}{signal}); restarting in {backoff_ms} ms"));
                let at = self.started + Duration::from_millis(at_ms);
                self.pending.push(Pending { process: p, at, died_ms, exit_status: rc });
                None
            }
        }
    }
}
