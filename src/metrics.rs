//! Per-episode metrics.
