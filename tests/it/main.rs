//! The one integration-test binary: behaviour across modules and of the real `driftsweep`
//! executable. Run with `cargo test --release` (episodes are slow unoptimised).

mod analysis;
mod cli;
mod cluster;
mod golden;
mod paper;
mod snapshot;
mod support;
mod sweep;
mod validation;
