//! The real-time step never allocates on the host: a counting global allocator sees no
//! allocation, on any thread, during many closed-loop steps with the serial executor and
//! with the thread pool running the loop inside the pool (`Rayon::install`), and with the hot
//! team.

// A global allocator is an unsafe trait; this test's counting wrapper is the one exception.
#![allow(unsafe_code)]

use fewha_core::{Executor, Serial};
use fewha_host::executor::{Rayon, Team};
use fewha_host::presets::scenario;
use fewha_host::storage::Storage;
use fewha_tests::configs::Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during_steps<E: Executor>(exec: &E) -> usize {
    let preset = scenario("ltao-small").expect("preset").reconstructor;
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let mut r = storage.build(preset.config()).expect("plan");
    let mut rng = Rng(1);
    let frames: Vec<Vec<f32>> = (0..8).map(|_| rng.vector(preset.config().slope_len())).collect();
    // Warm-up: a few steps, so that every lazily sized buffer of the loop has its size.
    for frame in &frames {
        r.step(exec, frame).expect("step");
    }
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..200 {
        let status = r.step(exec, &frames[k % frames.len()]).expect("step");
        assert!(!status.is_bad());
    }
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn steps_allocate_nothing() {
    assert_eq!(allocations_during_steps(&Serial), 0, "serial steps allocated");
    for threads in [2, 3] {
        let pool = Rayon::new(threads).expect("pool");
        // `Rayon::new` has started every worker, so none registers during the counted steps.
        let count = pool.install(allocations_during_steps);
        assert_eq!(count, 0, "steps on {threads} threads allocated");
        // `Team::new` returns once every worker runs, and a team's parked workers wake
        // through a futex: neither allocates.
        let team = Team::new(threads).expect("team");
        assert_eq!(allocations_during_steps(&team), 0, "steps on a team of {threads} allocated");
    }
}
