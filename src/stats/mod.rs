//! Statistics (engine.md §6): [`intervals`] (Wilson, Clopper–Pearson, quantile bounds, sample
//! sizes), [`cells`] (the statistics of one cell from its episode summaries) and
//! [`tests_and_searches`] (SPRT, the limit bisection, Fisher + Holm, Halton points).

mod cells;
mod intervals;
mod tests_and_searches;

pub use cells::{cell_stats, CellStats, EpisodeSummary, Rate};
pub use intervals::{
    clopper_pearson, clopper_pearson_lower, clopper_pearson_upper, normal_quantile, quantile_with_bounds, wilson,
    zero_failure_sample_size, Interval, QuantileEstimate,
};
pub use tests_and_searches::{
    bisect_limit, fisher_exact, halton, holm, holm_holding, BisectionStep, LimitSearch, Sprt, SprtDecision,
};
