//! The leg mapping: oscillator states to twelve joint targets, one path for every gait. Per leg:
//! the stroke from the oscillator's amplitude (relative to the locked one), the phase (the hind
//! pair's footfall shift applied), the foot path ([`crate::control::leg::Trajectory`]), the stroke's shape
//! — straight ahead with the heading hold's step-length difference between the sides, or the
//! commanded velocity of the hip over the ground ([`Stroke`]) — the sway, foot placement and
//! posture ([`Balance`]), then the IK to angles and rates.

use std::f64::consts::TAU;

use super::command::{CommandFollower, CMD_YAW_CORRECTION_MAX};
use super::{JointTargets, LegGeometry, Modulation, Observation};
use crate::cpg::Network;
use crate::gait::GaitPreset;
use crate::control::leg::{Trajectory, TwoLink};
use crate::control::schedule::Blend;

/// The leg mapping's state: the robot's geometry, the heading to hold, and what it last made.
#[derive(Clone, Debug)]
pub struct LegMapping {
    pub geometry: LegGeometry,
    /// Yaw at the start, rad (the heading to hold).
    pub yaw0: f64,
    /// Ticks on which a foot target was out of the leg's reach (clamped by the IK).
    pub ik_clamped: u64,
    /// The last commands.
    pub out: JointTargets,
    /// The oscillator phases the last targets were made from, rad.
    pub phases: [f64; 4],
    /// Per leg, the stumble reflex's state in this swing.
    pub stumble: [Stumble; 4],
    /// Per leg, how many times the stumble reflex fired.
    pub stumbles: [u64; 4],
}

/// How this tick's strokes are shaped.
#[derive(Clone, Copy, Debug)]
enum Stroke {
    /// Straight ahead: the left legs' strokes × (1 + turn), the right legs' × (1 − turn); the
    /// sway's angle as a lateral offset (`tan_abd`) when balance corrections move the foot.
    Heading { turn: f64, tan_abd: f64 },
    /// Under a velocity command: each foot's stance stroke is the commanded velocity of its hip
    /// over the ground times the stance time `t_stance`, for the body velocity (vx, vy) and yaw
    /// rate r.
    Commanded { t_stance: f64, r: f64, vx: f64, vy: f64 },
}

impl LegMapping {
    /// Joint targets from the network's state, with the parameters `blend` at ω₁ = `omega1`, the
    /// hind pair's shift `hind_shift` (cycles), the command stage when a command is followed,
    /// the modulation's stroke caps, the yaw `yaw` (rad), the balance corrections and, for the
    /// stumble reflex, the feet's contact forces.
    #[allow(clippy::too_many_arguments)]
    pub fn map(&mut self, net: &Network, blend: &Blend, omega1: f64, hind_shift: f64, command: Option<&CommandFollower>, modulation: Option<&Modulation>, yaw: f64, balance: Option<Balance>, foot_force: Option<&[[f64; 3]; 4]>) {
        let phases = net.phases();
        self.phases = phases;
        let amps = net.amplitudes();
        let omega = omega1 + blend.rhythm_offset;
        let preset = blend.preset;
        let locked_amp = blend.amplitudes;
        let abduction = sway_abduction(&preset, phases, amps, locked_amp);
        let stroke = match command {
            // Heading correction: lengthen the steps on the side the robot turned towards.
            None => Stroke::Heading { turn: heading_turn(&preset, yaw - self.yaw0), tan_abd: if balance.is_some() { abduction.tan() } else { 0.0 } },
            // The yaw rate is the command's plus a correction towards the integrated heading,
            // r = r_cmd + K (ψ_ref − ψ), with K the heading hold's strength: a yaw error of 1 rad
            // makes the stride-length difference between the sides that `heading_gain` makes
            // straight ahead, K = heading_gain · L / (ȳ_h · D·2π/Ω). The forward and sideways
            // speeds get the command stage's integral trims.
            Some(c) => {
                let t_stance = preset.duty_factor * TAU / omega.max(1e-6);
                let y_mean = self.geometry.hip.iter().map(|h| h[1].abs()).sum::<f64>() / 4.0;
                let k_yaw = preset.heading_gain * preset.step_length / (y_mean.max(1e-3) * t_stance);
                let cmd = c.now;
                let r = cmd.yaw_rate_radps + (k_yaw * (c.yaw_ref - yaw)).clamp(-CMD_YAW_CORRECTION_MAX, CMD_YAW_CORRECTION_MAX);
                Stroke::Commanded { t_stance, r, vx: cmd.vx_mps + c.trim[0], vy: cmd.vy_mps + c.trim[1] }
            }
        };
        for l in 0..4 {
            let cap = modulation.map_or(1.0, |m| m.amplitude[l].max(1.0));
            let a = (amps[l] / locked_amp[l]).clamp(0.0, cap);
            let shift = if l >= 2 { hind_shift } else { 0.0 };
            let phi = phases[l] - TAU * shift;
            let hip = self.geometry.hip[l];
            let leg: TwoLink = self.geometry.leg[l];
            match stroke {
                Stroke::Heading { turn, tan_abd } => {
                    let left = l % 2 == 0;
                    let side = if left { 1.0 + turn } else { 1.0 - turn };
                    let traj = Trajectory {
                        step_length: preset.step_length,
                        step_height: preset.step_height,
                        body_height: preset.body_height,
                        duty_factor: preset.duty_factor,
                        foot_radius: self.geometry.foot_radius[l],
                        x_offset: preset.foot_x_offset,
                    };
                    let mut f = traj.foot(phi, a * side);
                    if let Some(force) = foot_force {
                        self.stumble_lift(l, &mut f, phi, &preset, force[l], yaw);
                    }
                    self.out.stance[l] = f.stance;
                    let (x, z, abd) = match &balance {
                        None => (f.x, f.z, abduction),
                        Some(b) => {
                            // Placement moves the swing's end (growing through the swing, held
                            // through the stance); posture moves the foot down under a low hip.
                            let w = if f.stance { 1.0 } else { swing_progress(phi, preset.duty_factor) };
                            let dz = preset.posture_gain * (hip[0] * b.sin_pitch - hip[1] * b.sin_roll);
                            let (x, z) = (f.x + w * a * b.place_x, f.z - dz);
                            // The sway's angle as a lateral offset, plus the lateral placement.
                            let y = -f.z * tan_abd + w * a * b.place_y;
                            (x, -y.hypot(z), y.atan2(-z))
                        }
                    };
                    let (q, rates, clamped) = leg.inverse_dir(x, z, f.dx * omega, f.dz * omega, self.geometry.knee_forward[l]);
                    self.ik_clamped += clamped as u64;
                    set_leg(&mut self.out, l, [abd, q[0], q[1]], [0.0, rates[0], rates[1]]);
                }
                Stroke::Commanded { t_stance, r, vx, vy } => {
                    // A unit stroke: the foot path's fore-aft coordinate u runs +a/2 → −a/2 in
                    // stance.
                    let traj = Trajectory {
                        step_length: 1.0,
                        step_height: preset.step_height,
                        body_height: preset.body_height,
                        duty_factor: preset.duty_factor,
                        foot_radius: self.geometry.foot_radius[l],
                        x_offset: 0.0,
                    };
                    let mut f = traj.foot(phi, a);
                    if let Some(force) = foot_force {
                        self.stumble_lift(l, &mut f, phi, &preset, force[l], yaw);
                    }
                    self.out.stance[l] = f.stance;
                    // The hip at (x_h, y_h) moves at (vx − r y_h, vy + r x_h): the foot sweeps
                    // that × the stance time backwards (and sideways) under it.
                    let (sx, sy) = ((vx - r * hip[1]) * t_stance, (vy + r * hip[0]) * t_stance);
                    // The sway stays an abduction angle added after the IK (as straight ahead:
                    // the walk's sway was tuned as that angle, with the roll it brings).
                    let (mut x, mut y, mut z) = (preset.foot_x_offset + sx * f.x, sy * f.x, f.z);
                    let (dx, dy, dz) = (sx * f.dx, sy * f.dx, f.dz);
                    if let Some(b) = &balance {
                        let w = if f.stance { 1.0 } else { swing_progress(phi, preset.duty_factor) };
                        x += w * a * b.place_x;
                        y += w * a * b.place_y;
                        z -= preset.posture_gain * (hip[0] * b.sin_pitch - hip[1] * b.sin_roll);
                    }
                    // Abduction IK with the leg's offset from the abduction axis: the straight
                    // leg's line (o_y, o_z − L) turned by θ about +x must reach the foot target
                    // (y_f, z_f), relative to the abduction joint. So L = o_z + √(r² − o_y²)
                    // with r = |(y_f, z_f)|, θ = atan2(z_f, y_f) − atan2(o_z − L, o_y).
                    // (Turning about the hip joint instead, as straight ahead, lifts or lowers a
                    // foot by o_y sin θ: a centimetre for a 0.2 m/s sideways stroke, and the
                    // trailing side's feet scuff.)
                    let [oy, oz] = self.geometry.abd[l];
                    let (yf, zf) = (oy + y, oz + z);
                    let r2 = yf * yf + zf * zf;
                    let s = (r2 - oy * oy).max(1e-9).sqrt();
                    let len = oz + s;
                    let abd = zf.atan2(yf) - (oz - len).atan2(oy) + abduction;
                    let dlen = (yf * dy + zf * dz) / s;
                    let dabd = (yf * dz - zf * dy) / r2.max(1e-12) + oy * dlen / r2.max(1e-12);
                    let (z_leg, dz_leg) = (-len, -dlen);
                    let (q, rates, clamped) = leg.inverse_dir(x, z_leg, dx * omega, dz_leg * omega, self.geometry.knee_forward[l]);
                    self.ik_clamped += clamped as u64;
                    set_leg(&mut self.out, l, [abd, q[0], q[1]], [dabd * omega, rates[0], rates[1]]);
                }
            }
        }
        self.out.kp = preset.kp;
        self.out.kd = preset.kd;
        self.out.scale = preset.stiffness_scale;
        self.out.weight_feedforward = preset.weight_feedforward;
        self.out.balance = preset.balance;
        self.out.stride_time = TAU / omega.max(1e-6);
        self.out.stance_time = preset.duty_factor * self.out.stride_time;
        self.out.body_velocity = command.map(|c| [c.now.vx_mps, c.now.vy_mps]);
    }
}

/// A swinging leg's state for the stumble reflex.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Stumble {
    /// In stance, or swinging with the foot not yet off the ground.
    #[default]
    Down,
    /// Swinging, the foot off the ground.
    Airborne,
    /// The reflex fired at this fraction of the swing, with the foot target this far forward of
    /// the hip, m.
    Fired(f64, f64),
}

impl LegMapping {
    /// The stumble reflex on leg `l`'s foot target `f` at phase `phi`, with the foot's measured
    /// contact force `force` (ground on foot, world frame, N) and the
    /// heading `yaw`: a swinging foot that has left the ground and meets resistance before the
    /// last tenth of its swing, a contact force above the contact threshold pushing it back
    /// (against the heading) more than up, as a riser's face does and the ground it scuffs or
    /// lands on does not, fires the reflex once for that swing. The foot is then lifted by
    /// `stumble_height` within the first quarter of what is left of the swing, held there, and
    /// set down onto its path by touchdown (so the stance starts where the path does), and held
    /// back where it met the obstacle until it is half way up (Tekken's flexion, then extension).
    fn stumble_lift(&mut self, l: usize, f: &mut crate::control::leg::FootTarget, phi: f64, preset: &GaitPreset, force: [f64; 3], yaw: f64) {
        if f.stance {
            self.stumble[l] = Stumble::Down;
            return;
        }
        let u = swing_fraction(phi, preset.duty_factor);
        let size = (force[0] * force[0] + force[1] * force[1] + force[2] * force[2]).sqrt();
        let touching = size > self.geometry.contact_on_n;
        let back = -(force[0] * yaw.cos() + force[1] * yaw.sin());
        match self.stumble[l] {
            Stumble::Down if !touching => self.stumble[l] = Stumble::Airborne,
            Stumble::Airborne if touching && u < 0.9 && back > force[2].max(0.0) => {
                self.stumble[l] = Stumble::Fired(u, f.x);
                self.stumbles[l] += 1;
            }
            _ => {}
        }
        if let Stumble::Fired(u0, x0) = self.stumble[l] {
            // w: the fraction of the swing left when it fired that has gone since.
            let w = ((u - u0) / (1.0 - u0).max(1e-9)).clamp(0.0, 1.0);
            let smooth = |a: f64, b: f64, x: f64| {
                let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
                t * t * (3.0 - 2.0 * t)
            };
            // Up within the first quarter, held, down to the path by touchdown; the foot held
            // back where it met the obstacle until it is half up, then on along its path.
            f.z += preset.stumble_height * (smooth(0.0, 0.25, w) - smooth(0.75, 1.0, w));
            f.x = x0 + (f.x - x0) * smooth(0.15, 0.4, w);
        }
    }
}

/// The posture and placement corrections of one tick.
///
/// *Posture* (attitude by leg length): each foot target is moved down by `posture_gain` ×
/// (x_i sin θ − y_i sin ψ), with (x_i, y_i) the hip in the trunk frame, θ the pitch (nose down
/// positive) and ψ the roll (left side up positive): the legs under a low hip extend, those under
/// a high hip shorten, so the stance legs level the trunk, and a swinging foot meets the ground
/// at the phase its path says although the trunk is tilted. (Rotating the foot paths into the
/// level frame instead, the obvious alternative, is positive feedback for stance legs: turning a
/// grounded leg towards the vertical turns the trunk the other way. Measured: the trot falls.)
///
/// *Placement* (Raibert): the touchdown point moves by `placement_gain` × √(h/g) × (v −
/// v_nominal) forward and × the lateral velocity sideways; the offset grows through the swing and
/// is held through the stance.
#[derive(Clone, Copy, Debug)]
pub struct Balance {
    sin_pitch: f64,
    sin_roll: f64,
    /// Touchdown point offsets, forward and left, m.
    place_x: f64,
    place_y: f64,
}

impl Balance {
    /// The corrections from what was measured (`obs`), for `preset` at the locked rhythm `omega`
    /// rad/s; under a velocity command `command` the feet are placed against the commanded
    /// velocity instead of the nominal one (the MIT Cheetah's k (v − v_cmd)).
    pub fn of(obs: &Observation<'_>, preset: &GaitPreset, omega: f64, command: Option<&CommandFollower>) -> Self {
        // Raibert: v_nominal = stance stroke / stance time; capture time √(h/g).
        let t_capture = (preset.body_height / crate::sim::analysis::G).sqrt();
        let (v_nominal, v_lateral) = match command {
            Some(c) => (c.now.vx_mps, c.now.vy_mps),
            None => (preset.step_length * omega / (TAU * preset.duty_factor), 0.0),
        };
        let k = preset.placement_gain * t_capture;
        Balance {
            sin_pitch: obs.attitude[1].sin(),
            sin_roll: obs.attitude[0].sin(),
            place_x: k * (obs.forward_speed - v_nominal),
            place_y: k * (obs.lateral_speed - v_lateral),
        }
    }
}

/// Leg `l`'s targets (abduction, hip, knee): angles, rad, and rates, rad/s.
fn set_leg(out: &mut JointTargets, l: usize, q: [f64; 3], qd: [f64; 3]) {
    out.q_des[3 * l..3 * l + 3].copy_from_slice(&q);
    out.qd_des[3 * l..3 * l + 3].copy_from_slice(&qd);
}

/// The fraction of its swing a leg at phase `phi` has gone through, in [0, 1] (linear in the
/// phase; 0 through the stance).
fn swing_fraction(phi: f64, duty: f64) -> f64 {
    let s = crate::angle::rem_tau(phi) / TAU;
    ((s - duty) / (1.0 - duty)).clamp(0.0, 1.0)
}

/// How far a leg at phase `phi` is through its swing, in [0, 1] (smooth: 0 at liftoff, 1 at
/// touchdown).
fn swing_progress(phi: f64, duty: f64) -> f64 {
    0.5 * (1.0 - (std::f64::consts::PI * swing_fraction(phi, duty)).cos())
}

/// Heading correction: the relative step-length difference between the sides for a yaw error
/// `yaw_err` (rad), limited to ±0.5.
pub fn heading_turn(preset: &GaitPreset, yaw_err: f64) -> f64 {
    (preset.heading_gain * yaw_err).clamp(-0.5, 0.5)
}

/// Lateral sway as an abduction angle (rad): shift the body away from the legs in (or near)
/// swing. Each leg adds a raised cosine centred on its swing, signed by its side; legs of one
/// side swinging in antiphase (trot, bound) cancel, so only walks and pace sway. Scaled by the
/// smallest relative amplitude (the soft start).
pub fn sway_abduction(preset: &GaitPreset, phases: [f64; 4], amps: [f64; 4], locked_amp: [f64; 4]) -> f64 {
    let mut sway = 0.0;
    if preset.sway > 0.0 {
        let centre = 0.5 * (1.0 + preset.duty_factor);
        for (l, &phi) in phases.iter().enumerate() {
            let side = if l % 2 == 0 { 1.0 } else { -1.0 };
            let s = phi / TAU - centre;
            sway -= side * 0.5 * (1.0 + (TAU * s).cos());
        }
        sway *= preset.sway * amps.iter().zip(&locked_amp).map(|(a, r)| (a / r).min(1.0)).fold(1.0, f64::min);
    }
    (-sway / preset.body_height).clamp(-0.5, 0.5).asin()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::leg::FootTarget;

    fn mapping() -> LegMapping {
        let geometry = crate::control::tests::geometry();
        LegMapping { geometry, yaw0: 0.0, ik_clamped: 0, out: JointTargets::default(), phases: [0.0; 4], stumble: [Stumble::Down; 4], stumbles: [0; 4] }
    }

    /// The phase at swing fraction `u` for duty factor `d`.
    fn phase(u: f64, d: f64) -> f64 {
        TAU * (d + u * (1.0 - d))
    }

    fn swing(x: f64) -> FootTarget {
        FootTarget { x, z: -0.2, dx: 0.0, dz: 0.0, stance: false }
    }

    #[test]
    fn the_stumble_reflex_fires_once_on_a_backward_push_after_lift_off() {
        let p = GaitPreset { stumble_height: 0.06, ..crate::gait::Gait::Walk.preset() };
        let d = p.duty_factor;
        let (air, riser, ground) = ([0.0; 3], [-30.0, 0.0, 10.0], [2.0, 0.0, 30.0]);
        let mut m = mapping();
        // Still loaded at the swing's start (lift-off lags the phase): not a stumble, even when
        // pushed back.
        let mut f = swing(0.0);
        m.stumble_lift(0, &mut f, phase(0.05, d), &p, riser, 0.0);
        assert_eq!((m.stumble[0], m.stumbles[0], f.z), (Stumble::Down, 0, -0.2));
        // Off the ground, then landing on the ground (pushed up more than back): not a stumble.
        m.stumble_lift(0, &mut swing(0.0), phase(0.1, d), &p, air, 0.0);
        assert_eq!(m.stumble[0], Stumble::Airborne);
        m.stumble_lift(0, &mut swing(0.0), phase(0.3, d), &p, ground, 0.0);
        assert_eq!(m.stumbles[0], 0);
        // Pushed back against the heading (+y here: yaw 90°, a riser facing −y): fires once.
        m.stumble_lift(0, &mut swing(0.04), phase(0.4, d), &p, [0.0, -30.0, 10.0], std::f64::consts::FRAC_PI_2);
        assert!(matches!(m.stumble[0], Stumble::Fired(u0, x0) if (u0 - 0.4).abs() < 1e-12 && x0 == 0.04) && m.stumbles[0] == 1, "{:?}", m.stumble[0]);
        m.stumble_lift(0, &mut swing(0.05), phase(0.45, d), &p, riser, std::f64::consts::FRAC_PI_2);
        assert_eq!(m.stumbles[0], 1, "once per swing");
        // The lift: full height from a quarter of what is left of the swing to three quarters,
        // none at touchdown; the foot held back at x0 while it rises, on its path later.
        let at = |m: &mut LegMapping, u: f64, x: f64| {
            let mut f = swing(x);
            m.stumble_lift(0, &mut f, phase(u, d), &p, air, 0.0);
            f
        };
        let w = |frac: f64| 0.4 + frac * 0.6;
        let f = at(&mut m, w(0.1), 0.2);
        assert!(f.z > -0.2 && f.z < -0.2 + 0.06 && (f.x - 0.04).abs() < 1e-12, "{f:?}");
        let f = at(&mut m, w(0.5), 0.2);
        assert!((f.z - (-0.2 + 0.06)).abs() < 1e-12 && (f.x - 0.2).abs() < 1e-12, "{f:?}");
        let f = at(&mut m, 1.0, 0.2);
        assert!((f.z + 0.2).abs() < 1e-12, "{f:?}");
        // A new stance resets it; the next swing can fire again.
        let mut st = FootTarget { stance: true, ..swing(0.0) };
        m.stumble_lift(0, &mut st, 0.1, &p, ground, 0.0);
        assert_eq!(m.stumble[0], Stumble::Down);
        // Another leg is untouched throughout.
        assert_eq!((m.stumble[1], m.stumbles[1]), (Stumble::Down, 0));
    }
}
