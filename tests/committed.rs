//! The committed results and the documentation: every committed row is what
//! its config produces, the findings the docs report hold on the committed
//! rows, and every number the docs print is its row's, manifest's or log's.

mod util;

mod autoencoder_findings;
mod channel_findings;
mod coded_findings;
mod docs;
mod findings;
mod innovation_findings;
mod performance_claims;
mod regression;
