//! Integration tests: the library on small experiments, and the binary end to
//! end. One module per concern; `util` holds what they share.

mod util;

mod autoencoder;
mod bad_input;
mod bound;
mod entropy_coded_links;
mod innovation;
mod layers;
mod lossy;
mod model;
mod noise;
mod nonlinear;
mod plant;
mod plot;
mod predict;
mod quantised;
mod resume;
mod rounds;
mod run;
mod schedule;
mod sensors;
mod shards;
mod shared_rows;
mod snapshots;
mod task;
mod training_curve;
