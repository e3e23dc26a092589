//! From a [`RunSpec`] to one validated, runnable plan: the config file and the gait's preset are
//! merged under the spec, every value is checked (errors name the flag or config field), the CPG
//! is designed and the model loaded and bound. Nothing is simulated here; [`simulate`] runs a
//! [`Prepared`] plan. Used by every experiment (`trial`, `sweep`, `tune`, `bench`) and the CLI.

use mujoco_rs::prelude::MjModel;
use serde::Serialize;

use crate::config::ConfigFile;
use crate::gait::{Gait, GaitPreset};
use crate::robot::RobotDesc;
use crate::cpg;
use crate::error::{positive, Error, Result};
use crate::record::RunMeta;
use crate::robot::{Robot, RobotMap};
use crate::schedule::{omega1_band, Blend, Schedule, SpeedControl, Stage, SPEED_START_HOLD_S};
use crate::cpg::Design;
use crate::robot::model::{self as model_file, ModelEdits};
use crate::spec::{RunSpec, DEFAULT_DURATION_S, DEFAULT_SEED};

/// A validated plan with its loaded model and bound robot; one model can serve many runs.
pub struct Prepared {
    /// The compiled model, shared by every run of the plan (threads, environments).
    pub model: std::sync::Arc<MjModel>,
    pub robot: Robot,
    pub plan: RunPlan,
    pub meta: RunMeta,
    /// What preparing changed or noticed that the user should hear (one line each): a floor
    /// added, actuators converted.
    pub notes: Vec<String>,
}

impl Prepared {
    /// The same plan at another ω₁ (rad/s): the design shifted exactly (Ω − ω₁ is a constant of
    /// the design), everything else unchanged. Errors if Ω would not be positive.
    pub fn plan_with_omega1(&self, omega1: f64) -> Result<RunPlan> {
        let mut plan = self.plan.clone();
        plan.design = plan.design.with_omega1(omega1)?;
        if let Some(s) = &plan.preset_schedule {
            // A gait whose leg mapping follows ω₁ (the trot's speed anchors).
            plan.preset = s.at(omega1);
            plan.preset.validate()?;
        }
        plan.preset.rhythm = plan.design.locked_frequency;
        Ok(plan)
    }
}

/// Everything a run needs, validated.
#[derive(Clone, Debug, Serialize)]
pub struct RunPlan {
    pub gait: Gait,
    /// The robot's size and what it implies (thresholds, preset scaling).
    pub robot: RobotDesc,
    /// The gait's parameters for this robot (a preset row, config applied).
    pub preset: GaitPreset,
    /// The CPG design for `gait` (its locked rhythm is `preset.rhythm`).
    #[serde(skip)]
    pub design: Design,
    /// Physics timestep, s.
    pub timestep: f64,
    /// Physics steps per control tick.
    pub substeps: u32,
    /// Simulated duration, s.
    pub duration: f64,
    /// Seed of the CPG's initial phase perturbation.
    pub seed: u64,
    /// Initial oscillator amplitude as a fraction of the locked amplitude.
    pub initial_amplitude: f64,
    /// Recording rate, frames per second of sim time.
    pub record_rate_hz: f64,
    /// Analysis window start, s.
    pub settle_s: f64,
    /// ω₁ ramp with gait changes (`--omega1-ramp`, `--transition`).
    pub schedule: Option<Schedule>,
    /// Closed-loop ω₁ for a commanded speed (`--speed`).
    pub speed: Option<SpeedControl>,
    /// The gait's leg mapping as a function of ω₁ (the trot's), config overrides included;
    /// `preset` is its value at the design's ω₁, and speed control follows it as ω₁ moves.
    pub preset_schedule: Option<crate::schedule::PresetSchedule>,
    /// Velocity commands (`--cmd`, `--cmd-schedule`); `None`: straight ahead, heading held.
    pub command: Option<crate::world::command::CommandTimeline>,
    /// The ground (`--terrain`), built once with the model: its height function feeds the hip
    /// height and the fall rule (serialized as its terrain).
    #[serde(rename = "terrain", serialize_with = "terrain_of")]
    pub ground: std::sync::Arc<crate::world::terrain::Ground>,
    /// Pushes on the base (`--push`), in time order.
    pub pushes: Vec<crate::world::disturb::Push>,
    /// `--payload` and `--friction`, as applied to the model (for the summary).
    pub payload_kg: Option<f64>,
    pub friction: Option<f64>,
}

fn terrain_of<S: serde::Serializer>(g: &std::sync::Arc<crate::world::terrain::Ground>, s: S) -> std::result::Result<S::Ok, S::Error> {
    g.terrain.serialize(s)
}

/// Merge the spec, its config and the presets; load and bind the model. No simulation yet.
pub fn prepare(spec: &RunSpec) -> Result<Prepared> {
    if spec.auto_gait {
        return prepare_auto_gait(spec);
    }
    let cfg = match &spec.config {
        Some(p) => ConfigFile::from_file(p)?,
        None => ConfigFile::default(),
    }
    .merged(&spec.overrides);
    let gait = spec.gait;
    let RunTiming { omega1_user, duration, substeps, seed, rate, initial_amplitude } = run_timing(spec, &cfg)?;
    let LoadedRobot { model, robot, timestep, notes, ground, payload, friction } = load_robot(spec, &cfg, duration, substeps)?;
    let desc = describe(spec, &model, &robot)?;

    let mut preset = desc.preset(gait);
    preset.apply(&cfg.gait);
    preset.apply_feedback(&cfg.feedback);
    preset.validate()?;
    let mut preset_schedule = preset_schedule(&desc, gait, &cfg)?;
    // Terrain with steps or relief (stairs, rough ground): the swing clears twice its height
    // unless the config sets the step height.
    let relief = spec.terrain.relief_m();
    if relief > 0.0 && cfg.gait.step_height.is_none() {
        preset.step_height = preset.step_height.max(2.0 * relief);
        if let Some(s) = &mut preset_schedule {
            for p in s.presets_mut() {
                p.step_height = p.step_height.max(2.0 * relief);
            }
        }
    }
    let mut dspec = cpg::DesignSpec::for_gait(gait);
    // Under --speed, a gait whose leg mapping follows ω₁ starts where its nominal speed (stance
    // stroke / stance time) is the one asked for; speed control then trims ω₁. Starting at the
    // preset's ω₁ instead, the integrator sweeps ω₁ through the anchors in a few seconds, and
    // the feet can be left in another pattern (a trot at 1.4-1.5 m/s on two seeds of three).
    let preset_rhythm = preset.rhythm;
    // `--speed-ramp A:B` (one gait) is `--speed` whose target ramps from A to B.
    if spec.speed.is_some() && spec.speed_ramp.is_some() {
        return Err(Error::input("--speed and --speed-ramp cannot be combined: give one"));
    }
    let speed_cmd = spec.speed.or(spec.speed_ramp.map(|r| r.start));
    let speed_start = match (omega1_user, speed_cmd, &preset_schedule) {
        (None, Some(v), Some(s)) if v.is_finite() && v > 0.0 => Some({
            let (lo, hi) = omega1_band(preset_rhythm);
            s.omega1_for_nominal_speed(v, lo, hi)
        }),
        _ => None,
    };
    let omega1_user = omega1_user.or(speed_start);
    match omega1_user {
        // The user's knob is ω₁ itself; the locked rhythm Ω follows from the design.
        Some(w) => {
            dspec.omega1 = w;
            dspec.rhythm = None;
        }
        // Preset: step at the preset's rhythm (Ω = ω₁ except for the gallops, where Ω − ω₁ ≠ 0).
        None => dspec.rhythm = Some(preset.rhythm),
    }
    if let Some(mu) = cfg.cpg.mu {
        dspec.mu = positive("cpg.mu", mu)?;
    }
    if let Some(k) = cfg.cpg.kmax {
        dspec.kmax = positive("cpg.kmax", k)?;
    }
    if let Some(m) = &cfg.cpg.method {
        dspec.method = m.parse()?;
    }
    // The presets at the default μ, kmax and method pass the basin check (tests, 200 starts);
    // a changed [cpg] section gets it here (and the best gains that pass it).
    if cfg.cpg.mu.is_some() || cfg.cpg.kmax.is_some() || cfg.cpg.method.is_some() {
        dspec.certify_starts = cpg::design::DEFAULT_CERTIFY_STARTS;
    }
    let design = cpg::design(&dspec)?;
    if let Some(s) = &preset_schedule {
        preset = s.at(design.omega1);
    }
    // From here on the preset's rhythm is the designed one.
    preset.rhythm = design.locked_frequency;
    let schedule = schedule(spec, duration, gait, &design, &preset, &cfg, &dspec, &desc)?;
    let speed = match speed_cmd {
        None => None,
        Some(v) => {
            let flag = if spec.speed.is_some() { "--speed" } else { "--speed-ramp" };
            positive(flag, v)?;
            if let Some(r) = spec.speed_ramp {
                positive("--speed-ramp", r.end)?;
            }
            if schedule.is_some() {
                return Err(Error::input(format!("{flag} cannot be combined with --omega1-ramp or --transition")));
            }
            let w = design.omega1;
            let mut ctl = SpeedControl::new(v, omega1_band(w));
            if speed_start.is_some() {
                // Started at the commanded speed's ω₁: the band is the preset's, and the
                // integrator waits out the soft start.
                ctl = SpeedControl::new(v, omega1_band(preset_rhythm));
                ctl.hold_s = SPEED_START_HOLD_S;
            }
            ctl.ramp = spec.speed_ramp.map(|r| (r.start, r.end, duration));
            Some(ctl)
        }
    };
    let command = spec.command_timeline()?;
    if command.is_some() && (speed.is_some() || schedule.is_some()) {
        return Err(Error::input("--cmd/--cmd-schedule cannot be combined with --speed, --omega1-ramp or --transition (the command sets the foot strokes at the gait's omega1)"));
    }
    let pushes = spec.push.map_or_else(Vec::new, |p| p.pushes(duration, seed));
    let settle_s = crate::analysis::settle_s(duration, speed.is_some());
    let plan = RunPlan {
        gait,
        robot: desc,
        preset,
        design: design.clone(),
        timestep,
        substeps,
        duration,
        seed,
        initial_amplitude,
        record_rate_hz: rate,
        settle_s,
        schedule,
        speed,
        preset_schedule,
        command,
        ground,
        pushes,
        payload_kg: payload,
        friction,
    };
    let model_path = spec.model.as_ref().map_or_else(|| "models/quadruped.xml (built-in)".to_string(), |p| p.display().to_string());
    let meta = RunMeta {
        gait,
        model_path,
        config: serde_json::to_value(&plan).unwrap_or_default(),
        design: serde_json::to_value(&design).unwrap_or_default(),
        rate_hz: rate,
    };
    Ok(Prepared { model: std::sync::Arc::new(model), robot, plan, meta, notes })
}

/// The run's times and counts, from the spec over the config file, each checked: ω₁ when the
/// user gives it, the duration, substeps, seed, recording rate and the soft start's amplitude.
struct RunTiming {
    omega1_user: Option<f64>,
    duration: f64,
    substeps: u32,
    seed: u64,
    rate: f64,
    initial_amplitude: f64,
}

fn run_timing(spec: &RunSpec, cfg: &ConfigFile) -> Result<RunTiming> {
    // ω₁ itself, when the user gives it (a flag wins over the config file).
    let omega1_user = match (spec.omega1, cfg.gait.omega1) {
        (Some(w), _) => Some(positive("--omega1", w)?),
        (None, Some(w)) => Some(positive("gait.omega1", w)?),
        (None, None) => None,
    };
    let duration = spec.duration.or(cfg.sim.duration).unwrap_or(DEFAULT_DURATION_S);
    let duration_name = if spec.duration.is_none() && cfg.sim.duration.is_some() { "sim.duration" } else { "--duration" };
    positive(duration_name, duration)?;
    if duration > 1.0e6 {
        return Err(Error::input(format!("{duration_name} must be at most 1e6 s, got {duration}")));
    }
    let substeps = spec.substeps.or(cfg.sim.substeps).unwrap_or(1);
    if substeps == 0 {
        return Err(Error::input("--substeps (sim.substeps) must be an integer >= 1"));
    }
    let seed = spec.seed.or(cfg.sim.seed).unwrap_or(DEFAULT_SEED);
    let rate = cfg.record.rate_hz.unwrap_or(50.0);
    positive("record.rate_hz", rate)?;
    let initial_amplitude = cfg.cpg.initial_amplitude.unwrap_or(0.1);
    if !(initial_amplitude > 0.0 && initial_amplitude <= 1.0) {
        return Err(Error::input(format!("cpg.initial_amplitude must be in (0, 1], got {initial_amplitude}")));
    }

    Ok(RunTiming { omega1_user, duration, substeps, seed, rate, initial_amplitude })
}

/// The robot of a run, loaded once and edited once: the model (the built-in one or the spec's
/// MJCF, with its floor, terrain and payload built in, the timestep set, friction applied), the
/// parts bound, the notes for the user, the ground and the checked payload and friction.
struct LoadedRobot {
    model: MjModel,
    robot: Robot,
    timestep: f64,
    notes: Vec<String>,
    ground: std::sync::Arc<crate::world::terrain::Ground>,
    payload: Option<f64>,
    friction: Option<f64>,
}

fn load_robot(spec: &RunSpec, cfg: &ConfigFile, duration: f64, substeps: u32) -> Result<LoadedRobot> {
    // The robot, bound before the presets: they depend on its size.
    let file_map = match &spec.robot {
        Some(p) => Some(RobotMap::from_file(p)?),
        None => None,
    };
    if spec.robot.is_some() && spec.model.is_none() {
        return Err(Error::input("--robot needs --model: the mapping names parts of another MJCF"));
    }
    let mut model = model_file::load_model(spec.model.as_deref())?;
    // The parts: named by the mapping file, the built-in model's names, or found from the
    // kinematic tree of another model.
    let map = match (file_map, &spec.model) {
        (Some(m), _) => m,
        (None, None) => RobotMap::builtin(),
        (None, Some(p)) => crate::robot::discover::discover(&model).map_err(|e| Error::input(format!("{e}: {}", p.display())))?,
    };
    let timestep_given = match (spec.timestep, cfg.sim.timestep) {
        (Some(dt), _) => Some((dt, "--timestep")),
        (None, dt) => dt.map(|dt| (dt, "sim.timestep")),
    };
    let timestep = model_file::prepare_model(&mut model, timestep_given)?;
    if !(1e-6..=0.05).contains(&timestep) {
        return Err(Error::input(format!("--timestep (sim.timestep) must be in [1e-6, 0.05] s, got {timestep:?}")));
    }
    let control_period = timestep * substeps as f64;
    if control_period > 0.05 {
        return Err(Error::input(format!("--timestep × --substeps (the control period) must be at most 0.05 s, got {control_period} s")));
    }
    if duration < control_period {
        return Err(Error::input(format!("--duration ({duration} s) must be at least one control period ({control_period} s)")));
    }
    let mut notes = Vec::new();
    if spec.model.is_some() {
        notes.extend(crate::robot::bind::to_torque_motors(&mut model, &map));
    }
    let bind = |model: &MjModel| {
        Robot::bind(model, &map).map_err(|e| match &spec.model {
            Some(p) => Error::input(format!("{e}: {}", p.display())),
            None => e,
        })
    };
    let mut robot = bind(&model)?;
    // A model without ground: the robot would fall through nothing (once seen: "fell at 0.17 s
    // to −1.94 m", exit 0). Add a plane unless asked not to.
    let ground = (0..model.ngeom() as usize).any(|g| !robot.owns_geom(&model, g));
    let mut add_floor = false;
    if let (false, Some(path)) = (ground, &spec.model) {
        if spec.no_floor {
            notes.push(format!("the model has no ground and --no-floor keeps it so: the robot will fall: {}", path.display()));
        } else {
            add_floor = true;
            notes.push(format!("the model has no ground; added a plane at z = 0 (--no-floor keeps the model as it is): {}", path.display()));
        }
    }
    // The scene's edits: terrain and payload are built into the model; friction is
    // set on the compiled one.
    let payload = spec.payload.map(crate::world::disturb::check_payload).transpose()?;
    let friction = spec.friction.map(crate::world::disturb::check_friction).transpose()?;
    let terrain = spec.terrain;
    let ground = std::sync::Arc::new(terrain.ground());
    if add_floor || !terrain.is_flat() || payload.is_some() {
        let ipos = model.body_ipos()[robot.base_body];
        let edits = ModelEdits { floor: add_floor, ground: &ground, payload: payload.map(|kg| (map.base.as_str(), ipos, kg)) };
        model = model_file::load_model_edited(spec.model.as_deref(), &edits)?;
        model_file::prepare_model(&mut model, Some((timestep, "--timestep")))?;
        if spec.model.is_some() {
            crate::robot::bind::to_torque_motors(&mut model, &map);
        }
        robot = bind(&model)?;
    }
    if let Some(mu) = friction {
        crate::world::disturb::set_friction(&mut model, mu);
    }
    Ok(LoadedRobot { model, robot, timestep, notes, ground, payload, friction })
}

/// The leg mapping of `gait` as a function of ω₁ (its speed anchors for this robot, the
/// config's values winning at every anchor, each checked); `None` for a gait without anchors or
/// with `gait.speed_anchors = false`.
fn preset_schedule(desc: &RobotDesc, gait: Gait, cfg: &ConfigFile) -> Result<Option<crate::schedule::PresetSchedule>> {
    let Some(mut s) = desc.preset_schedule(gait).filter(|_| cfg.gait.speed_anchors != Some(false)) else { return Ok(None) };
    for p in s.presets_mut() {
        p.apply(&cfg.gait);
        p.apply_feedback(&cfg.feedback);
        p.validate()?;
    }
    Ok(Some(s))
}

/// The ω₁ schedule of an ω₁ ramp and gait transitions (None without either).
fn schedule(
    spec: &RunSpec,
    duration: f64,
    gait: Gait,
    design: &cpg::Design,
    preset: &GaitPreset,
    cfg: &ConfigFile,
    dspec: &cpg::DesignSpec,
    desc: &RobotDesc,
) -> Result<Option<Schedule>> {
    // Checked even when unused: a bad value is a mistake on the command line either way.
    let tau_s = spec.transition_tau.unwrap_or(crate::spec::DEFAULT_TRANSITION_TAU_S);
    if !(tau_s.is_finite() && tau_s > 0.0) {
        return Err(Error::input(format!("--transition-tau must be a finite number > 0, got {tau_s}")));
    }
    if spec.omega1_ramp.is_none() && spec.transitions.is_empty() {
        return Ok(None);
    }
    let (a, b) = match spec.omega1_ramp {
        Some(r) => {
            crate::error::finite("--omega1-ramp", r.start)?;
            crate::error::finite("--omega1-ramp", r.end)?;
            (r.start, r.end)
        }
        None => (design.omega1, design.omega1),
    };
    // A gait change fires when ω₁ crosses its W during the ramp: W must lie inside it.
    for t in &spec.transitions {
        let (lo, hi) = (a.min(b), a.max(b));
        if spec.omega1_ramp.is_none() {
            return Err(Error::input(format!(
                "--transition {t} can never fire: ω₁ stays at {a:.3} rad/s without --omega1-ramp A:B (a ramp through {} rad/s)",
                t.omega1
            )));
        }
        if !(t.omega1 > lo && t.omega1 <= hi) {
            return Err(Error::input(format!("--transition {t} can never fire: {} rad/s is outside the ramp {a}:{b} rad/s", t.omega1)));
        }
    }
    for w in [a, b] {
        positive("--omega1-ramp", w)?;
        design.with_omega1(w).map_err(|e| Error::input(format!("--omega1-ramp: {e}")))?;
    }
    let mut stages = vec![Stage { gait, from_omega1: f64::NEG_INFINITY, blend: Blend::new(&design.with_omega1(a)?, preset), anchors: None }];
    for t in &spec.transitions {
        crate::error::finite("--transition", t.omega1)?;
        let g = t.gait;
        // A gait whose leg mapping follows ω₁ takes the mapping of the ω₁ it switches at.
        let blend = stage_blend(desc, g, t.omega1, cfg, dspec)?;
        stages.push(Stage { gait: g, from_omega1: t.omega1, blend, anchors: None });
    }
    stages[1..].sort_by(|x, y| x.from_omega1.total_cmp(&y.from_omega1));
    Ok(Some(Schedule { omega1_start: a, omega1_end: b, ramp_s: duration, tau_s, stages, drive: None }))
}

/// The parameters of gait `g` at ω₁ = `omega1` as a stage of a schedule: its leg mapping (the
/// speed anchors' at ω₁ for a gait that has them, else the robot's preset; the config applied)
/// and its design (with `base`'s μ, kmax and method), at the design's own locked rhythm.
fn stage_blend(desc: &RobotDesc, g: Gait, omega1: f64, cfg: &ConfigFile, base: &cpg::DesignSpec) -> Result<Blend> {
    let mut p = match preset_schedule(desc, g, cfg)? {
        Some(s) => s.at(omega1),
        None => {
            let mut p = desc.preset(g);
            p.apply(&cfg.gait);
            p.apply_feedback(&cfg.feedback);
            p
        }
    };
    p.validate()?;
    let mut sp = cpg::DesignSpec::for_gait(g);
    sp.mu = base.mu;
    sp.kmax = base.kmax;
    sp.method = base.method;
    sp.rhythm = None;
    sp.omega1 = omega1;
    let d = cpg::design(&sp)?;
    p.rhythm = d.locked_frequency;
    Ok(Blend::new(&d, &p))
}

/// The reference robot: the built-in model bound, its description, and how far its feet sink
/// under the sink-measuring PD ([`crate::robot::desc::foot_sink`]), m. Every other robot is scaled
/// from it; it is loaded and measured once per process (it depends on nothing but the built-in
/// model), not once per prepared run.
struct Reference {
    robot: Robot,
    desc: RobotDesc,
    foot_sink_m: f64,
}

fn reference() -> Result<&'static Reference> {
    static REFERENCE: std::sync::OnceLock<std::result::Result<Reference, String>> = std::sync::OnceLock::new();
    REFERENCE
        .get_or_init(|| {
            use crate::robot::reference::{FOOT_SINK_KD, FOOT_SINK_KP};
            let model = model_file::load_model(None).map_err(|e| e.to_string())?;
            let robot = Robot::bind(&model, &RobotMap::builtin()).map_err(|e| e.to_string())?;
            let desc = RobotDesc::builtin(&robot);
            let foot_sink_m = crate::robot::desc::foot_sink(&model, &robot, FOOT_SINK_KP, FOOT_SINK_KD);
            Ok(Reference { robot, desc, foot_sink_m })
        })
        .as_ref()
        .map_err(|e| Error::runtime(format!("the built-in reference model: {e}")))
}

/// The description of the bound robot: the built-in model's own, or another model's scaled
/// against the built-in one (bound once more here to measure it).
fn describe(spec: &RunSpec, model: &MjModel, robot: &Robot) -> Result<RobotDesc> {
    // A payload makes the built-in robot a heavier one: it is scaled like any other model
    // (M = its mass with the payload over the built-in one's, s = 1: stiffer legs, higher
    // contact thresholds).
    if spec.model.is_none() && spec.payload.is_none() {
        return Ok(RobotDesc::builtin(robot));
    }
    let Reference { robot: builtin_robot, desc: reference, foot_sink_m: builtin_sink } = reference()?;
    let mut name = match &spec.model {
        Some(path) => path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned()),
        None => reference.name.clone(),
    };
    if let Some(kg) = spec.payload {
        name.push_str(&format!(" + {kg} kg payload"));
    }
    let mut desc = RobotDesc::scaled(&name, robot, reference);
    if let Some(s) = desc.similarity {
        // Another model's walks get the stiffness margin; the built-in model with a payload
        // keeps its own rows', tuned on it (none).
        if spec.model.is_some() {
            desc.walk_stiffness = crate::robot::desc::walk_stiffness(robot, builtin_robot, &s);
            desc.trot_stiffness = crate::robot::desc::trot_stiffness(robot, builtin_robot, &s);
        }
        // Soft feet: the sink beyond the built-in model's, measured the same way, raises the swing.
        use crate::robot::desc::foot_sink;
        use crate::robot::reference::{FOOT_SINK_KD, FOOT_SINK_KP};
        desc.foot_sink_m = foot_sink(model, robot, s.stiffness(FOOT_SINK_KP), s.damping(FOOT_SINK_KD));
        desc.step_height_extra_m = (desc.foot_sink_m - s.length(*builtin_sink)).max(0.0);
    }
    Ok(desc)
}

/// `quadcpg map --json` as read back: the rows' fields that the auto gait needs.
#[derive(serde::Deserialize)]
struct MapFile {
    rows: Vec<MapFileRow>,
}

#[derive(serde::Deserialize)]
struct MapFileRow {
    gait: Gait,
    #[serde(default)]
    reached: bool,
    speed_mps: Option<f64>,
    omega1: Option<f64>,
    cost_of_transport: Option<f64>,
}

/// An energy map's reached rows per gait: (speed m/s, ω₁ rad/s, cost of transport), by speed,
/// gaits in the map's order. Read from `quadcpg map --json` output; errors name the file.
pub fn read_gait_map(path: &std::path::Path) -> Result<Vec<(Gait, Vec<(f64, f64, f64)>)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("cannot read the gait map {}: {e}", path.display())))?;
    let map: MapFile = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text)).map_err(|e| {
        let at = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            Error::input(format!("the gait map is not JSON (line {}): {}", inner.line(), path.display()))
        } else if at == "." && inner.to_string().contains("missing field `rows`") {
            Error::input(format!("the gait map has no `rows` (expected `quadcpg map --json` output): {}", path.display()))
        } else {
            Error::input(format!("the gait map's {at}: {inner}: {}", path.display()))
        }
    })?;
    let mut out: Vec<(Gait, Vec<(f64, f64, f64)>)> = Vec::new();
    for (i, r) in map.rows.iter().enumerate().filter(|(_, r)| r.reached) {
        let num = |v: Option<f64>, k: &str| v.filter(|x| x.is_finite()).ok_or_else(|| Error::input(format!("the gait map's row {i} has no {k}: {}", path.display())));
        let point = (num(r.speed_mps, "speed_mps")?, num(r.omega1, "omega1")?, num(r.cost_of_transport, "cost_of_transport")?);
        match out.iter_mut().find(|(g, _)| *g == r.gait) {
            Some((_, c)) => c.push(point),
            None => out.push((r.gait, vec![point])),
        }
    }
    for (_, c) in &mut out {
        c.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    if out.is_empty() {
        return Err(Error::input(format!("the gait map has no reached rows: {}", path.display())));
    }
    Ok(out)
}

/// `--speed-ramp A:B --auto-gait --map PATH`: the run starts in the gait cheapest at A, at the
/// map's ω₁ for it, and a speed drive ([`crate::schedule::SpeedDrive`]) changes gait (through the
/// transitions' parameter relaxation) and ω₁ as the commanded speed ramps to B.
fn prepare_auto_gait(spec: &RunSpec) -> Result<Prepared> {
    // Read once: the first gait's run and the other stages both need it.
    let spec = &spec.clone().with_inputs_read()?;
    if spec.speed.is_some() || spec.omega1.is_some() || spec.omega1_ramp.is_some() || !spec.transitions.is_empty() {
        return Err(Error::input("--auto-gait chooses the gait and its omega1 itself: it cannot be combined with --speed, --omega1, --omega1-ramp or --transition"));
    }
    // The speed to choose by: the ramp's, or the velocity command's planar speed.
    let command = spec.command_timeline()?;
    let (v_start, v_end) = match (spec.speed_ramp, &command) {
        (Some(_), Some(_)) => return Err(Error::input("--auto-gait takes the speed from --speed-ramp or from the velocity command (--cmd, --cmd-schedule), not both")),
        (Some(r), None) => {
            positive("--speed-ramp", r.start)?;
            positive("--speed-ramp", r.end)?;
            (r.start, r.end)
        }
        (None, Some(_)) => (0.0, 0.0),
        (None, None) => return Err(Error::input("--auto-gait needs --speed-ramp A:B (m/s) or a velocity command (--cmd, --cmd-schedule)")),
    };
    let h = spec.gait_hysteresis;
    if !(h.is_finite() && (0.0..=1.0).contains(&h)) {
        return Err(Error::input(format!("--gait-hysteresis must be in [0, 1], got {h}")));
    }
    let path = spec.gait_map.as_ref().ok_or_else(|| Error::input("--auto-gait needs --map PATH (the output of quadcpg map --json)"))?;
    let gaits = read_gait_map(path)?;
    let curves: Vec<Vec<(f64, f64, f64)>> = gaits.iter().map(|g| g.1.clone()).collect();
    let probe = crate::schedule::SpeedDrive { v_start, v_end, ramp_s: 1.0, command: command.clone(), curves: curves.clone(), hysteresis: h };
    // The first gait: the cheapest at the first speed, else the one whose speeds come nearest.
    let v0 = probe.speed(0.0);
    let first = (0..curves.len())
        .filter_map(|s| probe.cost(s, v0).map(|c| (s, c)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|x| x.0)
        .unwrap_or_else(|| {
            let gap = |c: &[(f64, f64, f64)]| if v0 < c[0].0 { c[0].0 - v0 } else { v0 - c[c.len() - 1].0 };
            (0..curves.len()).min_by(|&a, &b| gap(&curves[a]).total_cmp(&gap(&curves[b]))).unwrap_or(0)
        });
    // Stage 0 is the first gait (the controller starts in stage 0).
    let mut order: Vec<usize> = vec![first];
    order.extend((0..gaits.len()).filter(|&i| i != first));
    let w0 = probe.omega1(first, v0).ok_or_else(|| Error::input(format!("the gait map has no ω₁ for {}: {}", gaits[first].0, path.display())))?;
    let mut base = prepare(&RunSpec { gait: gaits[first].0, omega1: Some(w0), auto_gait: false, speed_ramp: None, gait_map: None, ..spec.clone() })?;
    if command.is_some() {
        // The drive sets ω₁ (each stage's speed anchors included): the command's own ω₁ follow
        // (the trot's, above its nominal speed) would fight it.
        base.plan.preset_schedule = None;
    }
    let cfg = ConfigFile::default().merged(&spec.overrides);
    let desc = base.plan.robot.clone();
    // μ, kmax and the method of each stage's design: the gait's own defaults, the config's
    // where it sets them.
    let design_base = |g: Gait| -> Result<cpg::DesignSpec> {
        let mut d = cpg::DesignSpec::for_gait(g);
        if let Some(mu) = cfg.cpg.mu {
            d.mu = mu;
        }
        if let Some(k) = cfg.cpg.kmax {
            d.kmax = k;
        }
        if let Some(m) = &cfg.cpg.method {
            d.method = m.parse()?;
        }
        Ok(d)
    };
    let mut stages = Vec::with_capacity(order.len());
    for &i in &order {
        let g = gaits[i].0;
        let anchors = preset_schedule(&desc, g, &cfg)?;
        let blend = if i == first { Blend::new(&base.plan.design, &base.plan.preset) } else { stage_blend(&desc, g, curves[i][0].1, &cfg, &design_base(g)?)? };
        stages.push(Stage { gait: g, from_omega1: f64::NEG_INFINITY, blend, anchors });
    }
    let duration = base.plan.duration;
    let drive = crate::schedule::SpeedDrive { v_start, v_end, ramp_s: duration, command, curves: order.iter().map(|&i| curves[i].clone()).collect(), hysteresis: h };
    base.plan.schedule = Some(Schedule { omega1_start: w0, omega1_end: w0, ramp_s: duration, tau_s: spec.transition_tau.unwrap_or(crate::spec::DEFAULT_AUTO_GAIT_TAU_S), stages, drive: Some(drive) });
    base.meta.config = serde_json::to_value(&base.plan).unwrap_or_default();
    base.notes.push(format!(
        "auto gait: {} gaits from the map {} ({}), starting in the {} at {:.3} m/s, omega1 {:.3} rad/s",
        gaits.len(),
        path.display(),
        gaits.iter().map(|g| g.0.name()).collect::<Vec<_>>().join(", "),
        gaits[first].0,
        v0,
        w0
    ));
    Ok(base)
}
