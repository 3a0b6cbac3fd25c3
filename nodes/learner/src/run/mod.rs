//! What the learner does with an agent and transports: roll out episodes (one or N
//! environments at a time), train, evaluate, drive a robot, save and restore checkpoints,
//! run the classical baseline and write failure reports.

pub mod actor;
pub mod barn;
pub mod baseline;
pub mod checkpoint;
pub mod drive;
pub mod eval;
pub mod failures;
pub mod figures;
pub mod gym;
pub mod lockstep;
pub mod oracle;
pub mod planner;
pub mod replay;
pub mod rollout;
pub mod train;
