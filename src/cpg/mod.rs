//! The CPG core: four Stuart–Landau oscillators, one per leg (paper order 1 = LF, 2 = RF,
//! 3 = LH, 4 = RH), equations (1), (10)–(13) in [`network`]; the paper's phase reduction
//! (19)–(28), Jacobian (43) and equilibria in [`reduced`]; the full model's locked states and
//! margins (docs/paper.md §4) in [`full`]; the designer (44)–(49) and its amplitude-exact
//! extension in [`design`], for the gaits of [`crate::gait`]. Pure functions and `Copy` structs,
//! no I/O.

pub mod design;
pub mod full;
pub mod integrate;
pub mod network;
pub mod reduced;
pub mod request;
pub mod rng;

pub use design::{design, other_locks, Design, DesignSpec, Method, OtherLock, DEFAULT_KMAX, DEFAULT_MU};
pub use network::{phase_error, wrap, Edge, Graph, Network, Params, C64, LEGS, MAX_EDGES};
pub use reduced::{Equilibrium, Stability};
pub use request::{DesignReport, DesignRequest};
pub use rng::SplitMix64;
