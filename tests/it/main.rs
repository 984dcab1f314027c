//! The one integration-test binary: behaviour across modules and of the real `driftsweep`
//! executable. Run with `cargo test --release` (episodes are slow unoptimised).

mod analysis;
mod cli;
mod cluster;
mod default_profile;
mod fuzz;
mod golden;
mod layers;
mod paper;
mod reliability;
mod report;
mod road_end;
mod run_dir;
mod scenario;
mod snapshot;
mod support;
mod sweep;
mod tracked;
mod validation;
