//! Lock detection of a gait transition: the transition ends when the phase differences stay
//! within [`LOCK_TOL`] of the new target for one stride. Under load feedback the phase
//! differences wobble within each stride, so the lock is judged on their circular mean over the
//! last stride (a boxcar over exactly one stride removes the wobble and forgets the transition
//! after one stride); a pattern still drifting through the window has a short mean resultant
//! and is not locked.

use crate::cpg;
use crate::control::schedule::{Transition, LOCK_TOL};

/// Capacity of the lock window (control ticks): a stride of up to 4 s at 500 Hz.
const LOCK_WINDOW_TICKS: usize = 2048;
/// A phase difference whose unit vectors over the last stride average to less than this length
/// is still moving (a steady wobble of ±0.3 rad keeps 0.98): not locked.
const LOCK_MIN_RESULTANT: f64 = 0.9;

/// The lock test of the transition in progress. Preallocated; cleared at each transition.
#[derive(Clone, Debug)]
pub struct LockDetector {
    /// Since when the error has been within the tolerance, s.
    since: Option<f64>,
    /// Phase differences minus their target over the last stride, (t, (sin, cos)) per tick.
    window: std::collections::VecDeque<(f64, [[f64; 2]; 3])>,
    /// Their sum.
    sum: [[f64; 2]; 3],
}

impl Default for LockDetector {
    fn default() -> Self {
        LockDetector { since: None, window: std::collections::VecDeque::with_capacity(LOCK_WINDOW_TICKS), sum: [[0.0; 2]; 3] }
    }
}

impl LockDetector {
    /// A new transition begins: forget the last one.
    pub fn restart(&mut self) {
        self.window.clear();
        self.sum = [[0.0; 2]; 3];
        self.since = None;
    }

    /// One tick at `t` (s, ticks of `dt`): the phase differences `d` against `target` (rad) over
    /// strides of `stride` s, on the circular mean when `wobbles` (load feedback on). Marks `tr`
    /// locked (when and after how many of LF's touchdowns, `lf_touchdowns`) once it is.
    #[allow(clippy::too_many_arguments)]
    pub fn step(&mut self, tr: &mut Transition, t: f64, dt: f64, stride: f64, d: [f64; 3], target: [f64; 3], wobbles: bool, lf_touchdowns: &[f64]) {
        let mut err = cpg::phase_error(d, target);
        if wobbles {
            let x: [[f64; 2]; 3] = std::array::from_fn(|e| {
                let (s, c) = (d[e] - target[e]).sin_cos();
                [s, c]
            });
            if self.window.len() == self.window.capacity() {
                self.pop();
            }
            self.window.push_back((t, x));
            for e in 0..3 {
                self.sum[e][0] += x[e][0];
                self.sum[e][1] += x[e][1];
            }
            while self.window.front().is_some_and(|f| f.0 <= t - stride) {
                self.pop();
            }
            let n = self.window.len() as f64;
            let spans = self.window.front().is_some_and(|f| t - f.0 >= stride - 2.0 * dt);
            err = f64::INFINITY;
            if spans {
                err = 0.0;
                for [sn, cs] in self.sum {
                    let resultant = sn.hypot(cs) / n;
                    err = err.max(if resultant < LOCK_MIN_RESULTANT { f64::INFINITY } else { sn.atan2(cs).abs() });
                }
            }
        }
        if err < LOCK_TOL {
            let since = *self.since.get_or_insert(t);
            if t - since >= stride {
                tr.t_locked = Some(since);
                tr.strides = Some(lf_touchdowns.iter().filter(|&&x| x >= tr.t_start && x < since).count());
            }
        } else {
            self.since = None;
        }
    }

    /// Drop the oldest sample, and take it off the sums.
    fn pop(&mut self) {
        if let Some((_, x)) = self.window.pop_front() {
            for e in 0..3 {
                self.sum[e][0] -= x[e][0];
                self.sum[e][1] -= x[e][1];
            }
        }
    }
}
