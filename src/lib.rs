//! quadcpg: a quadruped locomotion simulator driven by a central pattern generator of four
//! coupled Stuart–Landau oscillators.
//!
//! Data flows one way, once per control tick:
//!
//! ```text
//! gait preset / config ─► designer (k, ω) ─► CPG network (z, φ) ─► leg mapping (q*)
//!       ─► PD (τ) ─► MuJoCo step × substeps ─► observe (pose, contacts) ─► recorders
//! ```
//!
//! The pure stages ([`cpg`]) have no MuJoCo, file or viewer access; the simulation owner
//! and the recorders live at the edge.

pub mod angle;
pub mod control;
pub mod cpg;
pub mod error;
pub mod experiment;
pub mod gait;
pub mod plan;
pub mod record;
pub mod robot;
pub mod sim;
pub mod spec;
pub mod world;

pub use experiment::{bench, sweep, tune, BenchSpec, Progress, SweepSpec, TuneSpec};
pub use plan::{prepare, Prepared};
pub use sim::simulate;
pub use spec::RunSpec;

pub use error::{Error, Result};
pub use gait::Gait;
