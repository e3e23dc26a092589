//! A tiny seeded PRNG (SplitMix64, Steele–Lea–Flood 2014) for reproducible random initial states
//! of the CPG network: uniform points in a disc of the complex plane. No `rand` dependency; the
//! same seed gives the same bits on every machine.

/// A complex number (the network's `C64`).
type C64 = nalgebra::Complex<f64>;

/// SplitMix64: 64 bits of state, passes BigCrush, one add and three xor-shift-multiplies per draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose whole future is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform (by area) in the closed disc |z| ≤ radius.
    pub fn in_disc(&mut self, radius: f64) -> C64 {
        let r = radius * self.next_f64().sqrt();
        let theta = std::f64::consts::TAU * self.next_f64();
        C64::from_polar(r, theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values_and_ranges() {
        // First output for seed 1234567 from the reference C implementation (Vigna's splitmix64.c).
        let mut g = SplitMix64::new(1_234_567);
        assert_eq!(g.next_u64(), 6_457_827_717_110_365_317);
        let mut g = SplitMix64::new(7);
        for _ in 0..10_000 {
            let u = g.next_f64();
            assert!((0.0..1.0).contains(&u));
            assert!(g.in_disc(2.0).norm() <= 2.0);
        }
    }
}
