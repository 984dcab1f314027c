//! The adaptive stability-limit search of `driftsweep limit` (issue 9): bisection
//! ([`crate::stats::bisect_limit`]) whose decisions come from Wald's SPRT of p_max/2 against
//! 2·p_max on batches of episodes, run by the sweep runner with its seeding. The settings are
//! range-checked once ([`LimitSettings::check`]); files come through the caller's [`Resolver`],
//! progress lines through a callback, and the report is a value the caller writes.

use crate::error::{Classify, ErrorClass};
use crate::stats::{bisect_limit, LimitSearch, Sprt, SprtDecision};
use crate::sweep::{run_units, AxisKind, AxisSpec, AxisValues, Resolver, Sweep, SweepError, SweepSpec};
use serde_json::json;

/// Most bisection steps.
const MAX_STEPS: usize = 40;

/// What the search runs: one scene, one axis bracketed by [lo, hi], the others fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitSettings {
    /// The axis to search along (an [`AxisKind`] name).
    pub axis: String,
    /// The bracket [lo, hi] in the axis unit (failure rate assumed to grow with the value).
    pub lo: f64,
    pub hi: f64,
    pub p_max: f64,
    /// Error rates of each sequential decision.
    pub alpha: f64,
    /// Stop when the bracket is this narrow [axis unit].
    pub tolerance: f64,
    /// Episodes per batch of the sequential test.
    pub batch: u64,
    /// Most episodes per tested value.
    pub max_episodes: u64,
    /// Fixed values of the other axes as given (`AXIS=VALUE`).
    pub fixed: Vec<String>,
    /// The profile as given (a preset name or a file).
    pub profile: String,
    pub estimator: String,
    pub seed: u64,
}

/// A bad setting (named by its command-line flag, with the accepted range) or a point sweep
/// that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitError {
    #[error("--{flag}: {problem}")]
    Setting { flag: String, problem: String },
    #[error("--lo must be below --hi, got [{lo}, {hi}]")]
    Bracket { lo: f64, hi: f64 },
    /// The point sweep is invalid (the scene, the profile, a fixed axis or the estimator).
    #[error("{0}")]
    Point(SweepError),
    /// The point sweep built in code cannot be written as sweep text.
    #[error("{0}")]
    Text(SweepError),
}

impl Classify for LimitError {
    fn class(&self) -> ErrorClass {
        match self {
            LimitError::Text(_) => ErrorClass::Runtime,
            _ => ErrorClass::BadInput,
        }
    }
}

fn setting(flag: &str, problem: String) -> LimitError {
    LimitError::Setting {
        flag: flag.to_string(),
        problem,
    }
}

impl LimitSettings {
    /// Every setting range-checked before any work, naming the flag and its range.
    pub fn check(&self) -> Result<(), LimitError> {
        if !AxisKind::ALL.into_iter().any(|a| a.name() == self.axis) {
            return Err(setting(
                "axis",
                format!(
                    "unknown `{}`; accepted: {}",
                    self.axis,
                    AxisKind::ALL.map(|a| a.name()).join(", ")
                ),
            ));
        }
        for (flag, x, hi) in [("p-max", self.p_max, 0.5), ("alpha", self.alpha, 0.5)] {
            if !(x.is_finite() && x > 0.0 && x < hi) {
                return Err(setting(flag, format!("must be a number in (0, {hi}), got {x}")));
            }
        }
        for (flag, x) in [("lo", self.lo), ("hi", self.hi)] {
            let (lo, hi) = (-50.0, 50.0);
            if !(x.is_finite() && (lo..=hi).contains(&x)) {
                return Err(setting(
                    flag,
                    format!("must be a finite number in [{lo}, {hi}] (the axis unit), got {x}"),
                ));
            }
        }
        if self.lo >= self.hi {
            return Err(LimitError::Bracket {
                lo: self.lo,
                hi: self.hi,
            });
        }
        let width = self.hi - self.lo;
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance <= width) {
            return Err(setting(
                "tolerance",
                format!("must be in (0, hi - lo] = (0, {width}], got {}", self.tolerance),
            ));
        }
        for (flag, x, lo, hi) in [
            ("batch", self.batch, 1, 100_000),
            ("max-episodes", self.max_episodes, 1, 1_000_000),
        ] {
            if !(lo..=hi).contains(&x) {
                return Err(setting(flag, format!("must be an integer in [{lo}, {hi}], got {x}")));
            }
        }
        Ok(())
    }

    /// The fixed axes (`AXIS=VALUE`) as one-value axes.
    pub fn fixed_axes(&self) -> Result<Vec<AxisSpec>, LimitError> {
        let mut fixed = Vec::new();
        for f in &self.fixed {
            let (k, v) = f
                .split_once('=')
                .ok_or_else(|| setting("fixed", format!("expected AXIS=VALUE, got `{f}`")))?;
            let v: f64 = v
                .parse()
                .map_err(|_| setting(&format!("fixed {k}"), format!("`{v}` is not a number")))?;
            fixed.push(AxisSpec {
                key: k.to_string(),
                values: AxisValues::List(vec![v]),
            });
        }
        Ok(fixed)
    }

    /// The sweep of one decision: `max_episodes` replicates at `axis = v` in `scene`, with
    /// `profile` (a preset name or a file the resolver reads).
    fn point(&self, scene: &str, profile: &str, fixed: &[AxisSpec], v: f64) -> SweepSpec {
        let mut axes = vec![AxisSpec {
            key: self.axis.clone(),
            values: AxisValues::List(vec![v]),
        }];
        axes.extend(fixed.iter().cloned());
        SweepSpec {
            name: "limit".to_string(),
            scenes: vec![scene.to_string()],
            profile: Some(profile.to_string()),
            estimator: Some(self.estimator.clone()),
            replicates: self.max_episodes,
            master_seed: Some(self.seed),
            axes,
            ..SweepSpec::default()
        }
    }
}

/// Runs the search on `scene` (a file the resolver reads) with `profile` (a preset or a file the
/// resolver reads): one progress line per decision. The first invalid point ends it with an error.
pub fn search_limit(
    s: &LimitSettings,
    scene: &str,
    profile: &str,
    pool: &rayon::ThreadPool,
    resolver: &dyn Resolver,
    progress: &mut dyn FnMut(&str),
) -> Result<LimitSearch, LimitError> {
    let fixed = s.fixed_axes()?;
    let mut failure: Option<LimitError> = None;
    let mut decide = |v: f64| -> (Option<SprtDecision>, u64) {
        let sweep = match point_sweep(&s.point(scene, profile, &fixed, v), resolver) {
            Ok(sweep) => sweep,
            Err(e) => {
                failure.get_or_insert(e);
                return (None, 0);
            }
        };
        let mut sprt = Sprt::new(s.p_max / 2.0, 2.0 * s.p_max, s.alpha, s.alpha);
        let mut next = 0;
        while sprt.decision().is_none() && next < s.max_episodes {
            let units: Vec<u64> = (next..(next + s.batch).min(s.max_episodes)).collect();
            next += units.len() as u64;
            for r in run_units(&sweep, &units, pool) {
                sprt.update(r.failure);
            }
        }
        progress(&format!(
            "  {} = {v:.5}: {:?} after {} episodes ({} failures)",
            s.axis,
            sprt.decision(),
            sprt.n,
            sprt.failures
        ));
        (sprt.decision(), sprt.n)
    };
    let search = bisect_limit(s.lo, s.hi, s.tolerance, MAX_STEPS, &mut decide);
    match failure {
        Some(e) => Err(e),
        None => Ok(search),
    }
}

fn point_sweep(point: &SweepSpec, resolver: &dyn Resolver) -> Result<Sweep, LimitError> {
    let text = point.to_toml().map_err(LimitError::Text)?;
    Sweep::from_toml(&text, "limit", resolver).map_err(LimitError::Point)
}

/// `limit.json` as a value.
pub fn limit_report(s: &LimitSettings, scene_name: &str, search: &LimitSearch) -> serde_json::Value {
    let steps: Vec<serde_json::Value> = search
        .steps
        .iter()
        .map(|st| json!({"value": st.value, "decision": st.decision.map(|d| format!("{d:?}").to_lowercase()), "episodes": st.episodes}))
        .collect();
    json!({
        "scene": scene_name, "axis": s.axis, "p_max": s.p_max, "alpha": s.alpha, "fixed": s.fixed,
        "profile": s.profile, "bracket": [search.lo, search.hi], "decisions": steps, "episodes": search.episodes,
        "method": "bisection; each decision is Wald's SPRT of p_max/2 against 2 p_max on batches of episodes",
    })
}

/// The closing line: the bracket found, decisions and episodes, and where the report is.
pub fn limit_summary(s: &LimitSettings, scene_name: &str, search: &LimitSearch, json_path: &str) -> String {
    format!(
        "{scene_name}: the {} limit (failure rate crossing {}) lies in [{:.5}, {:.5}] after {} decisions and {} episodes. Wrote {json_path}.",
        s.axis,
        s.p_max,
        search.lo,
        search.hi,
        search.steps.len(),
        search.episodes,
    )
}
