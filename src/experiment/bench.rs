//! The bench harness (`quadcpg bench`): the cost of the whole pipeline against MuJoCo's own stepping.
//!
//! Per repetition (interleaved, medians reported):
//! 1. **pipeline**: CPG → mapping → PD → step → observe, recording off, for `--duration` s of sim
//!    time, keeping the ctrl of every physics step in a preallocated buffer;
//! 2. **bare**: the same initial state, that ctrl replayed through bare `mj_step` (the physical
//!    limit: the same trajectory without a controller); `replay_matches` says whether it ended in
//!    bitwise the same state;
//! 3. **recording**: the pipeline again with a Rerun file and an MCAP file at their default rates.
//!    `recording_steps_per_s` is over the simulation loop (what recording costs while the robot
//!    runs: per-frame copies, hand-over, waits on a full queue, the other threads' competition
//!    for the cores); `recording_total_steps_per_s` adds the one-off start-up and finalization
//!    (`recording_fixed_ms`: static geometry, draining the queues, index, fsync, rename).
//!
//! Modelled on MuJoCo's `testspeed`: shared model, keyframe reset, precomputed work, steps/s.

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use super::Progress;
use crate::error::{positive, Error, Result};
use crate::plan::prepare;
use crate::record::mcap::McapSink;
use crate::record::rerun::RerunSinks;
use crate::record::{Recorder, Recorders};
use crate::sim::Sim;
use crate::spec::RunSpec;

/// A benchmark, as asked for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchSpec {
    /// The run measured (its `duration` is the sim time per measurement, s).
    pub run: RunSpec,
    /// Interleaved repetitions (medians are reported), ≥ 1.
    pub repeat: u32,
    /// Also measure with a Rerun file and an MCAP file at their default rates.
    pub recording: bool,
}

impl BenchSpec {
    /// `gait` for `duration` s, `repeat` times, with the recording measurement.
    pub fn new(gait: crate::gait::Gait, duration: f64, repeat: u32) -> Self {
        BenchSpec { run: RunSpec::for_gait(gait, duration), repeat, recording: true }
    }
}

#[derive(Debug, Serialize)]
pub struct BenchReport {
    pub gait: crate::gait::Gait,
    pub duration_s: f64,
    pub repeat: u32,
    pub steps: u64,
    pub pipeline_steps_per_s: f64,
    pub bare_steps_per_s: f64,
    /// pipeline / bare.
    pub ratio: f64,
    /// The simulation loop with recording on: steps over the loop's wall time (every per-frame
    /// cost on the simulation thread, and any wait for a full recorder queue, is inside it).
    pub recording_steps_per_s: Option<f64>,
    /// recording / pipeline.
    pub recording_ratio: Option<f64>,
    /// End to end, also counting the recorders' start-up (static geometry) and finalization
    /// (draining the queues, writing indexes, fsync, rename).
    pub recording_total_steps_per_s: Option<f64>,
    /// recording_total / pipeline.
    pub recording_total_ratio: Option<f64>,
    /// Median one-off cost of start-up plus finalization, ms.
    pub recording_fixed_ms: Option<f64>,
    pub replay_matches: bool,
    pub pipeline_samples: Vec<f64>,
    pub bare_samples: Vec<f64>,
    pub recording_samples: Vec<f64>,
    pub recording_total_samples: Vec<f64>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    let n = s.len();
    if n % 2 == 1 { s[n / 2] } else { 0.5 * (s[n / 2 - 1] + s[n / 2]) }
}

/// Measure the pipeline, bare `mj_step` and recording, `spec.repeat` times interleaved.
pub fn bench(args: &BenchSpec, progress: &dyn Progress) -> Result<BenchReport> {
    let duration = args.run.duration.unwrap_or(crate::spec::DEFAULT_DURATION_S);
    positive("--duration", duration)?;
    if args.repeat == 0 {
        return Err(Error::input("--repeat must be at least 1"));
    }
    progress.start(args.repeat as u64);
    let p = prepare(&args.run)?;
    let stop = AtomicBool::new(false);
    let mut pipeline = Vec::new();
    let mut bare = Vec::new();
    let mut recording = Vec::new();
    let mut recording_total = Vec::new();
    let mut fixed_ms = Vec::new();
    let mut replay_matches = true;
    let mut steps = 0;
    let tmp = std::env::temp_dir().join(format!("quadcpg-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io("cannot create folder", &tmp, e))?;
    let nu = p.model.nu() as usize;
    // Bare mj_step with the same ctrl from the same state; returns steps/s and the final state.
    let bare_run = |log: &[f64], qpos0: &[f64], qvel0: &[f64], t0: f64| {
        let mut data = MjData::new(&*p.model);
        data.qpos_mut().copy_from_slice(qpos0);
        data.qvel_mut().copy_from_slice(qvel0);
        data.set_time(t0);
        let start = Instant::now();
        for c in log.chunks_exact(nu) {
            data.ctrl_mut().copy_from_slice(c);
            data.step();
        }
        let rate = (log.len() / nu) as f64 / start.elapsed().as_secs_f64();
        (rate, data.qpos().to_vec(), data.qvel().to_vec())
    };
    let mut prev_log: Option<Vec<f64>> = None;
    for rep in 0..args.repeat {
        // 1. Pipeline, ctrl logged; 2. bare replay of that ctrl. Odd repetitions replay the
        // previous (identical: runs are deterministic) log *before* the pipeline, so that
        // neither side always runs second (warm caches, frequency steps).
        let mut sim = Sim::new(&p.model, p.robot.clone(), p.plan.clone())?;
        let n_steps = (p.plan.duration / p.plan.timestep).round() as usize + 1;
        // The ctrl of every physics step, kept by a step hook in a buffer allocated up front.
        let mut log: Vec<f64> = Vec::with_capacity(n_steps * nu);
        let qpos0 = sim.data.qpos().to_vec();
        let qvel0 = sim.data.qvel().to_vec();
        let t0 = sim.data.time();
        let bare_first = (rep % 2 == 1).then(|| prev_log.as_deref().map(|l| bare_run(l, &qpos0, &qvel0, t0))).flatten();
        let mut keep = |ctrl: &[f64]| {
            if log.len() + ctrl.len() <= log.capacity() {
                log.extend_from_slice(ctrl);
            }
        };
        let start = Instant::now();
        sim.run_with(&mut (), &p.meta, &stop, Some(&mut keep))?;
        let dt = start.elapsed().as_secs_f64();
        steps = sim.steps();
        pipeline.push(steps as f64 / dt);
        let (rate, q, qd) = match bare_first {
            Some(b) => b,
            None => bare_run(&log, &qpos0, &qvel0, t0),
        };
        bare.push(rate);
        replay_matches &= q == sim.data.qpos() && qd == sim.data.qvel();
        prev_log = Some(log);

        // 3. Pipeline with Rerun (file) and MCAP recording at their default rates.
        if args.recording {
            let mut recs = Recorders::new();
            let rrd = tmp.join(format!("bench-{rep}.rrd"));
            let mcap = tmp.join(format!("bench-{rep}.mcap"));
            let rerun = RerunSinks { rrd: Some(rrd.clone()), ..Default::default() };
            if let Some(r) = rerun.recorder(None, &mut recs.errors)? {
                recs.push("rerun", r);
            }
            let mcap_sink = McapSink { mcap: Some(mcap.clone()) };
            if let Some(r) = mcap_sink.recorder(true)? {
                recs.push("mcap", r);
            }
            let mut sim = Sim::new(&p.model, p.robot.clone(), p.plan.clone())?;
            let start = Instant::now();
            let (summary, _) = sim.run(&mut recs as &mut dyn Recorder, &p.meta, &stop)?;
            let dt = start.elapsed().as_secs_f64();
            recording.push(sim.steps() as f64 / summary.wall_s);
            recording_total.push(sim.steps() as f64 / dt);
            fixed_ms.push((dt - summary.wall_s) * 1e3);
            let _ = std::fs::remove_file(&rrd);
            let _ = std::fs::remove_file(&mcap);
        }
        progress.advance(1);
        progress.note(&format!(
                "rep {}/{}: pipeline {:.0}, bare {:.0}{} steps/s",
                rep + 1,
                args.repeat,
                pipeline[rep as usize],
                bare[rep as usize],
                recording.last().map_or(String::new(), |r| format!(", recording {r:.0}"))
            ));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let (pm, bm) = (median(&pipeline), median(&bare));
    let rm = (!recording.is_empty()).then(|| median(&recording));
    let rtm = (!recording_total.is_empty()).then(|| median(&recording_total));
    let fm = (!fixed_ms.is_empty()).then(|| median(&fixed_ms));
    let report = BenchReport {
        gait: p.plan.gait,
        duration_s: duration,
        repeat: args.repeat,
        steps,
        pipeline_steps_per_s: pm,
        bare_steps_per_s: bm,
        ratio: pm / bm,
        recording_steps_per_s: rm,
        recording_ratio: rm.map(|r| r / pm),
        recording_total_steps_per_s: rtm,
        recording_total_ratio: rtm.map(|r| r / pm),
        recording_fixed_ms: fm,
        replay_matches,
        pipeline_samples: pipeline,
        bare_samples: bare,
        recording_samples: recording,
        recording_total_samples: recording_total,
    };
    Ok(report)
}
