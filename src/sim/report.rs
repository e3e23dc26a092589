//! The run's report: the [`Summary`] (its field names are a contract other tools read) and its
//! assembly from the analyzer, the controller's transitions and the plan at the end of a run.

use serde::Serialize;

use super::Sim;
use crate::sim::analysis::GaitMetrics;
use crate::gait::Gait;
use crate::robot::RobotDesc;
use crate::control::schedule::Transition;

/// The `run` summary (its field names are a contract; docs/cli.md, "The summary").
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub gait: Gait,
    pub omega1: f64,
    pub duration_s: f64,
    pub interrupted: bool,
    #[serde(flatten)]
    pub metrics: GaitMetrics,
    pub target_footfall_phase: [f64; 4],
    pub locked_frequency_hz: f64,
    pub sim_steps: u64,
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub ik_clamped_ticks: u64,
    /// Per leg (LF, RF, LH, RH), how many times its stumble reflex fired (`gait.stumble_height`).
    pub stumble_reflexes: [u64; 4],
    /// Control ticks on which at least one joint's torque was at its limit.
    pub torque_limited_ticks: u64,
    /// That count over all control ticks, in [0, 1].
    pub torque_limited_fraction: f64,
    /// ω₁ at the start (differs from `omega1`, the final one, under a schedule or `--speed`).
    pub omega1_initial: f64,
    /// Gait changes of a schedule, with the strides each took.
    pub transitions: Vec<Transition>,
    /// The gait in force at the end (differs from `gait` after a transition).
    pub final_gait: Gait,
    /// The robot: its measured size and what it implies (see [`RobotDesc`]).
    pub robot: RobotDesc,
    /// Signed footfall error to `target_footfall_phase`, cycles, in [−0.5, 0.5).
    pub footfall_error_cycles: [f64; 4],
    /// Each gait's part of the run: the analysis window cut at every gait change, each part from
    /// the change's lock (or its switch, if it never locked) to the next switch. One segment
    /// without transitions.
    pub segments: Vec<Segment>,
    /// Commanded speed of `--speed`, m/s.
    pub speed_command_mps: Option<f64>,
    /// The ceiling speed control's step guard put on ω₁ where the legs stopped keeping up with
    /// the rhythm (missed touchdowns), rad/s; `None` when it never acted
    /// ([`crate::control::schedule::SpeedControl::guard`]).
    pub speed_ceiling_omega1: Option<f64>,
    /// The feet walked the gait in force at the end, over its segment, and did not fall (see
    /// [`crate::sim::analysis::gait_verdict`]).
    pub gait_ok: bool,
    /// Why not, one clause each (empty when `gait_ok`).
    pub gait_warnings: Vec<String>,
    /// What the run was asked and did not do, beyond the gait (a speed not reached, one beyond
    /// the energy map's fastest gait), one line each; empty when it did what was asked.
    pub request_warnings: Vec<String>,
    /// Measured over the window in the robot's heading frame, stride by stride (LF touchdown to
    /// LF touchdown): forward and sideways speed (m/s), yaw rate (rad/s).
    pub forward_speed_heading_mps: f64,
    pub lateral_speed_mps: f64,
    pub yaw_rate_radps: f64,
    /// Planar speed over |yaw rate| when the robot turns (|yaw rate| > 0.02 rad/s), m.
    pub turn_radius_m: Option<f64>,
    /// The velocity command (`--cmd`, `--cmd-schedule`), and how well it was tracked.
    pub cmd: Option<CmdReport>,
    /// The terrain (`--terrain`), and the distance and speed along the ground over the window.
    pub terrain: crate::world::terrain::Terrain,
    pub ground_distance_m: f64,
    pub ground_speed_mps: f64,
    /// Pushes applied (`--push`), in order; `fall_after_push` names the last push before a fall.
    pub pushes: Vec<crate::world::disturb::Push>,
    pub pushes_applied: usize,
    pub fall_after_push: Option<FallAfterPush>,
    /// `--payload` kg and `--friction` (null when not given).
    pub payload_kg: Option<f64>,
    pub friction: Option<f64>,
}

/// The command of a run and its tracking (see [`Summary::cmd`]).
#[derive(Clone, Debug, Serialize)]
pub struct CmdReport {
    /// `--cmd` or the schedule's path.
    pub source: String,
    pub ramped: bool,
    /// Rows `[t, vx, vy, yaw_rate]` (s, m/s, m/s, rad/s).
    pub rows: Vec<[f64; 4]>,
    /// RMS over the window's strides of each stride's measured mean minus its commanded mean.
    pub tracking_rms: CmdTracking,
    /// The window's mean command.
    pub mean: crate::world::command::Command,
}

/// Tracking errors per commanded component.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CmdTracking {
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub yaw_rate_radps: f64,
}

/// The push before a fall (see [`Summary::fall_after_push`]).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FallAfterPush {
    /// Index into `pushes`.
    pub push: usize,
    pub push_t_s: f64,
    pub fell_at_s: f64,
}

/// One gait's part of a run (see [`Summary::segments`]).
#[derive(Clone, Debug, Serialize)]
pub struct Segment {
    pub gait: Gait,
    /// s
    pub t_start: f64,
    /// s
    pub t_end: f64,
    /// Measured over the segment (LF = 0); NaN (null) where a leg never landed in an LF stride.
    pub footfall_phase: [f64; 4],
    /// The gait's table footfall phases.
    pub target_footfall_phase: [f64; 4],
    /// Signed error of `footfall_phase` to the target, cycles, in [−0.5, 0.5).
    pub footfall_error_cycles: [f64; 4],
    /// Per leg, touchdowns per CPG cycle over the segment (1.0: a step every cycle).
    pub touchdowns_per_cycle: [f64; 4],
    /// LF's touchdowns per second over the segment, Hz.
    pub stride_frequency_hz: f64,
    /// The oscillators' frequency over the segment, Hz.
    pub cpg_frequency_hz: f64,
    /// Along the initial heading, m/s.
    pub mean_forward_speed_mps: f64,
}

/// Stride-by-stride motion over the window (see [`Sim::motion`]).
pub(super) struct Motion {
    pub(super) forward: f64,
    pub(super) lateral: f64,
    pub(super) yaw_rate: f64,
    pub(super) tracking: CmdTracking,
}

/// A point of the run where a segment starts or ends: sim time and base position.
#[derive(Clone, Copy, Debug)]
pub(super) struct Boundary {
    pub(super) t: f64,
    pub(super) base_pos: [f64; 3],
}


impl<M: mujoco_rs::wrappers::mj_model::traits::ModelType> Sim<M> {
    pub fn summary(&self, wall_s: f64, interrupted: bool) -> Summary {
        // Sim time as steps × timestep: MuJoCo's own clock has summed the step rounding
        // (4.999999999999671 for a 5 s run).
        let t = self.steps as f64 * self.plan.timestep;
        let metrics = self.analyzer.summary();
        let footfall_error_cycles = crate::sim::analysis::footfall_error(metrics.footfall_phase, self.plan.design.footfall);
        let segments = self.segments(&metrics);
        let mut gait_warnings = Vec::new();
        if let Some(t) = metrics.fell_at_s {
            gait_warnings.push(format!("fell at {t:.2} s"));
        }
        match segments.last() {
            Some(seg) if seg.t_end > seg.t_start => gait_warnings.extend(crate::sim::analysis::gait_verdict(&crate::sim::analysis::GaitEvidence {
                footfall_error: seg.footfall_error_cycles,
                touchdowns_per_cycle: seg.touchdowns_per_cycle,
                stride_frequency_hz: seg.stride_frequency_hz,
                cpg_frequency_hz: seg.cpg_frequency_hz,
            })),
            _ => gait_warnings.push("no analysis window (the run was too short)".into()),
        }
        let motion = self.motion(&metrics);
        let mean_hip = metrics.mean_hip_height_m;
        let fall_after_push = metrics.fell_at_s.and_then(|tf| {
            let k = self.plan.pushes.iter().rposition(|p| p.t_s <= tf)?;
            Some(FallAfterPush { push: k, push_t_s: self.plan.pushes[k].t_s, fell_at_s: tf })
        });
        let pushes: Vec<_> = self.plan.pushes.iter().copied().filter(|p| p.t_s < t).collect();
        let (ground_distance_m, ground_speed_mps) = {
            let (w, e) = (self.analyzer.window_sample(), self.analyzer.last_sample());
            match (w, e) {
                (Some(w), Some(e)) => {
                    let rise = e.ground_z - w.ground_z;
                    let d = metrics.distance_m;
                    let g = d.signum() * d.hypot(rise);
                    let span = metrics.analysis_window_s[1] - metrics.analysis_window_s[0];
                    (g, if span > 0.0 { g / span } else { f64::NAN })
                }
                _ => (f64::NAN, f64::NAN),
            }
        };
        let mut request_warnings = self.plan.warnings.clone();
        if let Some(ctl) = self.plan.speed {
            let w = self.controller.omega1();
            let at_top = w >= ctl.omega1_max - 1e-9;
            let ceiling = self.controller.speed_ceiling();
            match ctl.ramp {
                // A ramp's speed changes all along: what can be said is that ω₁ ended at the
                // top of its band (or at the step guard's ceiling), so the speed asked at the end
                // was out of reach.
                Some((_, end, _)) if at_top => request_warnings.push(format!(
                    "speed_ramp asked up to {end} m/s, but ω₁ ended at the top of its band ({:.2} rad/s): the speed was capped below that",
                    ctl.omega1_max
                )),
                Some((_, end, _)) if ceiling.is_some_and(|c| w >= c - 1e-9) => request_warnings.push(format!(
                    "speed_ramp asked up to {end} m/s, but ω₁ ended at {w:.2} rad/s, above which the legs missed steps (the rhythm was faster than the feet could follow): the speed was capped below that"
                )),
                Some(_) => {}
                None => {
                    let v = metrics.mean_forward_speed_mps;
                    // The speed loop's integral settles on the target: a mean further off than a
                    // tenth of it (or 5 cm/s) over the window is a speed the gait did not reach.
                    if !(v.is_finite() && (v - ctl.target_mps).abs() <= (0.1 * ctl.target_mps).max(0.05)) {
                        let top = match self.controller.speed_ceiling() {
                            Some(c) => format!(", ω₁ held at {c:.2} rad/s and below: above it the legs missed steps (the rhythm was faster than the feet could follow)"),
                            None if at_top => format!(", ω₁ at the top of its band ({:.2} rad/s)", ctl.omega1_max),
                            None => String::new(),
                        };
                        request_warnings.push(format!("speed {} m/s was not reached: {v:.3} m/s over the analysis window{top}", ctl.target_mps));
                    }
                }
            }
        }
        Summary {
            request_warnings,
            forward_speed_heading_mps: motion.forward,
            lateral_speed_mps: motion.lateral,
            yaw_rate_radps: motion.yaw_rate,
            turn_radius_m: (motion.yaw_rate.abs() > 0.02).then(|| motion.forward.hypot(motion.lateral) / motion.yaw_rate.abs()),
            cmd: self.plan.command.as_ref().map(|tl| CmdReport {
                source: tl.source.clone(),
                ramped: tl.ramped,
                rows: tl.rows.iter().map(|(t, c)| [*t, c.vx_mps, c.vy_mps, c.yaw_rate_radps]).collect(),
                tracking_rms: motion.tracking,
                mean: tl.mean(metrics.analysis_window_s[0], metrics.analysis_window_s[1]),
            }),
            terrain: self.plan.ground.terrain,
            ground_distance_m,
            ground_speed_mps,
            pushes_applied: pushes.len(),
            pushes,
            fall_after_push,
            payload_kg: self.plan.payload_kg,
            friction: self.plan.friction,
            gait_ok: gait_warnings.is_empty(),
            gait_warnings,
            gait: self.plan.gait,
            omega1: self.controller.omega1(),
            duration_s: t,
            interrupted,
            final_gait: self.controller.gait(),
            robot: self.plan.robot.clone(),
            footfall_error_cycles,
            segments,
            metrics,
            target_footfall_phase: self.plan.design.footfall,
            locked_frequency_hz: self.controller.rhythm() / std::f64::consts::TAU,
            sim_steps: self.steps,
            wall_s,
            realtime_factor: if wall_s > 0.0 { t / wall_s } else { 0.0 },
            ik_clamped_ticks: self.controller.ik_clamped(),
            stumble_reflexes: self.controller.stumbles(),
            torque_limited_ticks: self.torque_limited,
            torque_limited_fraction: self.torque_limited as f64 / (self.steps / self.plan.substeps as u64).max(1) as f64,
            omega1_initial: self.plan.design.omega1,
            transitions: {
                let h = mean_hip;
                let mut trs = self.controller.transitions().to_vec();
                for tr in &mut trs {
                    tr.froude = tr.speed_mps.map(|v| v * v / (crate::sim::analysis::G * h));
                }
                trs
            },
            speed_command_mps: self.plan.speed.map(|c| c.target_mps),
            speed_ceiling_omega1: self.controller.speed_ceiling(),
        }
    }

    /// Stride-by-stride motion in the heading frame over the window (see
    /// [`Summary::forward_speed_heading_mps`]): each stride's displacement turned into the
    /// heading at its middle (a circle's chord is parallel to its tangent there) over its time.
    fn motion(&self, metrics: &GaitMetrics) -> Motion {
        let [w0, w1] = metrics.analysis_window_s;
        let s: Vec<_> = self.strides.iter().filter(|s| s.0 >= w0 && s.0 <= w1).collect();
        let (mut span, mut fwd, mut lat, mut turn) = (0.0, 0.0, 0.0, 0.0);
        let mut err = [0.0; 3];
        for p in s.windows(2) {
            let ((ta, pa, ya), (tb, pb, yb)) = (*p[0], *p[1]);
            let dt = tb - ta;
            let (sn, cs) = (0.5 * (ya + yb)).sin_cos();
            let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
            let m = [(dx * cs + dy * sn) / dt, (-dx * sn + dy * cs) / dt, (yb - ya) / dt];
            span += dt;
            fwd += m[0] * dt;
            lat += m[1] * dt;
            turn += m[2] * dt;
            if let Some(tl) = &self.plan.command {
                let c = tl.mean(ta, tb).as_array();
                for k in 0..3 {
                    err[k] += (m[k] - c[k]).powi(2) * dt;
                }
            }
        }
        let mean = |x: f64| if span > 0.0 { x / span } else { f64::NAN };
        let rms = |x: f64| mean(x).sqrt();
        Motion { forward: mean(fwd), lateral: mean(lat), yaw_rate: mean(turn), tracking: CmdTracking { vx_mps: rms(err[0]), vy_mps: rms(err[1]), yaw_rate_radps: rms(err[2]) } }
    }

    /// Each gait's part of the analysis window (see [`Summary::segments`]).
    fn segments(&self, metrics: &GaitMetrics) -> Vec<Segment> {
        let (Some(w), Some(end)) = (self.analyzer.window_sample(), self.analyzer.last_sample()) else { return Vec::new() };
        let end = if metrics.fell { metrics.analysis_window_s[1] } else { end.t };
        let end_pos = self.analyzer.last_sample().map_or([0.0; 3], |s| s.base_pos);
        let target_of = |gait: Gait| -> [f64; 4] {
            match &self.plan.schedule {
                Some(sch) => sch.stages.iter().find(|st| st.gait == gait).map_or([f64::NAN; 4], |st| crate::gait::footfall_of(st.blend.target)),
                None => self.plan.design.footfall,
            }
        };
        let mut out = Vec::new();
        let mut start = Boundary { t: w.t, base_pos: w.base_pos };
        let mut gait = self.plan.gait;
        let trs = self.controller.transitions();
        // A segment holds the part of the window between its gait's start (the window's start,
        // or the lock of the change into it) and the next change; a gait that ran only before
        // the window (or between a change and the next) has no segment: never an empty or
        // inverted interval with NaN numbers.
        for (i, tr) in trs.iter().enumerate() {
            let Some(&switch) = self.switches.get(i) else { break };
            if switch.t.min(end) > start.t {
                out.push(self.segment(gait, target_of(gait), start, switch, end));
            }
            gait = tr.to;
            let next = self.locks.get(i).copied().flatten().unwrap_or(switch);
            if next.t > start.t {
                start = next;
            }
        }
        if end > start.t {
            out.push(self.segment(gait, target_of(gait), start, Boundary { t: end, base_pos: end_pos }, end));
        }
        out
    }

    fn segment(&self, gait: Gait, target: [f64; 4], a: Boundary, b: Boundary, run_end: f64) -> Segment {
        let (t0, t1) = (a.t, b.t.min(run_end));
        let footfall_phase = if t1 > t0 { self.analyzer.footfall_phase(t0, t1) } else { [f64::NAN; 4] };
        let (stride_frequency_hz, cpg_frequency_hz) = self.analyzer.stride_frequency(t0, t1);
        let speed = if t1 > t0 { self.analyzer.forward_distance(a.base_pos, b.base_pos) / (b.t - a.t) } else { f64::NAN };
        Segment {
            gait,
            t_start: t0,
            t_end: t1,
            footfall_phase,
            target_footfall_phase: target,
            footfall_error_cycles: crate::sim::analysis::footfall_error(footfall_phase, target),
            touchdowns_per_cycle: self.analyzer.touchdowns_per_cycle(t0, t1),
            stride_frequency_hz,
            cpg_frequency_hz,
            mean_forward_speed_mps: speed,
        }
    }
}
