//! Footfall feedback (off unless `gait.footfall_gain` > 0): the CPG locks the *commanded*
//! phases, but body pitch and roll can make a leg meet the ground early or late in its swing, so
//! the measured footfall pattern drifts from the gait table (a pace's hind pair a quarter cycle
//! early). At each touchdown of a hind leg, its footfall phase (fraction of the stride after LF's
//! latest touchdown) is compared with the target's, and the hind pair's foot paths are shifted in
//! time by `gain` × the error (at most ±[`MAX_HIND_SHIFT`] cycle). Per-leg shifts were tried
//! first: they break a trot (delaying one leg of a diagonal pair tips the body onto it, so it
//! lands *earlier*). The oscillators are untouched: their phase differences stay the designed
//! ones.

use std::f64::consts::TAU;

use crate::sim::analysis::Event;
use crate::cpg::Network;
use crate::control::schedule::Blend;

/// Footfall feedback starts after this many strides.
pub const FOOTFALL_SETTLE_STRIDES: f64 = 8.0;
/// Largest time shift of the hind pair's foot paths, cycles.
pub const MAX_HIND_SHIFT: f64 = 0.35;

/// The hind pair's time shift, and the reference it is measured from.
#[derive(Clone, Debug, Default)]
pub struct FootfallFeedback {
    /// The hind pair's foot paths delayed by this many cycles.
    pub hind_shift: f64,
    /// LF's latest touchdown, s (the footfall reference).
    lf_touchdown: Option<f64>,
}

impl FootfallFeedback {
    /// Take this tick's touchdowns (`events`) in, at gain `gain`, the network `net` running the
    /// parameters `blend` at ω₁ = `omega1` rad/s.
    pub fn step(&mut self, events: &[Option<Event>; 4], gain: f64, net: &Network, blend: &Blend, omega1: f64) {
        for ev in events.iter().flatten().filter(|e| e.touchdown) {
            let l = ev.leg;
            if l == 0 {
                self.lf_touchdown = Some(ev.t);
                continue;
            }
            // One shift for the hind pair, against the front pair: what moves the footfalls off
            // the table is body pitch (the hind hips low or high at touchdown); shared by both
            // hind legs so that left-right symmetric gaits stay symmetric.
            let Some(t0) = self.lf_touchdown.filter(|_| l >= 2) else { continue };
            // Only once the oscillators have grown and the start-up transient is over: acting on
            // the first strides' large, transient errors can push the gait off its pattern.
            let stride = TAU / (omega1 + blend.rhythm_offset).max(1e-6);
            let grown = net.amplitudes()[l] >= 0.9 * blend.amplitudes[l];
            if !grown || ev.t < FOOTFALL_SETTLE_STRIDES * stride {
                continue;
            }
            let target = crate::gait::footfall_of(blend.target)[l];
            let mut err = ((ev.t - t0) / stride - target).rem_euclid(1.0);
            if err > 0.5 {
                err -= 1.0;
            }
            self.hind_shift = (self.hind_shift - gain * err).clamp(-MAX_HIND_SHIFT, MAX_HIND_SHIFT);
        }
    }
}
