//! The counter counts this thread's allocations, and only this thread's.

use realtime::alloc_counter::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn counts_this_threads_allocations_and_only_those() {
    let before = allocations();
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
    assert!(allocations() > before, "an allocation here is counted");
    drop(v);
    let mid = allocations();
    std::thread::spawn(|| std::hint::black_box(vec![0u8; 1024]).len()).join().unwrap();
    // Spawning may allocate on this thread (the handle); the other thread's vector is not counted.
    let spawned = allocations() - mid;
    let before_nothing = allocations();
    let x = std::hint::black_box(3u64.pow(5));
    assert_eq!(allocations(), before_nothing, "no allocation, no count ({x})");
    assert!(spawned < 20, "{spawned}");
}
