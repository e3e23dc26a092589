//! `quadcpg robot`: what quadcpg bound in a model, before any run: the legs, their joints and
//! signs, segment lengths, feet, torque limits, mass, the size-derived thresholds, the floor, and
//! any actuator it converted.

use clap::Args;
use mujoco_rs::prelude::*;
use serde::Serialize;

use quadcpg::error::{Error, Result};
use quadcpg::plan;
use quadcpg::robot::{RobotDesc, LEGS};
use quadcpg::spec::RunSpec;

#[derive(Args, Debug, Clone)]
pub struct RobotArgs {
    #[command(flatten)]
    pub models: super::ModelFlags,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One bound leg.
#[derive(Serialize)]
pub struct LegReport {
    pub leg: &'static str,
    /// Abduction, hip, knee.
    pub joints: [String; 3],
    /// +1 / −1 per joint: the model's axis along or against the convention's.
    pub signs: [f64; 3],
    /// The model's angle at the controller's zero per joint, rad (the mapping's `offsets`).
    pub offsets: [f64; 3],
    /// m
    pub thigh_m: f64,
    /// m
    pub calf_m: f64,
    pub foot: String,
    /// m
    pub foot_radius_m: f64,
    /// N·m, per joint (min, max) in the model's own direction.
    pub torque_limits: [[f64; 2]; 3],
}

#[derive(Serialize)]
pub struct RobotReport {
    pub model: String,
    pub base: String,
    pub description: RobotDesc,
    pub legs: Vec<LegReport>,
    /// Notes from loading (floor added, actuators converted).
    pub notes: Vec<String>,
}

pub fn execute(args: &RobotArgs) -> Result<()> {
    let spec = args.models.apply(RunSpec { duration: Some(1.0), ..RunSpec::default() });
    let p = plan::prepare(&spec)?;
    let (m, r) = (&p.model, &p.robot);
    let name = |t: MjtObjBase, id: usize| m.id_to_name(t, id).unwrap_or("?").to_string();
    let legs = (0..4)
        .map(|l| {
            let model_range = |i: usize| {
                let [lo, hi] = r.torque_range[i];
                if r.sign[i] < 0.0 { [-hi, -lo] } else { [lo, hi] }
            };
            LegReport {
                leg: LEGS[l],
                joints: std::array::from_fn(|k| r.joint_names[3 * l + k].clone()),
                signs: std::array::from_fn(|k| r.sign[3 * l + k]),
                offsets: std::array::from_fn(|k| r.offset[3 * l + k]),
                thigh_m: r.leg[l].thigh,
                calf_m: r.leg[l].calf,
                foot: name(MjtObjBase::mjOBJ_GEOM, r.foot_geom[l]),
                foot_radius_m: r.foot_radius[l],
                torque_limits: std::array::from_fn(|k| model_range(3 * l + k)),
            }
        })
        .collect();
    let report = RobotReport {
        model: p.meta.model_path.clone(),
        base: name(MjtObjBase::mjOBJ_BODY, r.base_body),
        description: p.plan.robot.clone(),
        legs,
        notes: p.notes.clone(),
    };
    if args.json {
        out!("{}", serde_json::to_string_pretty(&report).map_err(|e| Error::runtime(e.to_string()))?);
        return Ok(());
    }
    let d = &report.description;
    out!("model     {}", report.model);
    out!("base      {} ({}, {:.2} kg, legs {:.3} m thigh + calf)", report.base, d.name, d.mass_kg, d.leg_length_m);
    match d.similarity {
        None => out!("presets   the built-in model's own rows"),
        Some(s) => out!(
            "presets   the built-in rows scaled by dynamic similarity: length × {:.3}, mass × {:.3}; the walks' stiffness × {:.2} / {:.2} / {:.2}, the trot's × {:.2} / {:.2} / {:.2}; feet sink {:.1} mm standing (step height + {:.1} mm)",
            s.length,
            s.mass,
            d.walk_stiffness[0],
            d.walk_stiffness[1],
            d.walk_stiffness[2],
            d.trot_stiffness[0],
            d.trot_stiffness[1],
            d.trot_stiffness[2],
            1e3 * d.foot_sink_m,
            1e3 * d.step_height_extra_m
        ),
    }
    out!(
        "analysis  contact on > {:.2} N, off < {:.2} N; bounces under {:.0} ms, scuffs under {:.0} ms, slow landings over {:.1} ms; fall below {:.0} % of the stance height; divergence above {:.0} rad/s",
        d.contact_on_n,
        d.contact_off_n,
        1e3 * d.min_air_s,
        1e3 * d.min_contact_s,
        1e3 * d.slow_rise_s,
        100.0 * d.fall_height_fraction,
        d.max_joint_speed
    );
    for l in &report.legs {
        let lim = |k: usize| format!("{:+.1}..{:+.1}", l.torque_limits[k][0], l.torque_limits[k][1]);
        let off = if l.offsets.iter().any(|&o| o != 0.0) { format!("; zero offsets {:+.3} / {:+.3} / {:+.3} rad", l.offsets[0], l.offsets[1], l.offsets[2]) } else { String::new() };
        out!(
            "{}        {} ({:+}) / {} ({:+}) / {} ({:+}); thigh {:.3} m, calf {:.3} m; foot {} (r {:.3} m); torque N·m {} / {} / {}{off}",
            l.leg, l.joints[0], l.signs[0], l.joints[1], l.signs[1], l.joints[2], l.signs[2], l.thigh_m, l.calf_m, l.foot, l.foot_radius_m, lim(0), lim(1), lim(2)
        );
    }
    for n in &report.notes {
        out!("note      {n}");
    }
    Ok(())
}
