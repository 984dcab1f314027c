//! driftsweep: Monte-Carlo stability sweeps of local Frenet trajectory planning without absolute
//! localization (Zhu et al. 2023, arXiv 2309.03051).
//!
//! Layers (a module may use only the layers below it): `geometry`, `poly` → `road` → `scene`,
//! `sensors` → `profile`, `planner` → `episode` → `metrics`. See ARCHITECTURE.md.

pub mod bench;
pub mod calendar;
pub mod comparison;
pub mod drawing;
pub mod episode;
pub mod error;
pub mod failure;
pub mod geometry;
pub mod input_text;
pub mod limits;
pub mod metrics;
pub mod planner;
pub mod poly;
pub mod profile;
pub mod render;
pub mod report;
pub mod results;
pub mod road;
pub mod run_settings;
pub mod scenario;
pub mod scene;
pub mod sensors;
pub mod stats;
pub mod sweep;
pub mod trend;
pub mod validation;
pub mod vehicle;
