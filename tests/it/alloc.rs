//! Zero heap allocations per control tick after start-up, counted by a global allocator that
//! counts, per thread, only while a test has switched counting on (other tests are unaffected).
//! MuJoCo's own memory is its preallocated arena (C `malloc` at `MjData` creation), outside Rust.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::AtomicBool;

struct Counting;

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    COUNT.with(|c| c.set(0));
    ON.with(|o| o.set(true));
    let r = f();
    ON.with(|o| o.set(false));
    (r, COUNT.with(Cell::get))
}

#[test]
fn the_counter_sees_allocations() {
    let (_, n) = counted(|| std::hint::black_box(vec![1u8; 64]));
    assert!(n >= 1);
}

#[test]
fn control_ticks_allocate_nothing() {
    use quadcpg::{prepare, RunSpec};
    for gait in ["trot", "walk"] {
        let mut args = RunSpec::for_gait(gait.parse().unwrap(), 10.0);
        if gait == "walk" {
            // A schedule and speed control exercise the blending path too.
            args.omega1_ramp = Some(quadcpg::spec::OmegaPair { start: 11.0, end: 14.0 });
            args.transitions = vec!["trot@12.5".parse().unwrap()];
            // The walk's balance is on in its row; the stumble reflex's path too.
            args.overrides.gait.stumble_height = Some(0.05);
        }
        let p = prepare(&args).unwrap();
        let mut sim = quadcpg::sim::Sim::new(&p.model, p.robot.clone(), p.plan.clone()).unwrap();
        for _ in 0..500 {
            sim.tick().unwrap();
        }
        let (res, n) = counted(|| {
            for _ in 0..4000 {
                sim.tick()?;
            }
            Ok::<_, quadcpg::Error>(())
        });
        res.unwrap();
        assert_eq!(n, 0, "{gait}: {n} allocations in 4000 control ticks");
        let _ = AtomicBool::new(false);
    }
}
