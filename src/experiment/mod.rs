//! The experiment machinery: a config becomes a validated experiment, its
//! sweep becomes points and a plan, the plan's compressors are fitted, its
//! points evaluated (and budgets searched), and the rows journalled so an
//! interrupted or sharded sweep resumes and merges into the same file.

pub mod bound;
pub mod evaluate;
pub mod fit;
pub mod innovation;
pub mod journal;
pub mod memory;
pub mod plan;
pub mod provenance;
pub mod row;
pub mod schedule;
pub mod search;
pub mod shared_rows;
pub mod training_curve;
