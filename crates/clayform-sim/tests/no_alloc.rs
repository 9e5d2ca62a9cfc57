//! The substep loop does not touch the heap (issue #3): a counting global allocator sees no
//! allocation across many substeps, on one and on two threads.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicUsize, Ordering};

use clayform_sim::Simulator;
use clayform_sim::collider_capsule::Capsule;
use clayform_sim::grid_update::FingerSubstep;
use clayform_sim::math::Vec3;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn substeps_do_not_allocate() {
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let scene = common::coarse();
            let grip = scene.standard_grip();
            let mut sim = Simulator::new(scene);
            // Warm up: a frame of the grip, so the fingers are in contact.
            let _ = sim
                .execute_grip(&grip, 0, &mut |_| ControlFlow::Break(()))
                .unwrap();
            let caps = sim.finger_capsules().unwrap();
            let origin = sim.scene().grid.origin;
            let local = |c: &Capsule| Capsule {
                centre: c.centre - Vec3::new(origin[0] as f32, origin[1] as f32, origin[2] as f32),
                ..*c
            };
            let fingers = [
                FingerSubstep {
                    capsule: local(&caps[0]),
                    velocity: Vec3::new(-0.5, 0.0, 0.0),
                },
                FingerSubstep {
                    capsule: local(&caps[1]),
                    velocity: Vec3::new(0.5, 0.0, 0.0),
                },
            ];
            let solver = sim.solver_mut();
            solver.substep(&fingers);
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            for _ in 0..200 {
                solver.substep(&fingers);
            }
            let after = ALLOCATIONS.load(Ordering::SeqCst);
            assert_eq!(
                after - before,
                0,
                "{} allocations in 200 substeps on {threads} threads",
                after - before
            );
        });
    }
}
