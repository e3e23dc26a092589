//! Worker threads for the vector environment that stay awake between steps.
//!
//! A learning loop calls `VecEnv::step` thousands of times a second, and between two calls the
//! Python side (the policy, the array conversions) holds the caller for tens of microseconds.
//! rayon's workers go to sleep in that gap, and waking a sleeping thread on an idle vCPU costs a
//! scheduler (and, in a VM, a hypervisor) round trip on every step: two copies stepped at
//! 1.15–1.26× one copy's rate where two independent processes reached 1.73–1.86×
//! (BENCHMARKS.md, the Python environment). These workers spin for [`SPIN`] after each job
//! before they park, so a loop that calls again within that time finds them awake.
//!
//! The jobs move the copies themselves (their `Env` values) to the worker and back: no shared
//! mutable state, no `unsafe`.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long a worker (or the caller waiting for it) spins before it parks. Long enough to cover
/// the Python side's time between two steps; short enough that an idle vector costs nothing
/// after it.
pub const SPIN: Duration = Duration::from_micros(500);

/// A one-value mailbox: `put` from one thread, `take` (spinning, then parking) on another.
struct Slot<T> {
    value: Mutex<Option<T>>,
    full: AtomicBool,
    waiter: Mutex<Option<Thread>>,
}

impl<T> Slot<T> {
    fn new() -> Self {
        Slot { value: Mutex::new(None), full: AtomicBool::new(false), waiter: Mutex::new(None) }
    }

    fn put(&self, v: T) {
        *self.value.lock().unwrap_or_else(|e| e.into_inner()) = Some(v);
        self.full.store(true, Ordering::Release);
        if let Some(t) = self.waiter.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            t.unpark();
        }
    }

    fn take(&self) -> T {
        *self.waiter.lock().unwrap_or_else(|e| e.into_inner()) = Some(std::thread::current());
        let t0 = Instant::now();
        loop {
            if self.full.load(Ordering::Acquire) {
                self.full.store(false, Ordering::Relaxed);
                if let Some(v) = self.value.lock().unwrap_or_else(|e| e.into_inner()).take() {
                    return v;
                }
            }
            if t0.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                // A wake-up lost between the check and the park costs at most this long.
                std::thread::park_timeout(Duration::from_millis(1));
            }
        }
    }
}

/// A job: a function of a value the worker owns while it runs.
type Job<T> = Box<dyn FnOnce(T) -> T + Send>;

/// One thread that runs `Job`s on values handed to it and hands them back.
pub struct Worker<T: Send + 'static> {
    to: Arc<Slot<Option<(T, Job<T>)>>>,
    from: Arc<Slot<std::thread::Result<T>>>,
    handle: Option<JoinHandle<()>>,
}

impl<T: Send + 'static> Worker<T> {
    pub fn new(name: String) -> std::io::Result<Self> {
        let to: Arc<Slot<Option<(T, Job<T>)>>> = Arc::new(Slot::new());
        let from = Arc::new(Slot::new());
        let (t, f) = (to.clone(), from.clone());
        let handle = std::thread::Builder::new().name(name).spawn(move || {
            while let Some((value, job)) = t.take() {
                f.put(catch_unwind(AssertUnwindSafe(move || job(value))));
            }
        })?;
        Ok(Worker { to, from, handle: Some(handle) })
    }

    /// Start `job` on `value` on the worker's thread; [`Worker::wait`] gives the value back.
    pub fn start(&self, value: T, job: impl FnOnce(T) -> T + Send + 'static) {
        self.to.put(Some((value, Box::new(job))));
    }

    /// The value of the job started last (the panic's payload if it panicked).
    pub fn wait(&self) -> std::thread::Result<T> {
        self.from.take()
    }
}

impl<T: Send + 'static> Drop for Worker<T> {
    fn drop(&mut self) {
        self.to.put(None);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
