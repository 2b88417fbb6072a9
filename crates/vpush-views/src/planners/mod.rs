//! The baselines: one file each.

mod gmc;
mod random;
mod rse;

pub use gmc::Gmc;
pub use random::RandomPlanner;
pub use rse::Rse;
