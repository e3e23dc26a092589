//! Joint PD: τ = kp (q* − q) + kd (q̇* − q̇) + τ_ff, clamped to the actuator's torque range.
//! One joint command per joint, as in legged_control and the MIT Cheetah software.

/// A joint command: target position (rad) and velocity (rad/s), gains (N·m/rad, N·m·s/rad) and a
/// feed-forward torque (N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointCommand {
    pub q_des: f64,
    pub qd_des: f64,
    pub kp: f64,
    pub kd: f64,
    pub tau_ff: f64,
}

impl JointCommand {
    /// The torque for measured position `q` and velocity `qd`, clamped to `[lo, hi]` N·m.
    #[inline]
    pub fn torque(&self, q: f64, qd: f64, range: [f64; 2]) -> f64 {
        (self.kp * (self.q_des - q) + self.kd * (self.qd_des - qd) + self.tau_ff).clamp(range[0], range[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_is_pd_law_and_clamps() {
        let c = JointCommand { q_des: 1.0, qd_des: 0.5, kp: 10.0, kd: 2.0, tau_ff: 0.25 };
        assert_eq!(c.torque(0.5, 0.0, [-100.0, 100.0]), 10.0 * 0.5 + 2.0 * 0.5 + 0.25);
        assert_eq!(c.torque(-10.0, 0.0, [-3.0, 3.0]), 3.0);
        assert_eq!(c.torque(10.0, 0.0, [-3.0, 3.0]), -3.0);
    }
}
