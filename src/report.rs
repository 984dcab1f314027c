//! Pictures and report text of a results folder (engine.md §7): heatmaps of the failure rates,
//! terminal-ball radius and max ‖ε‖ over every pair of swept axes (plotters, PNG and SVG, with
//! the bundled DejaVu Sans so that no system font is needed), stability limits along each axis,
//! and `report.md`.

use crate::results::run_dir::TableData;
use crate::sweep::{AxisKind, Sweep};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font once (plotters draws all text with it).
pub fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .map_err(|_| "the bundled font is invalid".to_string())?;
        plotters::style::register_font(FONT, FontStyle::Bold, FONT_BYTES)
            .map_err(|_| "the bundled font is invalid".to_string())
    })
    .clone()
}

/// A quantity drawn as a heatmap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric {
    /// File-name stem and cells.csv column.
    pub key: &'static str,
    pub column: &'static str,
    pub title: &'static str,
    /// Rates are drawn on [0, 1]; other quantities on [0, max].
    pub is_rate: bool,
}

pub const METRICS: [Metric; 6] = [
    Metric {
        key: "failure_rate",
        column: "failure_rate",
        title: "failure rate (collision, off road or no feasible path)",
        is_rate: true,
    },
    Metric {
        key: "collision_rate",
        column: "collision_rate",
        title: "collision rate",
        is_rate: true,
    },
    Metric {
        key: "off_road_rate",
        column: "off_road_rate",
        title: "off-road rate",
        is_rate: true,
    },
    Metric {
        key: "planner_starved_rate",
        column: "planner_starved_rate",
        title: "planner-starved rate (no feasible path)",
        is_rate: true,
    },
    Metric {
        key: "terminal_radius_p95",
        column: "terminal_radius_p95",
        title: "terminal-ball radius, p95 [m]",
        is_rate: false,
    },
    Metric {
        key: "eps_norm_max",
        column: "eps_norm_max_max",
        title: "max ‖ε‖ [m, ℓ = 1 m/rad]",
        is_rate: false,
    },
];

/// Human label of an axis, with units (yaw rates in rad/s and deg/s).
pub fn axis_title(kind: AxisKind) -> String {
    match kind {
        AxisKind::SpeedOffset => "speed offset μ_v [m/s]".into(),
        AxisKind::SpeedSigma => "speed noise σ_v [m/s]".into(),
        AxisKind::YawRateOffset => "yaw-rate offset μ_ω [rad/s] (deg/s)".into(),
        AxisKind::YawRateSigma => "yaw-rate noise σ_ω [rad/s] (deg/s)".into(),
        AxisKind::SpeedDriftQ => "speed bias drift q [m/s/√s]".into(),
        AxisKind::YawRateDriftQ => "yaw-rate bias drift q [rad/s/√s] (deg/s/√s)".into(),
        AxisKind::SpeedScaleError => "speed scale error [1]".into(),
        AxisKind::YawRateScaleError => "yaw-rate scale error [1]".into(),
    }
}

/// Tick label of an axis value.
pub fn value_label(kind: AxisKind, v: f64) -> String {
    let short = |x: f64| {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s == "-0" {
            "0".to_string()
        } else {
            s
        }
    };
    if kind.is_yaw_rate() {
        format!("{} ({:.2})", short(v), v.to_degrees())
    } else {
        short(v)
    }
}

/// The cell index of scene `scene` with axis value indices `idx` (mixed radix, last axis fastest).
pub fn cell_index(sweep: &Sweep, scene: usize, idx: &[usize]) -> usize {
    sweep
        .axes
        .iter()
        .zip(idx)
        .fold(scene, |c, (a, &i)| c * a.values.len() + i)
}

/// Axis pairs drawn as heatmaps: every pair of axes with at least two values each.
pub fn axis_pairs(sweep: &Sweep) -> Vec<(usize, usize)> {
    let swept: Vec<usize> = (0..sweep.axes.len())
        .filter(|&i| sweep.axes[i].values.len() >= 2)
        .collect();
    let mut pairs = Vec::new();
    for (a, &i) in swept.iter().enumerate() {
        for &j in &swept[a + 1..] {
            pairs.push((i, j));
        }
    }
    pairs
}

struct Grid {
    /// values[scene][x][y] (NaN where missing).
    values: Vec<Vec<Vec<f64>>>,
    failure: Vec<Vec<Vec<f64>>>,
    n: Vec<Vec<Vec<f64>>>,
}

fn grid(sweep: &Sweep, cells: &TableData, x: usize, y: usize, column: &str) -> Grid {
    let (nx, ny) = (sweep.axes[x].values.len(), sweep.axes[y].values.len());
    let mut g = Grid {
        values: Vec::new(),
        failure: Vec::new(),
        n: Vec::new(),
    };
    for s in 0..sweep.scenes.len() {
        let mut vals = vec![vec![f64::NAN; ny]; nx];
        let mut fail = vec![vec![f64::NAN; ny]; nx];
        let mut ns = vec![vec![f64::NAN; ny]; nx];
        for i in 0..nx {
            for j in 0..ny {
                let mut idx = vec![0usize; sweep.axes.len()];
                idx[x] = i;
                idx[y] = j;
                let c = cell_index(sweep, s, &idx);
                if c < cells.rows.len() {
                    vals[i][j] = cells.f64(c, column);
                    fail[i][j] = cells.f64(c, "failure_rate");
                    ns[i][j] = cells.f64(c, "n");
                }
            }
        }
        g.values.push(vals);
        g.failure.push(fail);
        g.n.push(ns);
    }
    g
}

fn colour(v: f64, max: f64) -> RGBColor {
    if !v.is_finite() {
        return RGBColor(220, 220, 220);
    }
    ViridisRGB.get_color_normalized(v as f32, 0.0, max.max(1e-12) as f32)
}

fn text_colour(v: f64, max: f64) -> RGBColor {
    if v.is_finite() && v / max.max(1e-12) < 0.6 {
        WHITE
    } else {
        BLACK
    }
}

type DrawResult<T> = Result<T, String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("drawing: {e:?}")
}

#[allow(clippy::too_many_arguments)]
fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    sweep: &Sweep,
    x: usize,
    y: usize,
    metric: &Metric,
    g: &Grid,
    fixed: &str,
) -> DrawResult<()> {
    root.fill(&WHITE).map_err(err)?;
    let (ax, ay) = (&sweep.axes[x], &sweep.axes[y]);
    let (nx, ny) = (ax.values.len(), ay.values.len());
    let max = if metric.is_rate {
        1.0
    } else {
        g.values
            .iter()
            .flatten()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
            .max(1e-9)
    };
    let title = format!(
        "{}: {} — red: failure rate = {} (the stability limit)",
        sweep.name, metric.title, sweep.stats.p_max
    );
    let root = root.titled(&title, (FONT, 22)).map_err(err)?;
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w.saturating_sub(120));
    let subtitle = main.titled(fixed, (FONT, 14)).map_err(err)?;
    let panels = subtitle.split_evenly((1, sweep.scenes.len()));
    let cell_font = if nx.max(ny) > 8 { 11 } else { 14 };
    for (s, panel) in panels.iter().enumerate() {
        let mut chart = ChartBuilder::on(panel)
            .caption(&sweep.scenes[s].scene.name, (FONT, 18))
            .margin(12)
            .x_label_area_size(58)
            .y_label_area_size(if ay.kind.is_yaw_rate() { 96 } else { 64 })
            // A segmented range 0..n has n + 1 segments; 0..n-1 gives one per value (n >= 2 here).
            .build_cartesian_2d((0..nx - 1).into_segmented(), (0..ny - 1).into_segmented())
            .map_err(err)?;
        let xk = ax.kind;
        let yk = ay.kind;
        let xv = ax.values.clone();
        let yv = ay.values.clone();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(axis_title(xk))
            .y_desc(axis_title(yk))
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) if *i < xv.len() => value_label(xk, xv[*i]),
                _ => String::new(),
            })
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(j) if *j < yv.len() => value_label(yk, yv[*j]),
                _ => String::new(),
            })
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 14))
            .draw()
            .map_err(err)?;
        let vals = &g.values[s];
        chart
            .draw_series((0..nx).flat_map(|i| (0..ny).map(move |j| (i, j))).map(|(i, j)| {
                Rectangle::new(
                    [
                        (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                        (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                    ],
                    colour(vals[i][j], max).filled(),
                )
            }))
            .map_err(err)?;
        for (i, column) in vals.iter().enumerate() {
            for (j, &v) in column.iter().enumerate() {
                let label = if !v.is_finite() {
                    "–".to_string()
                } else if metric.is_rate {
                    format!("{v:.2}")
                } else {
                    format!("{v:.3}")
                };
                let ink = text_colour(v, max);
                let style = TextStyle::from((FONT, cell_font).into_font())
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                let small = TextStyle::from((FONT, cell_font - 3).into_font())
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                let at = (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j));
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at(at)
                            + Text::new(label, (0, -cell_font / 2), style)
                            + Text::new(format!("n={}", g.n[s][i][j]), (0, cell_font / 2 + 2), small),
                    ))
                    .map_err(err)?;
            }
        }
        // The p_max contour: cell edges between failure rates <= p_max and > p_max.
        let fail = &g.failure[s];
        let p = sweep.stats.p_max;
        let above = |i: usize, j: usize| fail[i][j].is_finite() && fail[i][j] > p;
        let mut edges: Vec<[(SegmentValue<usize>, SegmentValue<usize>); 2]> = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                if i + 1 < nx && above(i, j) != above(i + 1, j) {
                    edges.push([
                        (SegmentValue::Exact(i + 1), SegmentValue::Exact(j)),
                        (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                    ]);
                }
                if j + 1 < ny && above(i, j) != above(i, j + 1) {
                    edges.push([
                        (SegmentValue::Exact(i), SegmentValue::Exact(j + 1)),
                        (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                    ]);
                }
            }
        }
        chart
            .draw_series(
                edges
                    .into_iter()
                    .map(|e| PathElement::new(e.to_vec(), RED.stroke_width(4))),
            )
            .map_err(err)?;
    }
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(80)
        .margin_bottom(80)
        .margin_right(10)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, 0.0..max)
        .map_err(err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| {
            if metric.is_rate {
                format!("{v:.1}")
            } else {
                format!("{v:.3}")
            }
        })
        .label_style((FONT, 12))
        .draw()
        .map_err(err)?;
    let steps = 100;
    cb.draw_series((0..steps).map(|k| {
        let (a, b) = (max * k as f64 / steps as f64, max * (k + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], colour((a + b) / 2.0, max).filled())
    }))
    .map_err(err)?;
    if metric.is_rate {
        cb.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, sweep.stats.p_max), (1.0, sweep.stats.p_max)],
            RED.stroke_width(3),
        )))
        .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Draws every heatmap of a results folder into `dir/heatmaps/` (PNG and SVG). Other axes are
/// held at their first value (stated in each picture). Returns the PNG paths.
pub fn heatmaps(dir: &Path, sweep: &Sweep, cells: &TableData) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    let out = dir.join("heatmaps");
    std::fs::create_dir_all(&out).map_err(|e| format!("creating {}: {e}", out.display()))?;
    let mut written = Vec::new();
    for (x, y) in axis_pairs(sweep) {
        let others: Vec<String> = (0..sweep.axes.len())
            .filter(|&k| k != x && k != y)
            .map(|k| {
                format!(
                    "{} = {}",
                    sweep.axes[k].kind.name(),
                    value_label(sweep.axes[k].kind, sweep.axes[k].values[0])
                )
            })
            .collect();
        let fixed = format!(
            "{} replicates per cell; profile {}, estimator {}{}",
            sweep.replicates,
            sweep.profile.name,
            sweep.estimator.name(),
            if others.is_empty() {
                String::new()
            } else {
                format!("; {}", others.join(", "))
            }
        );
        for metric in &METRICS {
            let g = grid(sweep, cells, x, y, metric.column);
            let stem = format!(
                "{}__{}__vs__{}",
                metric.key,
                sweep.axes[y].kind.name(),
                sweep.axes[x].kind.name()
            );
            let size = (560 * sweep.scenes.len() as u32 + 120, 600);
            let png = out.join(format!("{stem}.png"));
            draw_heatmap(
                BitMapBackend::new(&png, size).into_drawing_area(),
                sweep,
                x,
                y,
                metric,
                &g,
                &fixed,
            )?;
            let svg = out.join(format!("{stem}.svg"));
            draw_heatmap(
                SVGBackend::new(&svg, size).into_drawing_area(),
                sweep,
                x,
                y,
                metric,
                &g,
                &fixed,
            )?;
            written.push(png);
        }
    }
    Ok(written)
}

/// The stability limit along one axis (others at their first values), by interpolation on the
/// grid: the smallest |value| at which the failure rate exceeds p_max.
#[derive(Debug, Clone, PartialEq)]
pub struct GridLimit {
    pub scene: String,
    pub axis: AxisKind,
    /// The other axes' (fixed) values.
    pub fixed: Vec<(AxisKind, f64)>,
    /// Interpolated crossing of the failure rate; None if the rate never exceeds p_max on the
    /// grid (then the limit is beyond `grid_max_abs`).
    pub limit: Option<f64>,
    /// Crossings of the Clopper–Pearson upper and lower bounds: the limit's uncertainty.
    pub limit_conservative: Option<f64>,
    pub limit_optimistic: Option<f64>,
    /// Already above p_max at the smallest |value| of the grid.
    pub below_grid: bool,
    pub grid_max_abs: f64,
}

fn crossing(points: &[(f64, f64)], p: f64) -> (Option<f64>, bool) {
    // points: (|value|, rate) sorted by |value|.
    match points.iter().position(|&(_, r)| r > p) {
        None => (None, false),
        Some(0) => (Some(points[0].0), true),
        Some(k) => {
            let (x0, r0) = points[k - 1];
            let (x1, r1) = points[k];
            let t = if r1 > r0 { (p - r0) / (r1 - r0) } else { 1.0 };
            (Some(x0 + t.clamp(0.0, 1.0) * (x1 - x0)), false)
        }
    }
}

/// Stability limits along every axis with at least two values, per scene.
pub fn grid_limits(sweep: &Sweep, cells: &TableData) -> Vec<GridLimit> {
    let mut out = Vec::new();
    for (a, axis) in sweep.axes.iter().enumerate() {
        if axis.values.len() < 2 {
            continue;
        }
        let mut order: Vec<usize> = (0..axis.values.len()).collect();
        order.sort_by(|&i, &j| axis.values[i].abs().total_cmp(&axis.values[j].abs()));
        for s in 0..sweep.scenes.len() {
            let pts = |col: &str| -> Vec<(f64, f64)> {
                order
                    .iter()
                    .map(|&i| {
                        let mut idx = vec![0usize; sweep.axes.len()];
                        idx[a] = i;
                        (axis.values[i].abs(), cells.f64(cell_index(sweep, s, &idx), col))
                    })
                    .collect()
            };
            let p = sweep.stats.p_max;
            let (limit, below_grid) = crossing(&pts("failure_rate"), p);
            let (conservative, _) = crossing(&pts("failure_cp_hi"), p);
            let (optimistic, _) = crossing(&pts("failure_cp_lo"), p);
            out.push(GridLimit {
                scene: sweep.scenes[s].scene.name.clone(),
                axis: axis.kind,
                fixed: sweep
                    .axes
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k != a)
                    .map(|(_, o)| (o.kind, o.values[0]))
                    .collect(),
                limit,
                limit_conservative: conservative,
                limit_optimistic: optimistic,
                below_grid,
                grid_max_abs: axis.values.iter().map(|v| v.abs()).fold(0.0, f64::max),
            });
        }
    }
    out
}

/// `limits.json` content.
pub fn limits_json(sweep: &Sweep, limits: &[GridLimit]) -> serde_json::Value {
    let opt = |v: Option<f64>| v.map_or(serde_json::Value::Null, |x| serde_json::json!(x));
    serde_json::json!({
        "p_max": sweep.stats.p_max,
        "confidence": 1.0 - sweep.stats.alpha,
        "method": "grid interpolation of the failure rate along one axis, other axes at their first value; uncertainty from the Clopper-Pearson bounds",
        "limits": limits.iter().map(|l| serde_json::json!({
            "scene": l.scene,
            "axis": l.axis.name(),
            "unit": l.axis.unit(),
            "fixed": l.fixed.iter().map(|(k, v)| serde_json::json!({"axis": k.name(), "value": v})).collect::<Vec<_>>(),
            "limit_abs": opt(l.limit),
            "limit_abs_degps": if l.axis.is_yaw_rate() { opt(l.limit.map(f64::to_degrees)) } else { serde_json::Value::Null },
            "limit_abs_conservative": opt(l.limit_conservative),
            "limit_abs_optimistic": opt(l.limit_optimistic),
            "below_grid": l.below_grid,
            "beyond_grid": l.limit.is_none(),
            "grid_max_abs": l.grid_max_abs,
        })).collect::<Vec<_>>(),
    })
}

fn fmt_limit(l: &GridLimit) -> String {
    let unit = l.axis.unit();
    let v = |x: f64| {
        if l.axis.is_yaw_rate() {
            format!("{x:.4} {unit} ({:.2} deg/s)", x.to_degrees())
        } else {
            format!("{x:.3} {unit}")
        }
    };
    match (l.limit, l.below_grid) {
        (None, _) => format!("beyond the grid (> {})", v(l.grid_max_abs)),
        (Some(x), true) => format!("at or below the smallest grid value ({})", v(x)),
        (Some(x), false) => format!(
            "{} [{}, {}]",
            v(x),
            l.limit_conservative.map_or("?".into(), |c| format!("{c:.4}")),
            l.limit_optimistic.map_or("beyond grid".into(), |o| format!("{o:.4}"))
        ),
    }
}

/// `report.md`: what was run, the headline table, the limits, the Lyapunov check, the images.
pub fn report_markdown(
    sweep: &Sweep,
    manifest: &serde_json::Value,
    cells: &TableData,
    limits: &[GridLimit],
    images: &[PathBuf],
) -> String {
    let mut s = String::new();
    let m = |k: &str| manifest[k].to_string().trim_matches('"').to_string();
    s.push_str(&format!("# Sweep `{}`\n\n", sweep.name));
    s.push_str(&format!(
        "- sweep file `{}` (hash `{}`), driftsweep {} at commit `{}`\n- {} scenes × {} axis cells × {} replicates = {} episodes; profile `{}`, estimator `{}`, {} planning, master seed {}\n- run on `{}` with {} threads, {} → {}\n- failure = collision, off road or no feasible path; p_max = {}, intervals at {:.0} %\n\n",
        m("sweep_file"), sweep.hash, m("driftsweep_version"), m("git_commit"),
        sweep.scenes.len(), sweep.cells() / sweep.scenes.len() as u64, sweep.replicates, sweep.units(),
        sweep.profile.name, sweep.estimator.name(), sweep.mode.name(), sweep.master_seed,
        m("host"), m("threads"), m("started"), m("finished"),
        sweep.stats.p_max, 100.0 * (1.0 - sweep.stats.alpha),
    ));
    s.push_str("## Cells\n\n| scene | ");
    for a in &sweep.axes {
        s.push_str(&format!("{} [{}] | ", a.kind.name(), a.kind.unit()));
    }
    s.push_str("n | failure rate [CP] | collision | off road | no path | terminal r p95 [m] | held-out Lyapunov violations |\n|---|");
    s.push_str(&"---|".repeat(sweep.axes.len() + 6));
    s.push('\n');
    for i in 0..cells.rows.len() {
        s.push_str(&format!("| {} | ", cells.str(i, "scene")));
        for a in &sweep.axes {
            s.push_str(&format!("{} | ", value_label(a.kind, cells.f64(i, a.kind.name()))));
        }
        let ho = cells.f64(i, "heldout_n");
        s.push_str(&format!(
            "{} | {:.2} [{:.2}, {:.2}] | {:.2} | {:.2} | {:.2} | {} | {} |\n",
            cells.f64(i, "n"),
            cells.f64(i, "failure_rate"),
            cells.f64(i, "failure_cp_lo"),
            cells.f64(i, "failure_cp_hi"),
            cells.f64(i, "collision_rate"),
            cells.f64(i, "off_road_rate"),
            cells.f64(i, "planner_starved_rate"),
            if cells.f64(i, "terminal_radius_p95").is_finite() {
                format!("{:.3}", cells.f64(i, "terminal_radius_p95"))
            } else {
                "–".into()
            },
            if ho > 0.0 {
                format!(
                    "{} of {} (r = {:.3} m)",
                    cells.f64(i, "heldout_never_enter") + cells.f64(i, "heldout_leave_after_entry"),
                    ho,
                    cells.f64(i, "heldout_radius")
                )
            } else {
                "–".into()
            }
        ));
    }
    s.push_str("\n## Stability limits (grid interpolation)\n\n");
    s.push_str("The smallest |value| along the axis at which the failure rate exceeds p_max, the other axes at their first value; in brackets the crossings of the Clopper–Pearson upper and lower bounds.\n\n| scene | axis | limit |\n|---|---|---|\n");
    for l in limits {
        s.push_str(&format!("| {} | {} | {} |\n", l.scene, l.axis.name(), fmt_limit(l)));
    }
    s.push_str(&format!(
        "\n## Lyapunov check\n\nPer episode the error state e_k (the planning start state relative to the fixed stop pose in the stop scene; the lane-keeping surrogate (d − d*, ℓ·heading error) elsewhere, ℓ = {} m/rad) gives η̂ (largest ‖e‖ at which V = ‖e‖² still grew) and ρ̄̂ (largest step). Per cell, η and ρ̄ are the maxima over the even replicates; the odd replicates are then tested against B_(η+ρ̄): the table counts those that never enter the ball or leave it after entering.\n\n",
        sweep.stats.lyapunov.heading_scale
    ));
    s.push_str("## Heatmaps\n\n");
    for img in images {
        if let Some(name) = img.file_name().and_then(|n| n.to_str()) {
            s.push_str(&format!("![{name}](heatmaps/{name})\n\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_interpolates_and_flags_the_edges() {
        let pts = [(0.0, 0.0), (0.04, 0.0), (0.08, 0.5), (0.12, 1.0)];
        let (l, below) = crossing(&pts, 0.05);
        assert!(!below);
        assert!((l.expect("crosses") - (0.04 + 0.1 * 0.04)).abs() < 1e-12);
        assert_eq!(crossing(&[(0.0, 0.2), (1.0, 0.5)], 0.05), (Some(0.0), true));
        assert_eq!(crossing(&[(0.0, 0.0), (1.0, 0.01)], 0.05), (None, false));
    }

    #[test]
    fn labels_show_both_yaw_units() {
        assert_eq!(value_label(AxisKind::YawRateOffset, 0.04), "0.04 (2.29)");
        assert_eq!(value_label(AxisKind::SpeedOffset, -1.0), "-1");
    }
}
