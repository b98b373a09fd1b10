//! CPU idle states held off while a loop runs (PM QoS), so that the timer that ends a sleep
//! finds its CPU awake.
//!
//! Between two periods a loop's CPU is idle for most of a millisecond. The cpuidle governor
//! then picks an idle state by the latency the system tolerates. On a KVM guest with the
//! `haltpoll` driver the deep state is HLT: the vCPU leaves the guest, and the next timer must
//! wake it through the hypervisor, tens to hundreds of microseconds late. A PM QoS request of 0
//! makes every governor keep to the polling state instead (`haltpoll_select` returns 0 when
//! the latency request is 0). cyclictest makes this request by default, and LinuxCNC's
//! `harden_rt` does the same for its real-time threads.
//!
//! Two forms:
//! - [`PmQos::Global`], `/dev/cpu_dma_latency`: write 0 and keep the file open. The kernel holds
//!   the request while the file is open and drops it when the process ends, however it ends.
//!   It applies to every CPU.
//! - [`PmQos::Cpu`], `/sys/devices/system/cpu/cpuN/power/pm_qos_resume_latency_us`: `n/a`
//!   (no state with any exit latency) on the loop's own pinned CPU only, which leaves the other
//!   CPUs free to sleep. The value is restored when the process exits normally, but a sysfs
//!   value has no owner: after a SIGKILL it stays until someone writes it back.
//!
//! The cost is the point: an idle CPU that polls burns its core (on a guest, a host core) for
//! as long as the request is held.

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;

/// How a loop keeps its CPU out of deep idle states.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum PmQos {
    /// No request: the governor may halt the CPU between periods.
    #[default]
    Off,
    /// `/dev/cpu_dma_latency` held at 0 for the process's lifetime: every CPU polls when idle.
    Global,
    /// The pinned CPU's `pm_qos_resume_latency_us` set to `n/a`: that CPU polls when idle.
    Cpu,
}

impl PmQos {
    /// `off`, `global` or `cpu`: the command line's word for it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Global => "global",
            Self::Cpu => "cpu",
        }
    }
}

/// The held request: dropping it releases the request.
#[derive(Debug, Default)]
pub struct PmQosHold {
    /// The open `/dev/cpu_dma_latency` (the request lives as long as the file is open).
    _dma_latency: Option<File>,
    /// The per-CPU file and the value it had before.
    restore: Option<(PathBuf, String)>,
}

impl Drop for PmQosHold {
    fn drop(&mut self) {
        if let Some((path, value)) = self.restore.take() {
            let _ = std::fs::write(path, value);
        }
    }
}

/// The global request's device.
pub const DMA_LATENCY: &str = "/dev/cpu_dma_latency";

fn per_cpu_path(cpu: usize) -> PathBuf {
    PathBuf::from(format!("/sys/devices/system/cpu/cpu{cpu}/power/pm_qos_resume_latency_us"))
}

/// Why a PM QoS request was refused.
#[derive(Debug, thiserror::Error)]
pub enum PmQosError {
    /// The OS refused a file operation on the request's file.
    #[error("{action} {}: {source}", .path.display())]
    Io {
        /// What was done (`opening`, `writing 0 to`, ...).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS's reason.
        source: std::io::Error,
    },
    /// The per-CPU form without a pinned CPU.
    #[error("the per-CPU form needs a pinned CPU (--cpu), and this process has none")]
    NoPinnedCpu,
}

/// Makes the request. `Ok`: the hold and what is in force, for the report; `Err`: why the OS
/// refused it. `cpu` is the CPU the process is pinned to, which the per-CPU form needs.
pub fn request(form: PmQos, cpu: Option<usize>) -> Result<(PmQosHold, String), PmQosError> {
    fn io(action: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> PmQosError + use<> {
        let path = path.to_owned();
        move |source| PmQosError::Io { action, path, source }
    }
    match form {
        PmQos::Off => Ok((PmQosHold::default(), String::new())),
        PmQos::Global => {
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .open(DMA_LATENCY)
                .map_err(io("opening", DMA_LATENCY.as_ref()))?;
            // The request is a native-endian 32-bit number of microseconds.
            file.write_all(&0i32.to_ne_bytes()).map_err(io("writing 0 to", DMA_LATENCY.as_ref()))?;
            Ok((PmQosHold { _dma_latency: Some(file), restore: None }, format!("{DMA_LATENCY} held at 0 us")))
        }
        PmQos::Cpu => {
            let cpu = cpu.ok_or(PmQosError::NoPinnedCpu)?;
            let path = per_cpu_path(cpu);
            let before = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
            // "n/a": no idle state with any exit latency; writing "0" would mean no constraint.
            std::fs::write(&path, "n/a").map_err(io("writing n/a to", &path))?;
            Ok((
                PmQosHold { _dma_latency: None, restore: Some((path, before.trim().to_owned())) },
                format!("cpu {cpu} pm_qos_resume_latency_us n/a (was {})", before.trim()),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> bool {
        // SAFETY: geteuid has no preconditions.
        unsafe { libc::geteuid() == 0 }
    }

    /// Reading `/dev/cpu_dma_latency` gives the request in force, all holders together.
    fn dma_latency_in_force() -> i32 {
        let bytes = std::fs::read(DMA_LATENCY).unwrap();
        i32::from_ne_bytes(bytes[..4].try_into().unwrap())
    }

    #[test]
    fn the_global_request_is_zero_while_held() {
        // Fails, never skips, when it cannot run: the suite runs as root (CI does).
        assert!(root(), "this test holds {DMA_LATENCY}, which is root's: run it as root");
        let (hold, what) = request(PmQos::Global, None).unwrap();
        assert!(what.contains("held at 0"), "{what}");
        assert_eq!(dma_latency_in_force(), 0);
        drop(hold);
    }

    #[test]
    fn the_per_cpu_request_is_n_a_while_held_and_restored_after() {
        let path = per_cpu_path(0);
        assert!(root(), "this test writes {}, which is root's: run it as root", path.display());
        assert!(path.exists(), "no {} on this machine: the per-CPU request cannot be tested", path.display());
        let before = std::fs::read_to_string(&path).unwrap();
        let (hold, what) = request(PmQos::Cpu, Some(0)).unwrap();
        assert!(what.contains("cpu 0"), "{what}");
        assert_eq!(std::fs::read_to_string(&path).unwrap().trim(), "n/a");
        drop(hold);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), before, "restored");
    }

    #[test]
    fn a_cpu_that_does_not_exist_is_refused_naming_the_file() {
        let why = request(PmQos::Cpu, Some(4096)).unwrap_err();
        let why = why.to_string();
        assert!(why.contains("cpu4096"), "{why}");
    }
}
