//! What the learner does with an agent and transports: roll out episodes (one or N
//! environments at a time), train, evaluate, drive a robot, save and restore checkpoints,
//! run the classical baseline and write failure reports.

pub mod actions;
#[cfg(feature = "torch")]
pub mod actor;
#[cfg(feature = "torch")]
pub mod barn;
#[cfg(feature = "torch")]
pub mod baseline;
pub mod checkpoint;
pub mod drive;
#[cfg(feature = "torch")]
pub mod eval;
#[cfg(feature = "torch")]
pub mod failures;
#[cfg(feature = "torch")]
pub mod figures;
pub mod goals;
#[cfg(feature = "torch")]
pub mod gym;
pub mod lifecycle;
pub mod live_params;
#[cfg(feature = "torch")]
pub mod lockstep;
#[cfg(feature = "torch")]
pub mod oracle;
pub mod planner;
#[cfg(feature = "torch")]
pub mod replay;
#[cfg(feature = "torch")]
pub mod rollout;
pub mod speed_limit;
#[cfg(feature = "torch")]
pub mod train;
