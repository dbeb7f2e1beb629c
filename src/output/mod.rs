//! What a person or a script reads: the CSV rows and the typed manifest,
//! written atomically; the progress bars and log lines; the figures; and the
//! paper-vs-isac table printed at the end of a run.

pub mod manifest;
pub mod paper;
pub mod plot;
pub mod rate;
pub mod rounds;
pub mod summary;
