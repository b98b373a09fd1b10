//! A counting global allocator, for the tests that prove a loop allocation-free:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: realtime::alloc_counter::CountingAllocator = realtime::alloc_counter::CountingAllocator;
//! let before = realtime::alloc_counter::allocations();
//! // ... the loop body, thousands of times, on this thread ...
//! assert_eq!(realtime::alloc_counter::allocations() - before, 0);
//! ```
//!
//! It counts per thread: the thread that runs the loop body. A process-wide count would also
//! catch the test harness's own threads (output capture, reporting), which allocate whenever
//! they like and have nothing to do with the loop.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    // `const` and `Cell<usize>`: no lazy initialisation and no destructor, so reading it
    // inside the allocator cannot itself allocate.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // During thread teardown the slot may be gone: such allocations are not the loop's.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator, counting every allocation and reallocation of each thread.
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations and reallocations so far on the calling thread (when the counter is the
/// global allocator).
pub fn allocations() -> usize {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}
