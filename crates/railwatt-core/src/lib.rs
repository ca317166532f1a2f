//! railwatt-core: the model and the kernel of railwatt, in pure Rust.
//!
//! The pipeline runs one way (docs/architecture.md in the repository):
//! 1. parse: [`railml`] reads infrastructure files into [`network::Infrastructure`];
//!    [`scenario`] reads the scenario file, which adds what railML lacks;
//! 2. build: [`build`] makes them an indexed, SI-only model ([`build::Simulation`]);
//! 3. kernel: [`kernel`] steps the vehicles ([`running`], [`vehicle`], [`storage`]) and
//!    the DC supply network ([`supply`]) together, in named phases;
//! 4. record: [`record`] observes every step: columns, the energy audit, the summary,
//!    mapped back to ids once.

pub mod build;
pub mod error;
pub mod fmu;
pub mod inspect;
pub mod kernel;
pub mod network;
pub mod railml;
pub mod record;
pub mod running;
pub mod scenario;
pub mod storage;
pub mod supply;
#[cfg(test)]
mod test_random;
pub mod union_find;
pub mod vehicle;

pub use error::{Error, Location, Problem, Severity};
/// The TOML crate, whose values key-path overrides carry.
pub use toml;
