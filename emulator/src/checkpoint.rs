//! The arm's physical state, kept where a restarted emulator finds it: so that a plant whose
//! process dies and comes back resumes the arm where it was, as a real arm is still where it
//! was when its drive software restarts.
//!
//! The file is mapped into memory (`MAP_SHARED`) and written every tick: a copy of some 130
//! bytes into the page cache, no system call and no allocation in the loop, and it outlives a
//! process killed with SIGKILL (the kernel keeps the pages and writes them back). It holds two
//! slots written alternately; a slot carries its tick count as a generation and a checksum,
//! set last, so that a process killed in the middle of a write leaves the other slot whole:
//! the reader takes the newest valid one. (The first write to a page after the kernel wrote
//! it back takes a minor fault, a few microseconds, every few seconds.)
//!
//! What it holds moves the arm, so the file is private: created 0600 without following a
//! link, and read only when it is this user's, not writable by group or others, a regular file
//! of the checkpoint's size. Its values are checked by whoever resumes from it
//! (`plant::Plant::resume`: the pose within the end stops, the ticks bounded and consistent
//! with the plant time).

use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{Ordering, fence};

// Version 2: the e-stop latch, in the slot's word that version 1 left spare and inside the
// checksum; a version-1 file is refused as not a checkpoint (it was always transient).
const MAGIC: [u8; 8] = *b"PUMACKP2";

/// What a checkpoint holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkpoint {
    /// Ticks run.
    pub ticks: u64,
    /// Plant time (s).
    pub time_s: f64,
    /// Joint angles (rad).
    pub q: [f64; 3],
    /// Joint speeds (rad/s) when it was written.
    pub qd: [f64; 3],
    /// Brakes engaged, bit per joint.
    pub braked: u32,
    /// The e-stop is engaged: a plant that resumes from this starts engaged.
    pub estop: bool,
    /// The limits tripped and not yet released: a plant that resumes from this starts with
    /// them tripped.
    pub limits: plant::LimitTrips,
}

impl Checkpoint {
    /// The state of `sample`, after `ticks` ticks, with the e-stop engaged or not and the
    /// limits tripped.
    pub fn of(ticks: u64, sample: &plant::PlantSample, estop: bool, limits: plant::LimitTrips) -> Self {
        Checkpoint {
            ticks,
            time_s: sample.time_s,
            q: sample.q.into(),
            qd: sample.qd.into(),
            braked: plant::joint_mask(sample.braked),
            estop,
            limits,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy)]
struct Slot {
    /// `ticks + 1` of the state held; 0 while it is being written.
    generation: u64,
    ticks: u64,
    time_s: f64,
    q: [f64; 3],
    qd: [f64; 3],
    braked: u32,
    /// Bit 0: the e-stop; the limits tripped as the state's flag bits carry them.
    latches: u32,
    checksum: u64,
}

#[repr(C)]
struct Layout {
    magic: [u8; 8],
    slots: [Slot; 2],
}

/// FNV-1a over a slot's fields (the generation and the checksum excluded).
fn checksum(s: &Slot) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
    };
    eat(&s.ticks.to_le_bytes());
    eat(&s.time_s.to_le_bytes());
    for v in s.q.iter().chain(&s.qd) {
        eat(&v.to_le_bytes());
    }
    eat(&s.braked.to_le_bytes());
    eat(&s.latches.to_le_bytes());
    h
}

/// Why a checkpoint could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading the file failed, or it is not a private file of this user's (a link, another
    /// owner, writable by group or others, not a regular file, too large).
    #[error("the checkpoint: {0}")]
    File(#[from] safefile::FileError),
    /// Not a checkpoint, or no whole slot in it.
    #[error("{} is not a plant checkpoint, or holds no whole state ({why})", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: &'static str,
    },
}

/// The checkpoint file, mapped, written by the loop.
pub struct CheckpointFile {
    map: *mut Layout,
    next: usize,
}

// SAFETY: the mapping is owned by this value alone and written only through `&mut self`.
unsafe impl Send for CheckpointFile {}

impl CheckpointFile {
    /// Creates (or truncates) `path`, mode 0600 and without following a link, and maps it.
    /// Off the real-time path.
    pub fn create(path: &Path) -> std::io::Result<CheckpointFile> {
        let file = safefile::create_private_read_write(path).map_err(std::io::Error::other)?;
        let len = std::mem::size_of::<Layout>();
        file.set_len(len as u64)?;
        // SAFETY: mapping a file of `len` bytes we just sized, shared, read-write.
        let map = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if map == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        let map = map.cast::<Layout>();
        // SAFETY: the mapping is `len` bytes, aligned to a page; the file is zeroed (both
        // slots invalid) until the first write.
        unsafe { (*map).magic = MAGIC };
        Ok(CheckpointFile { map, next: 0 })
    }

    /// Writes `c` into the older slot: allocation-free, no system call.
    pub fn write(&mut self, c: &Checkpoint) {
        let mut slot = Slot {
            generation: 0,
            ticks: c.ticks,
            time_s: c.time_s,
            q: c.q,
            qd: c.qd,
            braked: c.braked,
            latches: u32::from(c.estop) | c.limits.flags(),
            checksum: 0,
        };
        slot.checksum = checksum(&slot);
        // SAFETY: the mapping is live for self's lifetime and only this value writes it.
        unsafe {
            let target = &raw mut (*self.map).slots[self.next];
            std::ptr::write_volatile(&raw mut (*target).generation, 0);
            fence(Ordering::Release);
            std::ptr::write_volatile(target, Slot { generation: 0, ..slot });
            fence(Ordering::Release);
            std::ptr::write_volatile(&raw mut (*target).generation, c.ticks + 1);
        }
        self.next ^= 1;
    }

    /// The newest whole state in `path`; `Ok(None)` if there is no file.
    pub fn read(path: &Path) -> Result<Option<Checkpoint>, CheckpointError> {
        let bytes = match safefile::read_private(path, std::mem::size_of::<Layout>() as u64) {
            Ok(b) => b,
            Err(e) if e.is_not_found() => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        let invalid = |why| CheckpointError::Invalid { path: path.to_path_buf(), why };
        if bytes.len() != std::mem::size_of::<Layout>() {
            return Err(invalid("wrong size"));
        }
        if bytes[..8] != MAGIC {
            return Err(invalid("wrong magic"));
        }
        // SAFETY: the buffer is exactly one Layout; read unaligned, every bit pattern of its
        // integer and float fields is valid.
        let layout: [Slot; 2] = unsafe { std::ptr::read_unaligned(bytes.as_ptr().add(8).cast()) };
        let best = layout
            .iter()
            .filter(|s| s.generation == s.ticks + 1 && s.checksum == checksum(s))
            .filter(|s| s.time_s.is_finite() && s.q.iter().chain(&s.qd).all(|v| v.is_finite()))
            .max_by_key(|s| s.ticks)
            .ok_or_else(|| invalid("both slots torn or empty"))?;
        Ok(Some(Checkpoint {
            ticks: best.ticks,
            time_s: best.time_s,
            q: best.q,
            qd: best.qd,
            braked: best.braked,
            estop: best.latches & 1 != 0,
            limits: plant::LimitTrips::from_flags(best.latches),
        }))
    }
}

impl Drop for CheckpointFile {
    fn drop(&mut self) {
        // SAFETY: unmapping the mapping made in `create`, once.
        unsafe { libc::munmap(self.map.cast(), std::mem::size_of::<Layout>()) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(k: u64) -> Checkpoint {
        Checkpoint {
            ticks: k,
            time_s: k as f64 * 1e-3,
            q: [0.1 * k as f64, -0.2, 0.3],
            qd: [1.0, 2.0, 3.0],
            braked: 0,
            estop: k % 2 == 1,
            limits: plant::LimitTrips { position: (k % 8) as u32, speed: (k / 2 % 8) as u32 },
        }
    }

    fn path(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("puma-checkpoint-{}-{name}", std::process::id()))
    }

    #[test]
    fn the_newest_state_written_is_read_back() {
        let p = path("newest");
        let mut f = CheckpointFile::create(&p).unwrap();
        assert!(
            matches!(CheckpointFile::read(&p), Err(CheckpointError::Invalid { .. })),
            "nothing written yet"
        );
        for k in 0..5 {
            f.write(&state(k));
        }
        assert_eq!(CheckpointFile::read(&p).unwrap(), Some(state(4)));
        drop(f);
        // It outlives the writer.
        assert_eq!(CheckpointFile::read(&p).unwrap(), Some(state(4)));
        std::fs::remove_file(&p).unwrap();
        assert_eq!(CheckpointFile::read(&p).unwrap(), None, "no file: no checkpoint");
    }

    #[test]
    fn a_torn_slot_falls_back_to_the_other() {
        let p = path("torn");
        let mut f = CheckpointFile::create(&p).unwrap();
        f.write(&state(7));
        f.write(&state(8));
        drop(f);
        // A write of state 8's slot cut short: its generation says it was being written.
        let mut bytes = std::fs::read(&p).unwrap();
        let slot = 8 + std::mem::size_of::<Slot>();
        bytes[slot..slot + 8].copy_from_slice(&0u64.to_le_bytes());
        std::fs::write(&p, &bytes).unwrap();
        assert_eq!(CheckpointFile::read(&p).unwrap(), Some(state(7)));
        // And a flipped byte in the data fails the checksum.
        bytes[8 + 20] ^= 0xff;
        std::fs::write(&p, &bytes).unwrap();
        assert!(matches!(
            CheckpointFile::read(&p),
            Err(CheckpointError::Invalid { why: "both slots torn or empty", .. })
        ));
        std::fs::write(&p, b"not a checkpoint").unwrap();
        assert!(matches!(CheckpointFile::read(&p), Err(CheckpointError::Invalid { why: "wrong size", .. })));
        std::fs::remove_file(&p).unwrap();
    }
}
