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

pub mod analysis;
pub mod commands;
pub mod config;
pub mod cpg;
pub mod error;
pub mod leg;
pub mod output;
pub mod pd;
pub mod record;
pub mod robot;
pub mod schedule;
pub mod sim;

pub use error::{Error, Result};
