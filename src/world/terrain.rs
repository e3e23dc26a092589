//! Ground other than the flat plane, generated into the scene at load (no files): a slope, rough
//! ground (a MuJoCo height field of seeded smooth noise) or a staircase, each starting
//! [`START_X`] ahead of the origin so that the robot starts on flat ground, facing +x.
//!
//! `--terrain flat | slope:DEG | rough:AMPLITUDE_M[:SEED] | stairs:RISE_M:TREAD_M`
//!
//! - `slope:DEG`: a plane rising at DEG degrees along +x from x = START_X (negative: falling; the
//!   model's floor is then taken out and a flat platform put under the start).
//! - `rough:A[:SEED]`: the ground's height varies within [0, A] m (relief A) as smooth value
//!   noise on a 0.2 m lattice (bicubic), sampled every 5 cm over x ∈ [−1, 121] m, y ∈ [−4, 4] m,
//!   faded in over x ∈ [0.4, 1.4] m; the seed defaults to 1 and is independent of the run's.
//! - `stairs:RISE:TREAD`: steps of RISE m (negative: down) every TREAD m along +x, 8 m wide,
//!   up to 121 m ahead (a slope too: 2 m/s for a minute).
//!
//! [`Ground::height`] is the ground's height under a point, exactly the generated geometry's
//! (the analyzer measures the hip height and the fall rule above it).

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

use crate::error::{Error, Result};

/// Where the terrain starts ahead of the origin, m.
pub const START_X: f64 = 1.0;
/// How far the terrain reaches ahead, m.
pub const LENGTH: f64 = 120.0;
/// Half width of the rough patch, m (slopes and stairs: [`WIDE`]).
pub const ROUGH_HALF_WIDTH: f64 = 4.0;
/// Half width of slopes, stairs and the start platform, m.
pub const WIDE: f64 = 20.0;
/// Rough ground: the noise lattice and the sampling step, m.
pub const ROUGH_LATTICE: f64 = 0.2;
pub const ROUGH_STEP: f64 = 0.05;
/// Name prefix of every geom the terrain adds.
pub const PREFIX: &str = "quadcpg_terrain";

/// The terrain of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Terrain {
    #[default]
    Flat,
    Slope {
        deg: f64,
    },
    Rough {
        amplitude_m: f64,
        seed: u64,
    },
    Stairs {
        rise_m: f64,
        tread_m: f64,
    },
}

impl FromStr for Terrain {
    type Err = Error;
    fn from_str(text: &str) -> Result<Self> {
        let parts: Vec<&str> = text.split(':').collect();
        let num = |k: usize, what: &str| -> Result<f64> {
            let s = parts.get(k).ok_or_else(|| Error::input(format!("'{text}': {} needs {what}", parts[0])))?;
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::input(format!("'{text}': {what} must be a number, got '{s}'")))
        };
        let arity = |n: &[usize]| -> Result<()> {
            if n.contains(&parts.len()) {
                Ok(())
            } else {
                Err(Error::input(format!("'{text}': expected flat, slope:DEG, rough:AMPLITUDE_M[:SEED] or stairs:RISE_M:TREAD_M")))
            }
        };
        match parts[0] {
            "flat" => {
                arity(&[1])?;
                Ok(Terrain::Flat)
            }
            "slope" => {
                arity(&[2])?;
                checked(text, Terrain::Slope { deg: num(1, "DEG")? })
            }
            "rough" => {
                arity(&[2, 3])?;
                let a = num(1, "AMPLITUDE_M")?;
                let seed = match parts.get(2) {
                    None => 1,
                    Some(s) => {
                        s.trim().parse::<u64>().map_err(|_| Error::input(format!("'{text}': SEED must be a non-negative integer, got '{s}'")))?
                    }
                };
                checked(text, Terrain::Rough { amplitude_m: a, seed })
            }
            "stairs" => {
                arity(&[3])?;
                checked(text, Terrain::Stairs { rise_m: num(1, "RISE_M")?, tread_m: num(2, "TREAD_M")? })
            }
            other => Err(Error::input(format!(
                "unknown terrain '{other}' in '{text}': expected flat, slope:DEG, rough:AMPLITUDE_M[:SEED] or stairs:RISE_M:TREAD_M"
            ))),
        }
    }
}

/// `terrain`, parsed from `text`, if its values are in range ([`Terrain::check`]).
fn checked(text: &str, terrain: Terrain) -> Result<Terrain> {
    terrain.check().map_err(|m| Error::input(format!("'{text}': {m}")))?;
    Ok(terrain)
}

impl std::fmt::Display for Terrain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Terrain::Flat => write!(f, "flat"),
            Terrain::Slope { deg } => write!(f, "slope:{deg}"),
            Terrain::Rough { amplitude_m, seed } => write!(f, "rough:{amplitude_m}:{seed}"),
            Terrain::Stairs { rise_m, tread_m } => write!(f, "stairs:{rise_m}:{tread_m}"),
        }
    }
}

impl Terrain {
    /// Whether the values are in range, however the terrain was given (a flag, a spec's JSON,
    /// Python): the slope within ±30° (the steepest the fall rule and the stance are built
    /// for), rough relief in (0, 0.5] m, stairs with a non-zero rise within ±0.5 m and a tread
    /// in [0.05, 5] m. The message names the value, for the caller to prefix with its field.
    pub fn check(&self) -> std::result::Result<(), String> {
        match *self {
            Terrain::Flat => Ok(()),
            Terrain::Slope { deg } if !(deg.is_finite() && deg.abs() <= 30.0) => Err(format!("the slope must be within ±30 degrees, got {deg}")),
            Terrain::Rough { amplitude_m: a, .. } if !(a.is_finite() && a > 0.0 && a <= 0.5) => {
                Err(format!("the amplitude must be in (0, 0.5] m, got {a}"))
            }
            Terrain::Stairs { rise_m: rise, .. } if !(rise.is_finite() && rise != 0.0 && rise.abs() <= 0.5) => {
                Err(format!("the rise must be non-zero and within ±0.5 m, got {rise}"))
            }
            Terrain::Stairs { tread_m: tread, .. } if !(tread.is_finite() && (0.05..=5.0).contains(&tread)) => {
                Err(format!("the tread must be in [0.05, 5] m, got {tread}"))
            }
            _ => Ok(()),
        }
    }

    pub fn is_flat(&self) -> bool {
        *self == Terrain::Flat
    }

    /// The height of the terrain's steps or relief, m (0 for flat ground and slopes): the swing
    /// clears twice this unless the config sets the step height.
    pub fn relief_m(&self) -> f64 {
        match *self {
            Terrain::Rough { amplitude_m, .. } => amplitude_m,
            Terrain::Stairs { rise_m, .. } => rise_m.abs(),
            _ => 0.0,
        }
    }

    /// Whether the terrain goes below z = 0 (the model's floor must go, a platform is added).
    fn goes_down(&self) -> bool {
        matches!(*self, Terrain::Slope { deg } if deg < 0.0) || matches!(*self, Terrain::Stairs { rise_m, .. } if rise_m < 0.0)
    }

    /// Number of stairs steps.
    fn steps(tread: f64) -> usize {
        (LENGTH / tread).ceil() as usize
    }

    /// The ground this terrain makes (its height function; the rough grid generated).
    pub fn ground(&self) -> Ground {
        let grid = match *self {
            Terrain::Rough { amplitude_m, seed } => Some(RoughGrid::new(amplitude_m, seed)),
            _ => None,
        };
        Ground { terrain: *self, grid }
    }
}

/// Switch off the model's own ground planes (planes on the world body that the terrain did not
/// add): no contacts, not drawn. For terrains that go below z = 0.
pub fn switch_off_floor(model: &mut MjModel) {
    for g in 0..model.ngeom() as usize {
        let own = model.id_to_name(MjtObjBase::mjOBJ_GEOM, g).is_some_and(|n| n.starts_with(PREFIX));
        if !own && model.geom_bodyid()[g] == 0 && model.geom_type()[g] == MjtGeomBase::mjGEOM_PLANE {
            model.geom_contype_mut()[g] = 0;
            model.geom_conaffinity_mut()[g] = 0;
            model.geom_rgba_mut()[g][3] = 0.0;
            // A material's colour would show it again (and MuJoCo's ray casts read it).
            // SAFETY: −1 is MuJoCo's "no material", always a valid value of geom_matid.
            unsafe { model.geom_matid_mut()[g] = -1 };
        }
    }
}

/// The rough ground's heights: row-major (y rows, x columns), m.
#[derive(Clone, Debug)]
pub struct RoughGrid {
    pub nx: usize,
    pub ny: usize,
    /// First column's x and first row's y, m.
    pub x0: f64,
    pub y0: f64,
    pub step: f64,
    pub z: Vec<f64>,
}

impl RoughGrid {
    fn new(amplitude: f64, seed: u64) -> Self {
        let step = ROUGH_STEP;
        let (x0, y0) = (-1.0, -ROUGH_HALF_WIDTH);
        let (span_x, span_y) = (LENGTH + 2.0, 2.0 * ROUGH_HALF_WIDTH);
        let nx = (span_x / step).round() as usize + 1;
        let ny = (span_y / step).round() as usize + 1;
        // The noise lattice, with a margin of two for the bicubic stencil.
        let lx = (span_x / ROUGH_LATTICE).ceil() as usize + 4;
        let ly = (span_y / ROUGH_LATTICE).ceil() as usize + 4;
        let mut rng = crate::cpg::SplitMix64::new(seed ^ 0x7465_7272_6169_6e00);
        let lattice: Vec<f64> = (0..lx * ly).map(|_| rng.next_f64()).collect();
        let at = |i: usize, j: usize| lattice[j * lx + i];
        // Catmull-Rom weights.
        let w = |t: f64| -> [f64; 4] {
            let (t2, t3) = (t * t, t * t * t);
            [0.5 * (-t3 + 2.0 * t2 - t), 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0), 0.5 * (-3.0 * t3 + 4.0 * t2 + t), 0.5 * (t3 - t2)]
        };
        let mut raw = vec![0.0; nx * ny];
        for r in 0..ny {
            let v = (r as f64 * step) / ROUGH_LATTICE + 1.0;
            let (j, fy) = (v.floor() as usize, v - v.floor());
            let wy = w(fy);
            for c in 0..nx {
                let u = (c as f64 * step) / ROUGH_LATTICE + 1.0;
                let (i, fx) = (u.floor() as usize, u - u.floor());
                let wx = w(fx);
                let mut s = 0.0;
                for (b, wyb) in wy.iter().enumerate() {
                    for (a, wxa) in wx.iter().enumerate() {
                        s += wyb * wxa * at(i + a - 1, j + b - 1);
                    }
                }
                raw[r * nx + c] = s;
            }
        }
        // Normalise to [0, 1], then the amplitude, faded in from flat over x ∈ [0.4, 1.4] m.
        let (lo, hi) = raw.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let z = raw
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let x = x0 + (k % nx) as f64 * step;
                let u = ((x - (START_X - 0.6)) / 1.0).clamp(0.0, 1.0);
                let fade = u * u * (3.0 - 2.0 * u);
                amplitude * fade * (v - lo) / (hi - lo)
            })
            .collect();
        RoughGrid { nx, ny, x0, y0, step, z }
    }

    fn span_x(&self) -> f64 {
        (self.nx - 1) as f64 * self.step
    }
    fn span_y(&self) -> f64 {
        (self.ny - 1) as f64 * self.step
    }
    pub fn max_height(&self) -> f64 {
        self.z.iter().fold(0.0, |m, &v| m.max(v))
    }

    /// Height at (x, y): bilinear between the samples (MuJoCo's two triangles per cell differ
    /// from it by at most the cell's curvature); 0 outside the grid.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let u = (x - self.x0) / self.step;
        let v = (y - self.y0) / self.step;
        if !(u >= 0.0 && v >= 0.0 && u < (self.nx - 1) as f64 && v < (self.ny - 1) as f64) {
            return 0.0;
        }
        let (i, j) = (u as usize, v as usize);
        let (fx, fy) = (u - i as f64, v - j as f64);
        let z = |i: usize, j: usize| self.z[j * self.nx + i];
        let a = z(i, j) + fx * (z(i + 1, j) - z(i, j));
        let b = z(i, j + 1) + fx * (z(i + 1, j + 1) - z(i, j + 1));
        a + fy * (b - a)
    }
}

/// The ground under the robot: the terrain's height function.
#[derive(Clone, Debug, Default)]
pub struct Ground {
    pub terrain: Terrain,
    pub grid: Option<RoughGrid>,
}

impl Ground {
    /// Add the terrain's geoms (and height field) to `spec`. Returns whether the model's own
    /// ground planes must be switched off after compiling ([`switch_off_floor`]).
    pub fn build(&self, spec: &mut MjSpec) -> Result<bool> {
        let rgba = [0.55, 0.6, 0.55, 1.0];
        let mut n = 0;
        let mut add_box = |spec: &mut MjSpec, centre: [f64; 3], half: [f64; 3], quat: [f64; 4], rgba: [f32; 4]| {
            spec.world_body_mut()
                .add_geom()
                .with_type(MjtGeomBase::mjGEOM_BOX)
                .with_size(half)
                .with_pos(centre)
                .with_quat(quat)
                .with_rgba(rgba)
                .with_contype(i32::MAX)
                .with_conaffinity(i32::MAX)
                .with_name(&format!("{PREFIX}_{n}"));
            n += 1;
        };
        let down = self.terrain.goes_down();
        if down {
            // The flat start, in place of the floor: x ∈ [−WIDE, START_X], top at z = 0.
            let half = [0.5 * (START_X + WIDE), WIDE, 0.5];
            add_box(spec, [START_X - half[0], 0.0, -0.5], half, [1.0, 0.0, 0.0, 0.0], [0.8, 0.8, 0.8, 1.0]);
        }
        match self.terrain {
            Terrain::Flat => {}
            Terrain::Slope { deg } => {
                let th = deg.to_radians();
                let (len, thick) = (LENGTH / th.cos(), 0.5);
                // The top face's lower edge on the line x = START_X, z = 0.
                let (s, c) = th.sin_cos();
                let centre = [START_X + 0.5 * len * c + 0.5 * thick * s, 0.0, 0.5 * len * s - 0.5 * thick * c];
                // Rotation about y by −θ turns +x towards +z.
                let quat = [(0.5 * th).cos(), 0.0, -(0.5 * th).sin(), 0.0];
                add_box(spec, centre, [0.5 * len, WIDE, 0.5 * thick], quat, rgba);
            }
            Terrain::Stairs { rise_m, tread_m } => {
                for k in 0..Terrain::steps(tread_m) {
                    let top = (k as f64 + 1.0) * rise_m;
                    let bottom = if rise_m > 0.0 { -0.1 } else { top - 0.3 };
                    let x0 = START_X + k as f64 * tread_m;
                    let shade = if k % 2 == 0 { [0.55, 0.6, 0.55, 1.0] } else { [0.5, 0.55, 0.5, 1.0] };
                    add_box(
                        spec,
                        [x0 + 0.5 * tread_m, 0.0, 0.5 * (top + bottom)],
                        [0.5 * tread_m, WIDE, 0.5 * (top - bottom)],
                        [1.0, 0.0, 0.0, 0.0],
                        shade,
                    );
                }
            }
            Terrain::Rough { .. } => {
                let g = self.grid.as_ref().ok_or_else(|| Error::runtime("internal: rough terrain without its grid"))?;
                let name = format!("{PREFIX}_hfield");
                let max = g.max_height();
                let top = if max > 0.0 { max } else { 1e-6 };
                spec.add_hfield()
                    .with_name(&name)
                    .with_nrow(g.ny as i32)
                    .with_ncol(g.nx as i32)
                    .with_size([0.5 * g.span_x(), 0.5 * g.span_y(), top, 0.1])
                    .set_userdata(g.z.iter().map(|&z| (z / top) as f32).collect::<Vec<f32>>());
                spec.world_body_mut()
                    .add_geom()
                    .with_type(MjtGeomBase::mjGEOM_HFIELD)
                    .with_hfieldname(&name)
                    .with_pos([g.x0 + 0.5 * g.span_x(), 0.0, 0.0])
                    .with_rgba(rgba)
                    .with_contype(i32::MAX)
                    .with_conaffinity(i32::MAX)
                    .with_name(&format!("{PREFIX}_rough"));
            }
        }
        Ok(down)
    }

    /// Height of the ground under (x, y), m (0 on flat ground).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let h = match self.terrain {
            Terrain::Flat => 0.0,
            // Faded in from x = START_X − 0.6 m.
            Terrain::Rough { .. } => self.grid.as_ref().map_or(0.0, |g| g.height(x, y)),
            _ if x < START_X => 0.0,
            Terrain::Slope { deg } => (x - START_X).min(LENGTH) * deg.to_radians().tan(),
            Terrain::Stairs { rise_m, tread_m } => {
                let k = ((x - START_X) / tread_m).floor() as usize;
                match (k < Terrain::steps(tread_m), rise_m > 0.0) {
                    (true, _) => (k as f64 + 1.0) * rise_m,
                    (false, true) => 0.0,
                    (false, false) => f64::NEG_INFINITY,
                }
            }
        };
        if self.terrain.goes_down() {
            h
        } else {
            h.max(0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terrain_parses_and_rejects() {
        assert_eq!("flat".parse::<Terrain>().unwrap(), Terrain::Flat);
        assert_eq!("slope:-10".parse::<Terrain>().unwrap(), Terrain::Slope { deg: -10.0 });
        assert_eq!("rough:0.03".parse::<Terrain>().unwrap(), Terrain::Rough { amplitude_m: 0.03, seed: 1 });
        assert_eq!("rough:0.03:4".parse::<Terrain>().unwrap(), Terrain::Rough { amplitude_m: 0.03, seed: 4 });
        assert_eq!("stairs:0.05:0.3".parse::<Terrain>().unwrap(), Terrain::Stairs { rise_m: 0.05, tread_m: 0.3 });
        for bad in ["ice", "slope", "slope:x", "slope:45", "rough:-0.03", "rough:0", "rough:0.03:-1", "stairs:0.05", "stairs:0.05:-0.3", "flat:1"] {
            let e = bad.parse::<Terrain>().unwrap_err().to_string();
            assert!(!e.contains('\n'), "{bad}: {e}");
        }
        for t in ["flat", "slope:10", "rough:0.03:2", "stairs:0.05:0.3"] {
            assert_eq!(t.parse::<Terrain>().unwrap().to_string(), t);
        }
    }

    /// The rough grid: within [0, A], reaching both ends, flat before the fade-in, the same for
    /// the same seed and different for another, and the bilinear height exact at the samples.
    #[test]
    fn rough_grid_is_seeded_bounded_and_flat_at_the_start() {
        let a = 0.03;
        let g = RoughGrid::new(a, 3);
        let (lo, hi) = g.z.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(lo >= 0.0 && hi <= a + 1e-12 && hi > 0.9 * a, "{lo} {hi}");
        assert_eq!(g.height(0.2, 0.3), 0.0);
        assert_eq!(g.z, RoughGrid::new(a, 3).z);
        assert_ne!(g.z, RoughGrid::new(a, 4).z);
        let (c, r) = (500, 40);
        let (x, y) = (g.x0 + c as f64 * g.step, g.y0 + r as f64 * g.step);
        assert!((g.height(x, y) - g.z[r * g.nx + c]).abs() < 1e-12);
    }

    #[test]
    fn ground_heights_follow_the_geometry() {
        let s = Terrain::Slope { deg: 10.0 }.ground();
        assert_eq!(s.height(0.5, 0.0), 0.0);
        assert!((s.height(START_X + 2.0, 0.0) - 2.0 * 10f64.to_radians().tan()).abs() < 1e-12);
        let d = Terrain::Slope { deg: -10.0 }.ground();
        assert!(d.height(START_X + 2.0, 0.0) < 0.0);
        let st = Terrain::Stairs { rise_m: 0.05, tread_m: 0.3 }.ground();
        assert_eq!(st.height(START_X + 0.01, 0.0), 0.05);
        assert!((st.height(START_X + 0.31, 0.0) - 0.1).abs() < 1e-12);
    }
}
