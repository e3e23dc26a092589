//! The reference robot: the built-in Go1-class model (`models/quadruped.xml`), whose numbers
//! every other robot's are scaled from ([`super::Similarity`]): its contact thresholds and
//! durations, its divergence speed limit, its fall rule and its standing height. The gait rows
//! tuned on it are in [`crate::gait`].

/// Normal force above which a foot is in contact, N (4 % of one leg's share of the 12.7 kg
/// model's weight).
pub const CONTACT_ON_N: f64 = 5.0;
/// Normal force below which a foot is off the ground, N (0.8 % of one leg's share).
pub const CONTACT_OFF_N: f64 = 1.0;
/// Air phases shorter than this are bounces (the contacts on either side are one), s; × s^½ on a
/// robot s times its size (a dynamically similar bounce lasts that much longer), like the two
/// durations below.
pub const MIN_AIR_S: f64 = 0.05;
/// Contacts (after merging bounces) shorter than this are scuffs, not steps, s.
pub const MIN_CONTACT_S: f64 = 0.03;
/// A landing whose normal force takes longer than this to rise from the off threshold to the on
/// threshold is dated from where it passed the off threshold (a soft contact loads slowly: the
/// Go1's feet rest on the ground at 3–5 N for up to 0.17 s before they pass 5 N); a faster rise
/// is dated at the on threshold, as it always was (the two dates are then within this), s.
pub const SLOW_RISE_S: f64 = 0.005;
/// Divergence: a leg joint faster than this, rad/s.
pub const MAX_JOINT_SPEED: f64 = 200.0;
/// A fall: the trunk below this fraction of the stance height (any robot).
pub const FALL_HEIGHT_FRACTION: f64 = 0.5;
/// Nominal hip height in stance, m (the trot's).
pub const STANDING_HEIGHT_M: f64 = 0.26;
/// The stiff PD that holds the legs while the feet's sink into the ground is measured
/// ([`super::desc::foot_sink`]): kp N·m/rad and kd N·m·s/rad on this model (the trot's row), scaled
/// like any stiffness and damping elsewhere.
pub const FOOT_SINK_KP: f64 = 200.0;
pub const FOOT_SINK_KD: f64 = 3.0;
