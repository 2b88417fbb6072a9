//! The baselines, and the clairvoyant oracle that bounds them: one file each.

mod gmc;
mod oracle;
mod random;
mod rse;

pub use gmc::Gmc;
pub use oracle::Oracle;
pub use random::RandomPlanner;
pub use rse::Rse;
