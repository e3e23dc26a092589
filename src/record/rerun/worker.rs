//! The Rerun worker thread: owns the `RecordingStream`, logs the static scene (every geom of the
//! model, the floor, plot styles, the blueprint) once, then turns each [`Batch`] of frames into
//! one `send_columns` chunk per entity on the `sim_time` timeline.
//!
//! Entity paths (docs/recording.md, "What the viewer shows"):
//! - `world/robot/<body>`: each body's world pose per frame (translation and rotation together);
//!   its geoms as static children `world/robot/<body>/<geom>`; geoms of the world body (the floor)
//!   under `world/static/<geom>`; `world/trail` the base's recent path; `world/contacts/points`
//!   and `world/contacts/forces` the feet on the ground and the ground reaction forces.
//! - `gait/footfall/<n>_<leg>` (`1_LF`, `2_RF`, `3_LH`, `4_RH`: numbered so that the rows sort in
//!   leg order): stance / swing per leg (a state timeline: the footfall diagram).
//! - `cpg/phase` (φ of LF, RF, LH, RH, mod 2π) with `cpg/measured` (each leg's measured phase: the time since
//!   its latest touchdown at the CPG frequency), `cpg/feedback` (load feedback's phase-velocity term),
//!   `cpg/diff` and `cpg/target` (d12, d23, d34),
//!   `cpg/omega1`, `cpg/osc` (the four oscillator states in the complex plane).
//! - `joints/<leg>/q_des`, `joints/<leg>/q`, `joints/<leg>/tau` (abduction, hip, knee);
//!   `base/forward_speed`, `base/motion` (sideways speed, yaw rate) and `base/cmd` (the velocity
//!   command: vx, vy, yaw rate); `world/push` an arrow at the trunk while a push acts.
//!
//! Series of one kind share an entity (one scalar per instance, named in its `SeriesLines`):
//! every entity costs a chunk per batch, and chunks, not values, dominate the cost of a file.
//! - `run/config`, `run/design`, `run/summary` (text), `run/events` (gait changes).

use std::collections::VecDeque;
use std::f64::consts::TAU;

use ::rerun::blueprint::components::{PanelState, PlayState};
use ::rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView, Spatial3DView, StateTimelineView, Tabs, TextDocumentView, TimePanel,
    TimeSeriesView, Vertical,
};
use ::rerun::external::re_log_types::EntityPathPart;
use ::rerun::{
    Arrows2D, Arrows3D, Boxes3D, Capsules3D, Color, Cylinders3D, Ellipsoids3D, EntityPath, FillMode, LineStrips2D, LineStrips3D, Mesh3D,
    Points3D, Quaternion, RecordingStream, RecordingStreamResult, Scalars, SeriesLines, StateChange, StateConfiguration, TextDocument,
    TextLog, TimeColumn, Transform3D, TransformAxes3D, ViewCoordinates,
};

use crate::record::{OwnedFrame, RunMeta, Scene, Shape};

/// Name of the timeline everything temporal is logged on (sim time, seconds).
pub const SIM_TIME: &str = "sim_time";
/// Wall-clock timeline, only with `--log-wall-time`.
pub const LOG_TIME: &str = "log_time";

/// Leg names in binding order, and one colour per leg used throughout.
pub const LEGS: [&str; 4] = ["LF", "RF", "LH", "RH"];
const LEG_RGB: [[u8; 3]; 4] = [[228, 26, 28], [55, 126, 184], [77, 175, 74], [255, 127, 0]];
const JOINT_RGB: [[u8; 3]; 3] = [[200, 60, 60], [60, 160, 60], [60, 90, 220]];
const DIFFS: [&str; 3] = ["d12", "d23", "d34"];

/// Height of a leg's row in the CPG phase plot (φ/2π spans 1 of it).
const PHASE_ROW: f64 = 1.25;

/// Ground reaction force arrows: metres drawn per newton.
pub const FORCE_SCALE_M_PER_N: f64 = 0.004;
/// The base trail gets a point, and is logged, every `TRAIL_EVERY` frames (10 Hz at the default
/// 50 Hz); it keeps the last `TRAIL_POINTS` points (5 s).
const TRAIL_EVERY: u64 = 5;
const TRAIL_POINTS: usize = 50;
/// Floor grid spacing and largest drawn half extent, m.
const GRID_STEP: f64 = 0.5;
const GRID_MAX_HALF: f64 = 10.0;

/// Frames gathered for one `send_columns` chunk per entity.
#[derive(Debug, Default)]
pub struct Batch {
    pub frames: Vec<OwnedFrame>,
    /// Wall clock when each frame reached the sink, ns since the Unix epoch (only with
    /// `--log-wall-time`).
    pub wall_ns: Vec<i64>,
}

impl Batch {
    pub fn with_capacity(frames: usize) -> Self {
        Batch { frames: Vec::with_capacity(frames), wall_ns: Vec::with_capacity(frames) }
    }
    pub fn len(&self) -> usize {
        self.frames.len()
    }
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
    pub fn clear(&mut self) {
        self.frames.clear();
        self.wall_ns.clear();
    }
}

/// Paths of the per-frame entities, resolved once in `begin`.
struct Paths {
    /// Per body id; `None` for the world body (static).
    bodies: Vec<Option<EntityPath>>,
    phase: EntityPath,
    /// Measured phase per leg (time since its touchdown at the CPG frequency).
    measured: EntityPath,
    /// Load feedback's phase-velocity term per leg.
    feedback: EntityPath,
    diff: EntityPath,
    target: EntityPath,
    /// Per leg: q_des, q, tau (three instances each: abduction, hip, knee).
    joints: [[EntityPath; 3]; 4],
    footfall: [EntityPath; 4],
    omega1: EntityPath,
    speed: EntityPath,
    motion: EntityPath,
    cmd: EntityPath,
    push: EntityPath,
    osc: EntityPath,
    contact_points: EntityPath,
    contact_forces: EntityPath,
    trail: EntityPath,
    events: EntityPath,
}

/// Turns a run into Rerun entities on one `RecordingStream` (it runs on the sink's thread).
pub struct Worker {
    rec: RecordingStream,
    log_wall_time: bool,
    paths: Option<Paths>,
    base_body: usize,
    stance: [Option<bool>; 4],
    trail: VecDeque<[f32; 3]>,
    frames: u64,
    last_gait: Option<crate::gait::Gait>,
}

impl Worker {
    pub fn new(rec: RecordingStream, log_wall_time: bool) -> Self {
        Worker { rec, log_wall_time, paths: None, base_body: 1, stance: [None; 4], trail: VecDeque::new(), frames: 0, last_gait: None }
    }
}

/// `a/b/<name>` with `name` taken verbatim (no path syntax interpreted).
fn path(prefix: &str, name: &str) -> EntityPath {
    let mut parts: Vec<EntityPathPart> = prefix.split('/').filter(|s| !s.is_empty()).map(EntityPathPart::from).collect();
    parts.push(EntityPathPart::new(name));
    EntityPath::new(parts)
}

/// An infinite plane lying on z = 0, which the viewer's ground grid draws.
fn is_ground_grid(pos: [f64; 3], quat: [f64; 4], half: [f64; 2]) -> bool {
    let infinite = half.iter().all(|&h| h >= crate::record::scene::INFINITE_PLANE_HALF);
    let level = (quat[0].abs() - 1.0).abs() < 1e-9 && quat[1..].iter().all(|q| q.abs() < 1e-9);
    infinite && level && pos[2].abs() < 1e-9
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// A lighter version of a colour, for targets drawn beside measurements.
fn light(c: [u8; 3]) -> Color {
    let l = |v: u8| (v as u16 + (255 - v as u16) / 2) as u8;
    Color::from_rgb(l(c[0]), l(c[1]), l(c[2]))
}

fn rgba(c: [f32; 4]) -> Color {
    let b = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    Color::from_unmultiplied_rgba(b(c[0]), b(c[1]), b(c[2]), b(c[3]))
}

fn v3(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

fn quat(q: [f64; 4]) -> Quaternion {
    Quaternion::from_wxyz([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
}

impl Worker {
    pub fn begin(&mut self, scene: &Scene, meta: &RunMeta) -> RecordingStreamResult<()> {
        let rec = &self.rec;
        self.base_body = scene.base_body;
        rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;

        // Bodies and their geoms.
        let bodies: Vec<Option<EntityPath>> =
            scene.bodies.iter().enumerate().map(|(b, info)| (b != 0).then(|| path("world/robot", &info.name))).collect();
        for g in &scene.geoms {
            let parent = match bodies.get(g.body).and_then(Option::as_ref) {
                Some(p) => p.clone(),
                None => EntityPath::from("world/static"),
            };
            let ent = parent.join(&EntityPath::new(vec![EntityPathPart::new(g.name.as_str())]));
            rec.log_static(ent.clone(), &Transform3D::from_translation_rotation(v3(g.pos), quat(g.quat)))?;
            let color = rgba(g.rgba);
            match g.shape {
                Shape::Box { half } => {
                    rec.log_static(ent, &Boxes3D::from_half_sizes([v3(half)]).with_colors([color]).with_fill_mode(FillMode::Solid))?
                }
                Shape::Sphere { radius } => {
                    rec.log_static(ent, &Ellipsoids3D::from_radii([radius as f32]).with_colors([color]).with_fill_mode(FillMode::Solid))?
                }
                Shape::Ellipsoid { radii } => rec.log_static(
                    ent,
                    &Ellipsoids3D::from_half_sizes([v3(radii)]).with_colors([color]).with_fill_mode(FillMode::Solid),
                )?,
                Shape::Capsule { radius, half_length } => rec.log_static(
                    ent,
                    // Rerun's capsule starts at its origin and runs along +z; MuJoCo's is centred.
                    &Capsules3D::from_lengths_and_radii([2.0 * half_length as f32], [radius as f32])
                        .with_translations([[0.0, 0.0, -half_length as f32]])
                        .with_colors([color])
                        .with_fill_mode(FillMode::Solid),
                )?,
                Shape::Cylinder { radius, half_length } => rec.log_static(
                    ent,
                    &Cylinders3D::from_lengths_and_radii([2.0 * half_length as f32], [radius as f32])
                        .with_colors([color])
                        .with_fill_mode(FillMode::Solid),
                )?,
                Shape::Plane { half } if is_ground_grid(g.pos, g.quat, half) => {
                    // An infinite floor at z = 0: the 3D view's own infinite grid shows it (see
                    // `send_blueprint`); as geometry it would make the camera frame 20 m of floor.
                    let _ = ent;
                }
                Shape::Plane { half } => {
                    // No plane primitive: a thin box whose top face is the plane, plus a grid;
                    // an infinite plane is drawn GRID_MAX_HALF around its origin.
                    let half = half.map(|h| h.min(GRID_MAX_HALF));
                    let t = 0.0005_f32;
                    rec.log_static(
                        ent.clone(),
                        &Boxes3D::from_centers_and_half_sizes([[0.0, 0.0, -t]], [[half[0] as f32, half[1] as f32, t]])
                            .with_colors([color])
                            .with_fill_mode(FillMode::Solid),
                    )?;
                    let (hx, hy) = (half[0], half[1]);
                    let mut lines = Vec::new();
                    let (nx, ny) = ((hx / GRID_STEP).floor() as i64, (hy / GRID_STEP).floor() as i64);
                    for i in -nx..=nx {
                        let x = (i as f64 * GRID_STEP) as f32;
                        lines.push(vec![[x, -hy as f32, 0.001], [x, hy as f32, 0.001]]);
                    }
                    for j in -ny..=ny {
                        let y = (j as f64 * GRID_STEP) as f32;
                        lines.push(vec![[-hx as f32, y, 0.001], [hx as f32, y, 0.001]]);
                    }
                    rec.log_static(
                        ent.join(&EntityPath::from("grid")),
                        &LineStrips3D::new(lines).with_colors([Color::from_rgb(150, 150, 150)]).with_radii([0.002]),
                    )?;
                }
                Shape::Mesh { mesh } => {
                    if let Some(m) = scene.meshes.get(mesh) {
                        rec.log_static(
                            ent,
                            &Mesh3D::new(m.vertices.iter().copied())
                                .with_triangle_indices(m.faces.iter().map(|f| ::rerun::datatypes::UVec3D::from(*f)))
                                .with_vertex_normals(vertex_normals(m))
                                .with_albedo_factor(color.0),
                        )?;
                    }
                }
            }
        }
        if let Some(Some(base)) = bodies.get(scene.base_body) {
            rec.log_static(base.clone(), &TransformAxes3D::new(0.15))?;
        }

        // Contacts and trail styles (positions are logged per frame).
        let joint_names: Vec<String> =
            (0..12).map(|j| scene.joint_names.get(j).filter(|n| !n.is_empty()).cloned().unwrap_or_else(|| format!("joint{j}"))).collect();
        let paths = Paths {
            bodies,
            phase: EntityPath::from("cpg/phase"),
            measured: EntityPath::from("cpg/measured"),
            feedback: EntityPath::from("cpg/feedback"),
            diff: EntityPath::from("cpg/diff"),
            target: EntityPath::from("cpg/target"),
            joints: LEGS.map(|l| ["q_des", "q", "tau"].map(|s| EntityPath::from(format!("joints/{l}/{s}")))),
            footfall: std::array::from_fn(|l| path("gait/footfall", &format!("{}_{}", l + 1, LEGS[l]))),
            omega1: EntityPath::from("cpg/omega1"),
            speed: EntityPath::from("base/forward_speed"),
            motion: EntityPath::from("base/motion"),
            cmd: EntityPath::from("base/cmd"),
            push: EntityPath::from("world/push"),
            osc: EntityPath::from("cpg/osc"),
            contact_points: EntityPath::from("world/contacts/points"),
            contact_forces: EntityPath::from("world/contacts/forces"),
            trail: EntityPath::from("world/trail"),
            events: EntityPath::from("run/events"),
        };
        rec.log_static(paths.contact_points.clone(), &Points3D::update_fields().with_radii([0.028]))?;
        rec.log_static(paths.contact_forces.clone(), &Arrows3D::update_fields().with_radii([0.008]))?;
        rec.log_static(paths.trail.clone(), &LineStrips3D::update_fields().with_colors([Color::from_rgb(40, 40, 40)]).with_radii([0.004]))?;

        // Plot styles: one named, coloured line per instance.
        let series = |p: &EntityPath, names: Vec<String>, colors: Vec<Color>, width: f32| {
            let widths = vec![width; names.len()];
            rec.log_static(p.clone(), &SeriesLines::new().with_names(names).with_colors(colors).with_widths(widths))
        };
        series(&paths.phase, LEGS.map(|l| format!("φ {l} / 2π")).to_vec(), LEG_RGB.map(rgb).to_vec(), 2.0)?;
        series(&paths.measured, LEGS.map(|l| format!("{l} measured (since touchdown)")).to_vec(), LEG_RGB.map(light).to_vec(), 1.0)?;
        series(&paths.feedback, LEGS.map(|l| format!("{l} load feedback, rad/s")).to_vec(), LEG_RGB.map(rgb).to_vec(), 1.5)?;
        series(&paths.diff, DIFFS.map(String::from).to_vec(), (1..4).map(|l| rgb(LEG_RGB[l])).collect(), 2.0)?;
        series(&paths.target, DIFFS.map(|d| format!("{d} target")).to_vec(), (1..4).map(|l| light(LEG_RGB[l])).collect(), 1.0)?;
        for (l, leg) in paths.joints.iter().enumerate() {
            let names = &joint_names[3 * l..3 * l + 3];
            let named = |suffix: &str| names.iter().map(|n| format!("{n}{suffix}")).collect::<Vec<_>>();
            series(&leg[0], named(" target"), JOINT_RGB.map(light).to_vec(), 1.0)?;
            series(&leg[1], named(""), JOINT_RGB.map(rgb).to_vec(), 2.0)?;
            series(&leg[2], named(" τ"), JOINT_RGB.map(rgb).to_vec(), 1.5)?;
        }
        for (l, p) in paths.footfall.iter().enumerate() {
            rec.log_static(
                p.clone(),
                // Labelled with the leg's name: a stance bar of a fast gait is too short for "stance".
                &StateConfiguration::new()
                    .with_values(["stance", "swing"])
                    .with_labels([LEGS[l], "swing"])
                    .with_colors([rgb(LEG_RGB[l]), Color::from_unmultiplied_rgba(0, 0, 0, 0)])
                    .with_visible([true, false]),
            )?;
        }
        series(&paths.omega1, vec!["ω₁".into()], vec![Color::from_rgb(90, 90, 90)], 1.5)?;
        series(&paths.speed, vec!["forward speed, m/s".into()], vec![Color::from_rgb(20, 20, 20)], 2.0)?;
        series(&paths.motion, vec!["sideways speed, m/s".into(), "yaw rate, rad/s".into()], vec![Color::from_rgb(30, 110, 200), Color::from_rgb(200, 60, 40)], 2.0)?;
        series(
            &paths.cmd,
            vec!["commanded vx, m/s".into(), "commanded vy, m/s".into(), "commanded yaw rate, rad/s".into()],
            vec![Color::from_rgb(150, 150, 150), Color::from_rgb(130, 175, 230), Color::from_rgb(235, 150, 130)],
            1.0,
        )?;
        rec.log_static(paths.push.clone(), &Arrows3D::update_fields().with_radii([0.015]).with_colors([Color::from_rgb(230, 40, 40)]))?;

        // Oscillators in the complex plane, drawn with the imaginary axis up (the 2D view's y
        // axis points down, so Im is logged negated), with the limit cycle of radius √μ.
        // The circle is the largest locked amplitude (couplings make them differ from √μ).
        let amps: Vec<f64> = meta.design.get("amplitudes").and_then(|a| serde_json::from_value(a.clone()).ok()).unwrap_or_default();
        let sqrt_mu = meta.design.get("mu").and_then(serde_json::Value::as_f64).filter(|m| *m > 0.0).map(f64::sqrt).unwrap_or(1.0);
        let radius = amps.iter().copied().filter(|a| a.is_finite() && *a > 0.0).fold(f64::NAN, f64::max);
        let radius = if radius.is_finite() { radius } else { sqrt_mu };
        // Widest arrow first: legs in phase (a trot's diagonals) lie on top of each other, and
        // the narrower one on top leaves the wider one's colour showing at its sides.
        let widths: [f32; 4] = std::array::from_fn(|l| (0.05 - 0.011 * l as f64) as f32 * radius as f32);
        rec.log_static(paths.osc.clone(), &Arrows2D::update_fields().with_colors(LEG_RGB.map(rgb)).with_radii(widths))?;
        // The legend: one labelled dot per leg along the top (labels on the arrows would overlap
        // for legs in phase).
        let rl = radius as f32;
        rec.log_static(
            paths.osc.join(&EntityPath::from("legend")),
            &::rerun::Points2D::new((0..4).map(|l| [(-0.9 + 0.6 * l as f32) * rl, -1.3 * rl]))
                .with_colors(LEG_RGB.map(rgb))
                .with_labels(LEGS)
                .with_radii([0.04 * rl]),
        )?;
        let circle: Vec<[f32; 2]> =
            (0..=96).map(|i| i as f64 * TAU / 96.0).map(|a| [(radius * a.cos()) as f32, (radius * a.sin()) as f32]).collect();
        let r = 1.2 * radius as f32;
        rec.log_static(
            paths.osc.join(&EntityPath::from("limit_cycle")),
            &LineStrips2D::new([circle, vec![[-r, 0.0], [r, 0.0]], vec![[0.0, -r], [0.0, r]]])
                .with_colors([Color::from_rgb(110, 110, 110)])
                .with_radii([0.003]),
        )?;

        // The run's inputs as text.
        let pretty = |v: &serde_json::Value| serde_json::to_string_pretty(v).unwrap_or_default();
        rec.log_static(
            "run/config",
            &TextDocument::new(format!(
                "# quadcpg run\n\ngait `{}`, model `{}`, recorded at {} Hz of sim time\n\n```json\n{}\n```\n",
                meta.gait,
                meta.model_path,
                meta.rate_hz,
                pretty(&meta.config)
            ))
            .with_media_type(::rerun::MediaType::markdown()),
        )?;
        rec.log_static(
            "run/design",
            &TextDocument::new(format!("```json\n{}\n```\n", pretty(&meta.design))).with_media_type(::rerun::MediaType::markdown()),
        )?;

        let targets: Vec<f64> = meta.design.get("target").and_then(|t| serde_json::from_value(t.clone()).ok()).unwrap_or_default();
        send_blueprint(rec, &blueprint(&paths), paths.bodies.get(scene.base_body).and_then(Option::as_ref), radius, &targets)?;
        self.paths = Some(paths);
        Ok(())
    }

    pub fn batch(&mut self, b: &Batch) -> RecordingStreamResult<()> {
        let Some(paths) = &self.paths else { return Ok(()) };
        let n = b.len();
        if n == 0 {
            return Ok(());
        }
        let rec = &self.rec;
        let mut times = vec![TimeColumn::new_duration_secs(SIM_TIME, b.frames.iter().map(|r| r.t))];
        if self.log_wall_time {
            times.push(TimeColumn::new_timestamp_nanos_since_epoch(LOG_TIME, b.wall_ns.iter().copied()));
        }
        let nb = b.frames.iter().map(|f| f.body_pos.len().min(f.body_quat.len())).min().unwrap_or(0);

        // Body poses.
        for (body, p) in paths.bodies.iter().enumerate() {
            let Some(p) = p else { continue };
            if body >= nb {
                break;
            }
            let tr = b.frames.iter().map(|f| v3(f.body_pos[body]));
            let qu = b.frames.iter().map(|f| quat(f.body_quat[body]));
            rec.send_columns(
                p.clone(),
                times.clone(),
                Transform3D::update_fields().with_many_translation(tr).with_many_quaternion(qu).columns_of_unit_batches()?,
            )?;
        }

        // Scalars, `k` instances per row.
        let scalars = |p: &EntityPath, k: usize, f: &dyn Fn(&OwnedFrame, &mut Vec<f64>)| -> RecordingStreamResult<()> {
            let mut v = Vec::with_capacity(n * k);
            for r in &b.frames {
                f(r, &mut v);
            }
            rec.send_columns(p.clone(), times.clone(), Scalars::new(v).columns(std::iter::repeat_n(k, n))?)
        };
        // One row per leg (LF on top), so that legs in phase (a trot's diagonals) do not hide
        // each other: φ/2π in [0, 1) plus the row's offset.
        scalars(&paths.phase, 4, &|r, v| v.extend((0..4).map(|l| r.phases[l].rem_euclid(TAU) / TAU + PHASE_ROW * (3 - l) as f64)))?;
        // The measured phase on the same rows: a sawtooth that restarts at each touchdown and
        // lies on the commanded one when the feet land as the CPG says (NaN: a gap).
        scalars(&paths.measured, 4, &|r, v| v.extend((0..4).map(|l| r.measured_phase[l] + PHASE_ROW * (3 - l) as f64)))?;
        scalars(&paths.feedback, 4, &|r, v| v.extend(r.feedback))?;
        // Drawn within ±π of its target, so that a locked difference of π does not jump between ±π.
        scalars(&paths.diff, 3, &|r, v| v.extend((0..3).map(|d| r.target_diffs[d] + crate::angle::wrap_pi(r.phase_diffs[d] - r.target_diffs[d]))))?;
        scalars(&paths.target, 3, &|r, v| v.extend(r.target_diffs))?;
        for (l, leg) in paths.joints.iter().enumerate() {
            let j = 3 * l..3 * l + 3;
            scalars(&leg[0], 3, &|r, v| v.extend(&r.q_des[j.clone()]))?;
            scalars(&leg[1], 3, &|r, v| v.extend(&r.q[j.clone()]))?;
            scalars(&leg[2], 3, &|r, v| v.extend(&r.tau[j.clone()]))?;
        }
        scalars(&paths.omega1, 1, &|r, v| v.push(r.omega1))?;
        scalars(&paths.speed, 1, &|r, v| v.push(r.forward_speed))?;
        scalars(&paths.motion, 2, &|r, v| v.extend([r.lateral_speed, r.yaw_rate]))?;
        if b.frames.iter().any(|r| r.cmd[0].is_finite()) {
            scalars(&paths.cmd, 3, &|r, v| v.extend(r.cmd))?;
        }
        // Pushes: an arrow into the trunk's centre, 1 m per 200 N (none between pushes: an
        // empty row clears the last one, so the column is sent with every batch).
        {
            let base = self.base_body;
            let (mut lens, mut origins, mut vecs) = (Vec::with_capacity(n), Vec::new(), Vec::new());
            for r in &b.frames {
                let on = r.push_force != [0.0; 3] && base < r.body_pos.len();
                if on {
                    let v = r.push_force.map(|c| c / 200.0);
                    let p = r.body_pos[base];
                    origins.push(v3([p[0] - v[0], p[1] - v[1], p[2] - v[2]]));
                    vecs.push(v3(v));
                }
                lens.push(on as usize);
            }
            rec.send_columns(paths.push.clone(), times.clone(), Arrows3D::from_vectors(vecs).with_origins(origins).columns(lens)?)?;
        }

        // Oscillator states (Im negated, see `begin`).
        let z = b.frames.iter().flat_map(|r| r.osc.map(|[re, im]| [re as f32, -im as f32]));
        rec.send_columns(paths.osc.clone(), times.clone(), Arrows2D::from_vectors(z).columns(std::iter::repeat_n(4, n))?)?;

        // Contacts: a point and a force arrow per foot on the ground.
        let (mut lens, mut pts, mut vecs, mut cols) = (Vec::with_capacity(n), Vec::new(), Vec::new(), Vec::new());
        for r in &b.frames {
            let mut k = 0;
            for (l, f) in r.feet.iter().enumerate() {
                if f.contact {
                    pts.push(v3(f.pos));
                    vecs.push(v3(f.force.map(|c| c * FORCE_SCALE_M_PER_N)));
                    cols.push(rgb(LEG_RGB[l]));
                    k += 1;
                }
            }
            lens.push(k);
        }
        rec.send_columns(
            paths.contact_points.clone(),
            times.clone(),
            Points3D::new(pts.iter().copied()).with_colors(cols.iter().copied()).columns(lens.clone())?,
        )?;
        rec.send_columns(
            paths.contact_forces.clone(),
            times.clone(),
            Arrows3D::from_vectors(vecs).with_origins(pts).with_colors(cols).columns(lens)?,
        )?;

        // Base trail: the recent path of the base body.
        let base = self.base_body.min(nb.saturating_sub(1));
        let (mut trail_t, mut strips) = (Vec::new(), Vec::new());
        for r in &b.frames {
            if self.frames % TRAIL_EVERY == 0 && nb > 0 {
                self.trail.push_back(v3(r.body_pos[base]));
                if self.trail.len() > TRAIL_POINTS {
                    self.trail.pop_front();
                }
                trail_t.push(r.t);
                strips.push(self.trail.iter().copied().collect::<Vec<_>>());
            }
            self.frames += 1;
        }
        if !strips.is_empty() {
            rec.send_columns(
                paths.trail.clone(),
                [TimeColumn::new_duration_secs(SIM_TIME, trail_t)],
                LineStrips3D::new(strips).columns_of_unit_batches()?,
            )?;
        }

        // Footfalls: a state change per leg whenever its contact flips.
        for l in 0..4 {
            let mut t = Vec::new();
            let mut s = Vec::new();
            for r in &b.frames {
                let c = r.feet[l].contact;
                if self.stance[l] != Some(c) {
                    self.stance[l] = Some(c);
                    t.push(r.t);
                    s.push(if c { "stance" } else { "swing" });
                }
            }
            if !t.is_empty() {
                rec.send_columns(
                    paths.footfall[l].clone(),
                    [TimeColumn::new_duration_secs(SIM_TIME, t)],
                    StateChange::new().with_state(s).columns_of_unit_batches()?,
                )?;
            }
        }

        // Gait changes (the first frame's gait included).
        for r in &b.frames {
            if Some(r.gait) != self.last_gait {
                self.last_gait = Some(r.gait);
                rec.send_columns(
                    paths.events.clone(),
                    [TimeColumn::new_duration_secs(SIM_TIME, [r.t])],
                    TextLog::new(format!("gait: {}", r.gait)).columns_of_unit_batches()?,
                )?;
            }
        }
        Ok(())
    }

    pub fn finish(self, summary: &serde_json::Value) -> Result<(), String> {
        if !summary.is_null() {
            let mut summary = summary.clone();
            if let (false, Some(m)) = (self.log_wall_time, summary.as_object_mut()) {
                // Wall-clock figures would make otherwise identical recordings differ.
                m.remove("wall_s");
                m.remove("realtime_factor");
            }
            let verdict = match (summary.get("gait_ok").and_then(|v| v.as_bool()), summary.get("final_gait").and_then(|v| v.as_str())) {
                (Some(true), Some(g)) => format!("**Verdict**: the feet walk the {g} as designed.\n\n"),
                (Some(false), Some(g)) => {
                    let why: Vec<&str> = summary.get("gait_warnings").and_then(|v| v.as_array()).map_or(Vec::new(), |a| a.iter().filter_map(|w| w.as_str()).collect());
                    format!("**Verdict**: NOT the {g}: {}.\n\n", why.join("; "))
                }
                _ => String::new(),
            };
            let text = format!("{verdict}```json\n{}\n```\n", serde_json::to_string_pretty(&summary).unwrap_or_default());
            let _ = self.rec.log_static("run/summary", &TextDocument::new(text).with_media_type(::rerun::MediaType::markdown()));
        }
        let flushed = self.rec.flush_blocking();
        // Drops the file sink, which writes the footer and closes the file.
        self.rec.finalize_deferred_sinks();
        flushed.map_err(|e| e.to_string())
    }
}

/// View titles (the blueprint's properties are attached to views by these).
const PHASES_VIEW: &str = "CPG phases φ/2π, a row per leg (LF top)";
const OSC_VIEW: &str = "Oscillators z";
const DIFFS_VIEW: &str = "Phase differences vs targets";

/// The default layout: the 3D view and the footfall diagram on the left, the plots on the right,
/// `sim_time` selected.
fn blueprint(p: &Paths) -> Blueprint {
    let abs = |e: &EntityPath| e.to_string();
    let mut leg_tabs: Vec<::rerun::blueprint::ContainerLike> = Vec::new();
    for (l, leg) in LEGS.iter().enumerate() {
        leg_tabs.push(
            TimeSeriesView::new(format!("{leg} joint angles: target vs measured"))
                .with_origin(format!("joints/{leg}"))
                .with_contents([abs(&p.joints[l][0]), abs(&p.joints[l][1])])
                .into(),
        );
    }
    leg_tabs.push(TimeSeriesView::new("Joint torques").with_origin("joints").with_contents(p.joints.iter().map(|j| abs(&j[2]))).into());
    leg_tabs.push(TimeSeriesView::new("Velocity: commanded vs measured").with_origin("base").into());
    leg_tabs.push(TimeSeriesView::new("Load feedback (phase velocity)").with_origin("cpg/feedback").into());
    leg_tabs.push(TextDocumentView::new("Run").with_origin("run").into());

    let left = Vertical::new([
        Spatial3DView::new("Robot").with_origin("world").into(),
        StateTimelineView::new("Footfalls (stance)").with_origin("gait/footfall").into(),
    ])
    .with_row_shares([3.0, 1.0]);
    let right = Vertical::new([
        Horizontal::new([
            TimeSeriesView::new(PHASES_VIEW).with_origin("cpg").with_contents(["/cpg/phase", "/cpg/measured"]).into(),
            Spatial2DView::new(OSC_VIEW).with_origin("cpg/osc").into(),
        ])
        .with_column_shares([2.0, 1.0])
        .into(),
        TimeSeriesView::new(DIFFS_VIEW)
            .with_origin("cpg")
            .with_contents(["/cpg/diff", "/cpg/target"])
            .into(),
        Tabs::new(leg_tabs).into(),
    ]);
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([1.1, 1.0]))
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(TimePanel::new().with_timeline(SIM_TIME).with_state(PanelState::Collapsed).with_play_state(PlayState::Following))
}

/// Send `bp` with the view properties the Rust blueprint API of 0.36 has no setters for: the 3D
/// view's camera following `track` (the base body) and an infinite ground grid, the oscillator
/// view's bounds (the limit cycle of radius `radius` with a margin, so arrows stay in view), and
/// the phase-difference plot's y range (the `targets` with a margin, so lines at π or 0 do not
/// sit on its edges). The blueprint goes through a staging stream first and gets those
/// properties added there, as chunks at `<view>/<Archetype>`.
fn send_blueprint(rec: &RecordingStream, bp: &Blueprint, track: Option<&EntityPath>, radius: f64, targets: &[f64]) -> RecordingStreamResult<()> {
    use ::rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, LineGrid3D, ScalarAxis, ViewBlueprint, VisualBounds2D};
    use ::rerun::external::re_sdk_types::blueprint::components::ViewClass;
    use ::rerun::external::re_sdk_types::components::{Name, Range1D};
    use ::rerun::external::re_sdk_types::datatypes::Range2D;
    use ::rerun::log::{Chunk, LogMsg, RowId};

    let (staging, storage) = ::rerun::RecordingStreamBuilder::new(super::APP_ID).recording_id("quadcpg-blueprint").memory()?;
    bp.send(&staging, BlueprintActivation { make_active: true, make_default: true })?;
    let mut msgs = Vec::new();
    let mut cmd = None;
    for m in storage.take() {
        match m {
            LogMsg::BlueprintActivationCommand(c) => cmd = Some(c),
            m if m.store_id().kind() == ::rerun::StoreKind::Blueprint => msgs.push(m),
            _ => {}
        }
    }
    let Some(cmd) = cmd else { return Ok(()) };
    // Every view's entity path, class and title.
    let class = ViewBlueprint::descriptor_class_identifier().component;
    let title = ViewBlueprint::descriptor_display_name().component;
    let mut views: Vec<(EntityPath, String, String)> = Vec::new();
    for m in &msgs {
        if let LogMsg::ArrowMsg(_, a) = m {
            let c = Chunk::from_arrow_msg(a)?;
            let Some(k) = c.iter_component::<ViewClass>(class).find_map(|v| v.first().map(|x| x.as_str().to_string())) else { continue };
            let name = c.iter_component::<Name>(title).find_map(|v| v.first().map(|x| x.as_str().to_string())).unwrap_or_default();
            views.push((c.entity_path().clone(), k, name));
        }
    }
    let find = |k: &str, name: Option<&str>| views.iter().find(|(_, c, n)| c == k && name.is_none_or(|x| x == n)).map(|v| v.0.clone());
    let mut props: Vec<(EntityPath, &str, Box<dyn ::rerun::AsComponents>)> = Vec::new();
    if let Some(view) = find("3D", None) {
        if let Some(track) = track {
            let eye = EyeControls3D::new().with_tracking_entity(track.to_string()).with_position([0.9, -1.4, 0.8]).with_look_target([0.0, 0.0, 0.25]);
            props.push((view.clone(), "EyeControls3D", Box::new(eye)));
        }
        // The ground as an infinite grid drawn by the viewer: an infinite floor logged as geometry
        // would make the default camera frame 20 m of floor with the robot a speck.
        props.push((view, "LineGrid3D", Box::new(LineGrid3D::new().with_visible(true).with_spacing(0.5))));
    }
    if let Some(view) = find("2D", Some(OSC_VIEW)) {
        let r = 1.45 * radius;
        let bounds = VisualBounds2D::new(Range2D { x_range: [-r, r].into(), y_range: [-r, r].into() });
        props.push((view, "VisualBounds2D", Box::new(bounds)));
    }
    if let (Some(view), false) = (find("TimeSeries", Some(DIFFS_VIEW)), targets.is_empty()) {
        let lo = targets.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = targets.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.2 * (hi - lo).max(1.0);
        props.push((view, "ScalarAxis", Box::new(ScalarAxis::new().with_range(Range1D::new(lo - pad, hi + pad)))));
    }
    if let Some(view) = find("TimeSeries", Some(PHASES_VIEW)) {
        props.push((view, "ScalarAxis", Box::new(ScalarAxis::new().with_range(Range1D::new(-0.1, 3.0 * PHASE_ROW + 1.1)))));
    }
    // Ahead of the views themselves, so that the viewer never lays out defaults first.
    let at = msgs.iter().position(|m| matches!(m, LogMsg::ArrowMsg(..))).unwrap_or(msgs.len());
    for (view, arch, value) in props.into_iter().rev() {
        let chunk = Chunk::builder(view.join(&EntityPath::from(arch)))
            .with_archetype(RowId::new(), [(::rerun::Timeline::new_sequence("blueprint"), 0)], value.as_ref())
            .build()?;
        msgs.insert(at, LogMsg::ArrowMsg(cmd.blueprint_id.clone(), chunk.to_arrow_msg()?));
    }
    rec.send_blueprint(msgs, cmd);
    Ok(())
}

/// Area-weighted vertex normals of a triangle mesh (shading shows a height field's relief).
fn vertex_normals(m: &crate::record::scene::MeshData) -> Vec<[f32; 3]> {
    let mut n = vec![[0.0f32; 3]; m.vertices.len()];
    for f in &m.faces {
        let [a, b, c] = f.map(|i| m.vertices.get(i as usize).copied().unwrap_or_default());
        let (u, v) = ([b[0] - a[0], b[1] - a[1], b[2] - a[2]], [c[0] - a[0], c[1] - a[1], c[2] - a[2]]);
        let x = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        for &i in f {
            if let Some(ni) = n.get_mut(i as usize) {
                for k in 0..3 {
                    ni[k] += x[k];
                }
            }
        }
    }
    for ni in &mut n {
        let l = (ni[0] * ni[0] + ni[1] * ni[1] + ni[2] * ni[2]).sqrt();
        if l > 0.0 {
            *ni = ni.map(|c| c / l);
        }
    }
    n
}
