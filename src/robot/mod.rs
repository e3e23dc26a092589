//! The robot, apart from the gait: [`bind`] resolves an MJCF quadruped's parts by name once
//! ([`Robot`], what the step loop indexes); [`desc`] says how big and heavy it is
//! ([`RobotDesc`]: leg length, mass, standing height) and derives from that everything that
//! depends on size or weight: the gait presets (tuned rows for the built-in model, dynamic
//! similarity for any other), contact thresholds, the fall rule and the divergence speed limit.

pub mod bind;
pub mod discover;
pub mod desc;
pub mod model;
pub mod reference;

pub use bind::{LegNames, Robot, RobotMap, JOINTS, LEGS};
pub use desc::{RobotDesc, Similarity};
