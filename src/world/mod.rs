//! The world a run happens in, apart from the robot: where it is asked to go ([`command`]: a
//! velocity command or a timeline of them), the ground ([`terrain`]: flat, a slope, rough ground,
//! stairs, generated into the model at load), and what disturbs it ([`disturb`]: pushes on the
//! base, a payload, the ground's friction).

pub mod command;
pub mod disturb;
pub mod terrain;
