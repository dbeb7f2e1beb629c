//! What a person or a script reads beside the rows: the typed manifest,
//! the per-round file, the figures, the bits-against-the-bound table, and
//! the paper-vs-isac table printed at the end of a run.

pub mod manifest;
pub mod paper;
pub mod plot;
pub mod rate;
pub mod rounds;
pub mod summary;
