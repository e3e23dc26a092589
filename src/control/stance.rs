//! Stance forces from the body's needs: a virtual-model balance controller (the MIT Cheetah 3's
//! balance controller, solved as a regularized least-squares problem instead of a QP, then held
//! inside the friction cones).
//!
//! The trunk is treated as one rigid body of the robot's mass and composite inertia at its centre
//! of mass. The wrench it needs ([`BodyGains::wrench`]) is its weight, damping of the vertical
//! velocity, a velocity servo in the plane towards the gait's nominal (or commanded) velocity,
//! and a PD on roll and pitch; the gains come from the body (mass, inertia) and the gait's stance
//! time, not from a table. [`distribute`] shares that wrench among the feet on the ground: the
//! forces f (ground on foot) minimize ‖S (A f − W)‖² + α ‖f‖², A = [I … I; [r₁]× … [rₙ]×] with
//! rᵢ the foot relative to the centre of mass, so that with three or four feet the wrench is met
//! and the weight falls on the feet in proportion to how near the centre of mass they are; with
//! two feet (a trot's diagonal) the one torque they cannot make (about the line between them) is
//! left to the foot paths. Each force is then clipped into its foot's friction cone (f_z ≥ 0,
//! |f_xy| ≤ μ f_z). The joint torques are τ = −Jᵀ f through the foot's Jacobian (in
//! [`crate::sim::Sim`]). Pure: no MuJoCo types.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::sim::analysis::G;

/// The torque rows' length scale in the least squares, m: a moment error of L · 1 N counts as a
/// force error of 1 N.
const MOMENT_LENGTH: f64 = 0.2;

/// The least squares' row weights (fx, fy, fz, τx, τy, τz): the vertical force and the trunk's
/// attitude before the plane's forces and the yaw (as the MIT Cheetah 3's balance controller).
const ROW_WEIGHT: [f64; 6] = [1.0, 1.0, 10.0, 10.0, 10.0, 1.0];

/// The regularization α relative to the row weights: the smallest forces that do the job.
const REGULARIZATION: f64 = 1e-3;

/// The balance loop's damping ratio (critical).
pub const ZETA: f64 = 1.0;

/// The body the balance controller holds: mass and composite inertia at the centre of mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// kg
    pub mass: f64,
    /// Composite inertia about the centre of mass, world axes at the standing pose
    /// (xx, yy, zz), kg·m².
    pub inertia: [f64; 3],
}

/// The measured state of the trunk, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyState {
    /// Velocity of the base, m/s.
    pub velocity: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
    /// Angular velocity, world axes, rad/s.
    pub omega: [f64; 3],
}

/// The balance loop's gains for one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyGains {
    /// Natural frequency, rad/s.
    pub omega_n: f64,
    /// The fraction of the wrench asked for (`gait.balance`).
    pub gain: f64,
}

impl BodyGains {
    /// The gains for a stance of `t_stance` s at control period `h` s: a natural frequency at
    /// which a critically damped correction settles within the stance (ω = 4 / T_stance, the
    /// time constant a quarter of it), capped where a velocity feedback held over a control tick
    /// stays well inside its stability limit (ω h ≤ 1/2, twice ζ ω h ≤ 1 against the bound 2).
    pub fn of(t_stance: f64, h: f64, gain: f64) -> Self {
        let omega_n = (4.0 / t_stance.max(1e-3)).min(0.5 / h);
        BodyGains { omega_n, gain }
    }

    /// The wrench (force, N; torque about the centre of mass, N·m; world frame) the trunk needs
    /// from the ground: its weight, and a critically damped servo of its velocity towards
    /// `v_des` (world, m/s; [`Ground::velocity`] for a command), within a weight's worth of
    /// force; roll and pitch held at the ground plane's (level on the flat: the trunk follows a
    /// slope), the yaw left to the heading hold.
    pub fn wrench(&self, body: &Body, s: &BodyState, v_des: [f64; 3], ground: &Ground) -> [f64; 6] {
        let (w, z) = (self.omega_n, ZETA);
        let m = body.mass;
        let d = 2.0 * z * w;
        let k = w * w;
        let (sy, cy) = s.rpy[2].sin_cos();
        let along = ground.along([cy, sy, 0.0]);
        let left = ground.along([-sy, cy, 0.0]);
        let mut servo = m * d * (Vector3::from(v_des) - Vector3::from(s.velocity));
        let cap = m * G;
        if servo.norm() > cap {
            servo *= cap / servo.norm();
        }
        let force = Vector3::new(0.0, 0.0, m * G) + servo;
        // The attitude the plane gives: pitch nose down positive (the rise along the heading
        // pitches the nose up), roll left side up positive.
        let pitch = -along[2].atan2(along.xy().norm());
        let roll = left[2].atan2(left.xy().norm());
        let [ix, iy, _] = body.inertia;
        let tx = ix * (k * (roll - s.rpy[0]) - d * s.omega[0]);
        let ty = iy * (k * (pitch - s.rpy[1]) - d * s.omega[1]);
        let g = self.gain;
        [g * force[0], g * force[1], g * force[2], g * tx, g * ty, 0.0]
    }
}

/// The ground's plane under the robot, as the stance feet found it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ground {
    /// Unit normal, world frame, pointing up.
    pub normal: [f64; 3],
}

impl Ground {
    /// Level ground.
    pub const LEVEL: Ground = Ground { normal: [0.0, 0.0, 1.0] };

    /// The plane z = a x + b y + c through the four feet's last contact points `p` in the least
    /// squares sense; `None` when the points do not span a plane (all on one line).
    pub fn fit(p: &[[f64; 3]; 4]) -> Option<Ground> {
        let c = p.iter().fold([0.0; 3], |acc, q| [acc[0] + q[0] / 4.0, acc[1] + q[1] / 4.0, acc[2] + q[2] / 4.0]);
        let (mut sxx, mut sxy, mut syy, mut sxz, mut syz) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for q in p {
            let (x, y, z) = (q[0] - c[0], q[1] - c[1], q[2] - c[2]);
            sxx += x * x;
            sxy += x * y;
            syy += y * y;
            sxz += x * z;
            syz += y * z;
        }
        let det = sxx * syy - sxy * sxy;
        if det <= 1e-12 * (sxx + syy).powi(2).max(1e-300) {
            return None;
        }
        let a = (sxz * syy - syz * sxy) / det;
        let b = (syz * sxx - sxz * sxy) / det;
        let n = Vector3::new(-a, -b, 1.0).normalize();
        Some(Ground { normal: [n[0], n[1], n[2]] })
    }

    /// The velocity `v` (forward and left of the heading `yaw` rad, m/s) carried along the plane
    /// (so that across it the velocity asked for is none), world frame.
    pub fn velocity(&self, yaw: f64, v: [f64; 2]) -> [f64; 3] {
        let (s, c) = yaw.sin_cos();
        let w = self.along([c, s, 0.0]) * v[0] + self.along([-s, c, 0.0]) * v[1];
        [w[0], w[1], w[2]]
    }

    /// The horizontal direction `h` carried onto the plane (its vertical part added so that it
    /// lies in the plane), unit length.
    pub fn along(&self, h: [f64; 3]) -> Vector3<f64> {
        let n = self.normal;
        let z = -(n[0] * h[0] + n[1] * h[1]) / n[2].max(1e-6);
        Vector3::new(h[0], h[1], z).normalize()
    }
}

fn skew(r: [f64; 3]) -> Matrix3<f64> {
    Matrix3::new(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0)
}

/// The ground forces (on the feet, world frame, N) that make `wrench` (see [`BodyGains::wrench`])
/// with the feet `on[i]` at `r[i]` relative to the centre of mass (m), each inside its friction
/// cone of coefficient `mu[i]`; feet not on the ground get none. Solved in its dual form
/// f = Aᵀ (A Aᵀ + α S⁻¹)⁻¹ W (the push-through identity of the weighted, regularized least
/// squares): a 6 × 6 Cholesky, whatever the number of feet.
pub fn distribute(r: &[[f64; 3]; 4], on: [bool; 4], mu: [f64; 4], wrench: [f64; 6], ground: &Ground) -> [[f64; 3]; 4] {
    let mut out = [[0.0; 3]; 4];
    let n = on.iter().filter(|&&o| o).count();
    if n == 0 {
        return out;
    }
    // The torques the feet cannot make by their vertical forces are left out of the problem
    // (their rows projected away), so that the least squares does not buy them with a net force
    // in the plane that would push the trunk off its path: with two feet, the torque about the
    // line between them (a trot's tipping about its diagonal, which the next pair's touchdown
    // takes out); with one foot, both horizontal torques.
    // The force asked for likewise (its part across asked to be none): with two feet, a force in
    // the plane across their line tips the trunk about that line, which they cannot resist; with
    // one foot, any force in the plane.
    let (p, pf) = match n {
        1 => {
            let vertical = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 1.0));
            (vertical, vertical)
        }
        2 => {
            let mut it = (0..4).filter(|&i| on[i]);
            let (a, b) = (it.next().unwrap_or(0), it.next().unwrap_or(0));
            let line = Vector3::new(r[b][0] - r[a][0], r[b][1] - r[a][1], 0.0);
            match line.try_normalize(1e-9) {
                Some(u) => {
                    let across = Vector3::z().cross(&u);
                    (Matrix3::identity() - u * u.transpose(), Matrix3::identity() - across * across.transpose())
                }
                None => (Matrix3::identity(), Matrix3::identity()),
            }
        }
        _ => (Matrix3::identity(), Matrix3::identity()),
    };
    // A = [I; P [r]× / L] per foot (6 × 3 blocks); A Aᵀ = Σ blocks Bᵢ Bᵢᵀ.
    let blocks: [Option<(Matrix3<f64>, Matrix3<f64>)>; 4] = std::array::from_fn(|i| on[i].then(|| (Matrix3::identity(), p * skew(r[i]) / MOMENT_LENGTH)));
    let mut aat = Matrix6::<f64>::zeros();
    for (top, bottom) in blocks.iter().flatten() {
        let mut b = nalgebra::Matrix6x3::<f64>::zeros();
        b.fixed_view_mut::<3, 3>(0, 0).copy_from(top);
        b.fixed_view_mut::<3, 3>(3, 0).copy_from(bottom);
        aat += b * b.transpose();
    }
    for k in 0..6 {
        aat[(k, k)] += REGULARIZATION / ROW_WEIGHT[k];
    }
    let tau = p * Vector3::new(wrench[3], wrench[4], wrench[5]) / MOMENT_LENGTH;
    let force = pf * Vector3::new(wrench[0], wrench[1], wrench[2]);
    let w = Vector6::new(force[0], force[1], force[2], tau[0], tau[1], tau[2]);
    let Some(chol) = aat.cholesky() else { return out };
    let y = chol.solve(&w);
    let (yf, ym) = (Vector3::new(y[0], y[1], y[2]), Vector3::new(y[3], y[4], y[5]));
    for (i, b) in blocks.iter().enumerate() {
        if let Some((top, bottom)) = b {
            let f = top.transpose() * yf + bottom.transpose() * ym;
            out[i] = friction_cone([f[0], f[1], f[2]], mu[i], ground.normal);
        }
    }
    out
}

/// `f` clipped into the cone about the ground's normal `n`: f·n ≥ 0, |f − (f·n) n| ≤ μ f·n (the
/// tangential part shortened).
pub fn friction_cone(f: [f64; 3], mu: f64, n: [f64; 3]) -> [f64; 3] {
    let (f, n) = (Vector3::from(f), Vector3::from(n));
    let normal = f.dot(&n).max(0.0);
    let mut tangential = f - f.dot(&n) * n;
    let t = tangential.norm();
    if t > mu * normal {
        tangential *= mu * normal / t;
    }
    let out = normal * n + tangential;
    [out[0], out[1], out[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(f: &[[f64; 3]; 4], r: &[[f64; 3]; 4]) -> [f64; 6] {
        let mut w = [0.0; 6];
        for i in 0..4 {
            let fv = Vector3::from(f[i]);
            let m = Vector3::from(r[i]).cross(&fv);
            for k in 0..3 {
                w[k] += fv[k];
                w[3 + k] += m[k];
            }
        }
        w
    }

    const FEET: [[f64; 3]; 4] = [[0.19, 0.13, -0.27], [0.19, -0.13, -0.27], [-0.19, 0.13, -0.27], [-0.19, -0.13, -0.27]];

    #[test]
    fn four_feet_around_the_centre_share_the_weight_equally() {
        let mg = 12.0 * G;
        let f = distribute(&FEET, [true; 4], [0.6; 4], [0.0, 0.0, mg, 0.0, 0.0, 0.0], &Ground::LEVEL);
        for fi in &f {
            assert!((fi[2] - mg / 4.0).abs() < 1e-3 * mg, "{f:?}");
            assert!(fi[0].abs() < 1e-6 * mg && fi[1].abs() < 1e-6 * mg);
        }
    }

    #[test]
    fn three_feet_carry_the_weight_by_the_centres_barycentric_coordinates() {
        // The centre of mass at the origin; feet LF, RF, LH; the weight on each foot is the
        // barycentric coordinate of the origin's projection in their triangle (moment balance).
        let r = [FEET[0], FEET[1], FEET[2], [0.0; 3]];
        let on = [true, true, true, false];
        let mg = 100.0;
        let f = distribute(&r, on, [1.0; 4], [0.0, 0.0, mg, 0.0, 0.0, 0.0], &Ground::LEVEL);
        let (a, b, c) = (r[0], r[1], r[2]);
        let area = |p: [f64; 3], q: [f64; 3], s: [f64; 3]| 0.5 * ((q[0] - p[0]) * (s[1] - p[1]) - (s[0] - p[0]) * (q[1] - p[1]));
        let o = [0.0; 3];
        let whole = area(a, b, c);
        let bary = [area(o, b, c) / whole, area(a, o, c) / whole, area(a, b, o) / whole];
        for i in 0..3 {
            assert!((f[i][2] - bary[i] * mg).abs() < 0.02 * mg, "foot {i}: {} vs {}", f[i][2], bary[i] * mg);
        }
        assert_eq!(f[3], [0.0; 3]);
        let w = total(&f, &r);
        assert!((w[2] - mg).abs() < 0.01 * mg && w[3].abs() < 0.01 * mg * 0.2 && w[4].abs() < 0.01 * mg * 0.2, "{w:?}");
    }

    #[test]
    fn a_diagonal_pair_makes_what_it_can_resist_and_nothing_across_its_line() {
        // LF and RH: a force and a torque asked for. The pair makes the force's part along its
        // line and the torque's part across it (vertical forces), and neither the force across
        // the line nor the torque about it (which would tip the trunk about the line unopposed).
        let r = [FEET[0], [0.0; 3], [0.0; 3], FEET[3]];
        let on = [true, false, false, true];
        let want = [5.0, 0.0, 100.0, 0.0, 3.0, 0.0];
        let f = distribute(&r, on, [0.6; 4], want, &Ground::LEVEL);
        let w = total(&f, &r);
        let u = (Vector3::from(FEET[3]) - Vector3::from(FEET[0])).xy().normalize();
        let (u, across) = (Vector3::new(u[0], u[1], 0.0), Vector3::new(-u[1], u[0], 0.0));
        let made_force = Vector3::new(w[0], w[1], w[2]);
        assert!((w[2] - 100.0).abs() < 0.5, "{w:?}");
        assert!((made_force.dot(&u) - 5.0 * u[0]).abs() < 0.1 && made_force.dot(&across).abs() < 0.1, "{w:?}");
        let made = Vector3::new(w[3], w[4], w[5]);
        let asked = Vector3::new(want[3], want[4], want[5]);
        assert!((made.dot(&across) - asked.dot(&across)).abs() < 0.1, "{made:?}");
        for i in [0, 3] {
            assert!(f[i][0].hypot(f[i][1]) <= 0.6 * f[i][2] + 1e-9);
        }
        // The weight alone, with the centre of mass off the diagonal: the feet carry it with
        // no net force in the plane.
        let off = [[FEET[0][0] - 0.02, FEET[0][1], FEET[0][2]], [0.0; 3], [0.0; 3], [FEET[3][0] - 0.02, FEET[3][1], FEET[3][2]]];
        let w = total(&distribute(&off, on, [0.6; 4], [0.0, 0.0, 100.0, 0.0, 0.0, 0.0], &Ground::LEVEL), &off);
        assert!((w[2] - 100.0).abs() < 0.5 && w[0].hypot(w[1]) < 0.5, "{w:?}");
    }

    #[test]
    fn the_plane_through_four_feet_is_the_ground_they_stand_on() {
        // Feet on the plane z = 0.2 x − 0.1 y + 0.05 (a slope of 11.3° along x, 5.7° across):
        // the fitted normal is (−0.2, 0.1, 1) normalized, exactly (the points are on it).
        let on_plane = |x: f64, y: f64| [x, y, 0.2 * x - 0.1 * y + 0.05];
        let p = [on_plane(0.2, 0.13), on_plane(0.21, -0.12), on_plane(-0.18, 0.14), on_plane(-0.2, -0.13)];
        let g = Ground::fit(&p).unwrap();
        let want = Vector3::new(-0.2, 0.1, 1.0).normalize();
        assert!((Vector3::from(g.normal) - want).norm() < 1e-12, "{:?}", g.normal);
        // Four feet on a line span no plane.
        assert!(Ground::fit(&[[0.0; 3], [0.1, 0.0, 0.0], [0.2, 0.0, 0.01], [0.3, 0.0, 0.0]]).is_none());
        // The heading carried onto the plane lies in it.
        let a = g.along([1.0, 0.0, 0.0]);
        assert!(a.dot(&want).abs() < 1e-12 && (a.norm() - 1.0).abs() < 1e-12 && a[2] > 0.0);
    }

    #[test]
    fn forces_stay_in_their_friction_cones_and_off_the_ground_get_none() {
        let mg = 100.0;
        let f = distribute(&FEET, [true, false, true, true], [0.5; 4], [80.0, -60.0, mg, 4.0, -3.0, 2.0], &Ground::LEVEL);
        assert_eq!(f[1], [0.0; 3]);
        for fi in f {
            assert!(fi[2] >= 0.0 && fi[0].hypot(fi[1]) <= 0.5 * fi[2] + 1e-9, "{fi:?}");
        }
        assert_eq!(distribute(&FEET, [false; 4], [0.5; 4], [0.0, 0.0, mg, 0.0, 0.0, 0.0], &Ground::LEVEL), [[0.0; 3]; 4]);
        assert_eq!(friction_cone([3.0, 4.0, 10.0], 0.25, [0.0, 0.0, 1.0]), [1.5, 2.0, 10.0]);
        assert_eq!(friction_cone([3.0, 4.0, -1.0], 0.25, [0.0, 0.0, 1.0]), [0.0, 0.0, 0.0]);
        // On a 30° slope rising along x, the weight of a standing body (straight down) is
        // outside a cone of μ = 0.5 < tan 30° and is clipped to its edge: the tangential part
        // μ times the normal one.
        let (s30, c30) = 30f64.to_radians().sin_cos();
        let n = [-s30, 0.0, c30];
        let f = Vector3::from(friction_cone([0.0, 0.0, 100.0], 0.5, n));
        let nv = Vector3::from(n);
        let normal = f.dot(&nv);
        assert!((normal - 100.0 * c30).abs() < 1e-9);
        assert!(((f - normal * nv).norm() - 0.5 * normal).abs() < 1e-9);
    }

    #[test]
    fn the_wrench_is_the_weight_at_rest_and_opposes_each_error() {
        let body = Body { mass: 12.0, inertia: [0.1, 0.3, 0.35] };
        let g = BodyGains::of(0.2, 0.002, 1.0);
        assert!((g.omega_n - 20.0).abs() < 1e-12);
        assert_eq!(BodyGains::of(0.2, 0.05, 1.0).omega_n, 10.0);
        let rest = g.wrench(&body, &BodyState::default(), [0.0; 3], &Ground::LEVEL);
        assert_eq!(rest, [0.0, 0.0, 12.0 * G, 0.0, 0.0, 0.0]);
        let s = BodyState { velocity: [0.1, -0.1, 0.1], rpy: [0.05, -0.05, 0.0], omega: [0.0; 3] };
        let w = g.wrench(&body, &s, [0.0; 3], &Ground::LEVEL);
        assert!(w[0] < 0.0 && w[1] > 0.0 && w[2] < 12.0 * G && w[3] < 0.0 && w[4] > 0.0);
        // Critically damped: the velocity servo's force is m · 2ζω · error.
        assert!((w[0] + 12.0 * 2.0 * 20.0 * 0.1).abs() < 1e-9);
        let half = BodyGains { gain: 0.5, ..g }.wrench(&body, &s, [0.0; 3], &Ground::LEVEL);
        assert!((half[2] - 0.5 * w[2]).abs() < 1e-12);
        // On a slope rising 20° along the heading, a trunk at rest and level is asked to pitch
        // nose up by 20° (negative pitch), and the velocity asked for climbs the slope.
        let t = 20f64.to_radians();
        let slope = Ground { normal: [-t.sin(), 0.0, t.cos()] };
        let w = g.wrench(&body, &BodyState::default(), slope.velocity(0.0, [0.2, 0.0]), &slope);
        assert!((w[4] - 0.3 * 400.0 * -t).abs() < 1e-9, "{w:?}");
        assert!((w[0] - 12.0 * 40.0 * 0.2 * t.cos()).abs() < 1e-9 && (w[2] - 12.0 * G - 12.0 * 40.0 * 0.2 * t.sin()).abs() < 1e-9, "{w:?}");
    }
}
