//! The experiment machinery: a config becomes a validated experiment, its
//! sweep becomes points and a plan, the plan's compressors are fitted, its
//! points evaluated (and budgets searched), and the rows journalled so an
//! interrupted or sharded sweep resumes and merges into the same file.

pub mod config;
pub mod evaluate;
pub mod fit;
pub mod interrupt;
pub mod journal;
pub mod memory;
pub mod merge;
pub mod plan;
pub mod runner;
pub mod schedule;
pub mod search;
pub mod sweep;
pub mod training_curve;
