//! Pictures and pages of `driftsweep trend`: per scene and axis a chart of the headline
//! stability limit with its Clopper–Pearson band over the runs, one chart of the failure rates of
//! the followed cells, `trend.json` and the self-contained `trend.html`. The x axis of every
//! chart names each run by its commit and start date; flagged runs are drawn in red.

use super::html::{escape, img_data, STYLE};
use super::{fmt_limit, FONT};
use crate::drawing::{err, DrawError};
use crate::trend::Trend;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The x label of run `k`: short commit and start date.
pub fn run_label(trend: &Trend, k: usize) -> String {
    let r = &trend.runs[k];
    let commit: String = r.commit.chars().take(7).collect();
    let date = r.started.get(5..16).unwrap_or(&r.started).replace('T', " ");
    format!("{commit} {date}")
}

/// A chart of the trend: which series it draws.
#[derive(Debug, Clone, PartialEq)]
pub enum ChartKind {
    /// Index into `Trend::limits` (a headline limit).
    Limit(usize),
    /// The failure rates of every followed cell.
    Cells,
}

/// A chart file (stem; PNG and SVG are written) and what it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct TrendChart {
    pub stem: String,
    pub title: String,
    pub kind: ChartKind,
}

/// The charts of a trend: one per scene and axis (headline slice), and the followed cells.
pub fn charts(trend: &Trend) -> Vec<TrendChart> {
    let mut out: Vec<TrendChart> = trend
        .limits
        .iter()
        .enumerate()
        .filter(|(_, l)| l.per_run[0].headline)
        .map(|(i, l)| {
            let g = &l.per_run[0];
            TrendChart {
                stem: format!("limit__{}__{}", g.scene, g.axis.name()),
                title: format!(
                    "{}: stability limit along {} (other axes at their smallest |value|)",
                    g.scene,
                    g.axis.name()
                ),
                kind: ChartKind::Limit(i),
            }
        })
        .collect();
    out.push(TrendChart {
        stem: "failure_rate__followed_cells".into(),
        title: "failure rate of the followed cells".into(),
        kind: ChartKind::Cells,
    });
    out
}

fn x_axis_labels(trend: &Trend) -> impl Fn(&f64) -> String + '_ {
    move |x: &f64| {
        let k = x.round();
        if (x - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < trend.runs.len() {
            run_label(trend, k as usize)
        } else {
            String::new()
        }
    }
}

fn draw_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    trend: &Trend,
    chart: &TrendChart,
) -> Result<(), DrawError> {
    root.fill(&WHITE).map_err(err)?;
    let n = trend.runs.len();
    let x_range = -0.5..(n as f64 - 0.5);
    let (y_max, y_desc) = match &chart.kind {
        ChartKind::Limit(i) => {
            let series = &trend.limits[*i].per_run;
            let g = &series[0];
            let unit = g.axis.unit();
            let deg = if g.axis.is_yaw_rate() {
                " (×57.3 for deg/s)"
            } else {
                ""
            };
            // Fitted to the limits and their bands; the grid's end when a run lies beyond it.
            let top = series
                .iter()
                .flat_map(|l| [l.limit, l.limit_conservative, l.limit_optimistic])
                .map(|v| v.unwrap_or(g.grid_max_abs))
                .fold(0.0, f64::max);
            (
                (top * 1.25).min(g.grid_max_abs * 1.08).max(1e-6),
                format!("limit |{}| [{unit}]{deg}", g.axis.name()),
            )
        }
        ChartKind::Cells => (1.0, "failure rate [1]".to_string()),
    };
    let mut c = ChartBuilder::on(&root)
        .caption(&chart.title, (FONT, 18))
        .margin(12)
        .x_label_area_size(70)
        .y_label_area_size(70)
        .build_cartesian_2d(x_range, 0.0..y_max.max(1e-9))
        .map_err(err)?;
    let decimals = crate::drawing::tick_decimals(0.0, y_max.max(1e-9), crate::drawing::TICKS);
    let fmt = x_axis_labels(trend);
    c.configure_mesh()
        .light_line_style(WHITE)
        .y_labels(crate::drawing::TICKS)
        .x_labels(n.clamp(2, 12))
        .x_label_formatter(&fmt)
        .y_label_formatter(&|v| format!("{v:.decimals$}"))
        .x_desc("run (commit and start date, UTC)")
        .y_desc(y_desc)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 13))
        .draw()
        .map_err(err)?;
    let flagged: Vec<bool> = trend.runs.iter().map(|r| r.flagged).collect();
    match &chart.kind {
        ChartKind::Limit(i) => draw_limit(&mut c, &trend.limits[*i].per_run, &flagged)?,
        ChartKind::Cells => draw_cells(&mut c, trend, &flagged)?,
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 11))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The limit of every run (at the grid's end when beyond it), its band and the flagged runs.
fn draw_limit<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
    series: &[crate::report::GridLimit],
    flagged: &[bool],
) -> Result<(), DrawError> {
    let top = series[0].grid_max_abs;
    let band: Vec<(f64, f64, f64)> = series
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let lo = l.limit_conservative.unwrap_or(top);
            let hi = l.limit_optimistic.unwrap_or(top);
            (k as f64, lo.min(hi), hi.max(lo))
        })
        .collect();
    let mut poly: Vec<(f64, f64)> = band.iter().map(|&(x, lo, _)| (x, lo)).collect();
    poly.extend(band.iter().rev().map(|&(x, _, hi)| (x, hi)));
    c.draw_series(std::iter::once(Polygon::new(poly, BLUE.mix(0.18).filled())))
        .map_err(err)?
        .label("Clopper–Pearson band (upper and lower bound crossings)")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], BLUE.mix(0.18).filled()));
    let pts: Vec<(f64, f64)> = series
        .iter()
        .enumerate()
        .map(|(k, l)| (k as f64, l.limit.unwrap_or(top)))
        .collect();
    c.draw_series(LineSeries::new(pts.clone(), BLUE.stroke_width(2)))
        .map_err(err)?
        .label("limit (failure rate crosses p_max; at the top: beyond the grid)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
    c.draw_series(pts.iter().zip(flagged).map(|(&p, &f)| {
        let colour = if f { RED } else { BLUE };
        Circle::new(p, if f { 7 } else { 4 }, colour.filled())
    }))
    .map_err(err)?
    .label("red: this run moved a limit significantly")
    .legend(|(x, y)| Circle::new((x + 8, y), 5, RED.filled()));
    Ok(())
}

/// The failure rate of every followed cell with its Clopper–Pearson interval.
fn draw_cells<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
    trend: &Trend,
    flagged: &[bool],
) -> Result<(), DrawError> {
    for (j, cell) in trend.cells.iter().enumerate() {
        // matplotlib's cycle without its red, which marks flagged runs.
        const CYCLE: [RGBColor; 8] = [
            RGBColor(31, 119, 180),
            RGBColor(255, 127, 14),
            RGBColor(44, 160, 44),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(227, 119, 194),
            RGBColor(127, 127, 127),
            RGBColor(23, 190, 207),
        ];
        let colour = CYCLE[j % CYCLE.len()];
        let pts: Vec<(f64, f64)> = cell
            .counts
            .iter()
            .enumerate()
            .map(|(k, &(f, n))| (k as f64, f as f64 / n.max(1) as f64))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(err)?
            .label(format!("cell {} ({}: {})", cell.cell, cell.scene, cell.description))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        c.draw_series(cell.interval.iter().enumerate().map(|(k, &(lo, hi))| {
            let x = k as f64 + 0.04 * j as f64;
            PathElement::new(vec![(x, lo), (x, hi)], colour.stroke_width(1))
        }))
        .map_err(err)?;
        c.draw_series(
            pts.iter()
                .zip(flagged)
                .map(|(&p, &f)| Circle::new(p, 4, if f { RED.filled() } else { colour.filled() })),
        )
        .map_err(err)?;
    }
    Ok(())
}

/// Draws every chart into `dir` (PNG and SVG); returns the charts and their SVG paths.
pub fn draw_charts(dir: &Path, trend: &Trend) -> Result<Vec<(TrendChart, PathBuf)>, DrawError> {
    crate::drawing::register_font()?;
    crate::drawing::io(std::fs::create_dir_all(dir), || format!("creating {}", dir.display()))?;
    let size = ((260 + 130 * trend.runs.len() as u32).clamp(900, 1800), 520);
    let mut out = Vec::new();
    for chart in charts(trend) {
        let png = dir.join(format!("{}.png", chart.stem));
        draw_chart(BitMapBackend::new(&png, size).into_drawing_area(), trend, &chart)?;
        let svg = dir.join(format!("{}.svg", chart.stem));
        draw_chart(SVGBackend::new(&svg, size).into_drawing_area(), trend, &chart)?;
        out.push((chart, svg));
    }
    Ok(out)
}

fn opt(v: Option<f64>) -> serde_json::Value {
    v.map_or(serde_json::Value::Null, |x| serde_json::json!(x))
}

/// `trend.json`: the runs, every limit (all slices) and the followed cells over the runs.
pub fn trend_json(trend: &Trend) -> serde_json::Value {
    serde_json::json!({
        "alpha": trend.alpha,
        "tests": "Fisher exact per cell against the baseline run (the latest earlier run not flagged), Holm-corrected over all cells",
        "latest_flagged": trend.latest_flagged(),
        "runs": trend.runs.iter().map(|r| serde_json::json!({
            "dir": r.label, "started": r.started, "commit": r.commit,
            "baseline": r.baseline.map(|b| trend.runs[b].label.clone()),
            "flagged": r.flagged,
            "moved_limits": r.moved_limits,
            "changed_cells": r.changed.iter().map(|c| serde_json::json!({
                "cell": c.old_cell, "scene": c.scene,
                "axes": c.values.iter().map(|(k, v)| serde_json::json!({"name": k.name(), "value": v})).collect::<Vec<_>>(),
                "baseline": [c.old.0, c.old.1], "run": [c.new.0, c.new.1], "p_value": c.p_value, "worse": c.worse(),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "limits": trend.limits.iter().enumerate().map(|(i, l)| {
            let g = &l.per_run[0];
            serde_json::json!({
                "index": i, "scene": g.scene, "axis": g.axis.name(), "unit": g.axis.unit(), "headline": g.headline,
                "fixed": g.fixed.iter().map(|(k, v)| serde_json::json!({"axis": k.name(), "value": v})).collect::<Vec<_>>(),
                "limit_abs": l.per_run.iter().map(|x| opt(x.limit)).collect::<Vec<_>>(),
                "limit_abs_conservative": l.per_run.iter().map(|x| opt(x.limit_conservative)).collect::<Vec<_>>(),
                "limit_abs_optimistic": l.per_run.iter().map(|x| opt(x.limit_optimistic)).collect::<Vec<_>>(),
                "below_grid": l.per_run.iter().map(|x| x.below_grid).collect::<Vec<_>>(),
            })
        }).collect::<Vec<_>>(),
        "cells": trend.cells.iter().map(|c| serde_json::json!({
            "cell": c.cell, "scene": c.scene, "axes": c.description,
            "failures_of_episodes": c.counts.iter().map(|&(f, n)| serde_json::json!([f, n])).collect::<Vec<_>>(),
            "cp_interval": c.interval.iter().map(|&(a, b)| serde_json::json!([a, b])).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// The self-contained `trend.html` (images inline, no script), given each chart's SVG bytes.
pub fn trend_html(trend: &Trend, charts: &[(TrendChart, Vec<u8>)]) -> String {
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>driftsweep trend</title><style>{STYLE}</style></head><body>\n<h1>driftsweep trend over {} runs</h1>\n",
        trend.runs.len()
    );
    let verdict = if trend.latest_flagged() {
        "<p class=\"bad\">The latest run moved a stability limit significantly.</p>"
    } else {
        "<p class=\"ok\">The latest run moved no stability limit significantly.</p>"
    };
    s.push_str(verdict);
    s.push_str(&format!("<p>Each run is compared with its baseline (the latest earlier run that was not flagged) by Fisher exact tests per cell, Holm-corrected over all cells at α = {}. A limit moved when a significantly changed cell lies on its line and its estimate changed.</p>\n", trend.alpha));
    s.push_str("<table><tr><th>#</th><th>run</th><th>started (UTC)</th><th>commit</th><th>baseline</th><th>changed cells</th><th>limits moved</th></tr>\n");
    for (k, r) in trend.runs.iter().enumerate() {
        let moved: Vec<String> = r
            .moved_limits
            .iter()
            .map(|&i| {
                let (b, now) = (
                    &trend.limits[i].per_run[r.baseline.unwrap_or(0)],
                    &trend.limits[i].per_run[k],
                );
                format!(
                    "{} {}: {} → {}",
                    now.scene,
                    now.axis.name(),
                    fmt_limit(b),
                    fmt_limit(now)
                )
            })
            .collect();
        s.push_str(&format!(
            "<tr><td>{k}</td><td><code>{}</code></td><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>\n",
            escape(&r.label),
            escape(&r.started),
            escape(&r.commit),
            r.baseline.map_or("–".into(), |b| b.to_string()),
            r.changed.len(),
            if r.flagged { "bad" } else { "ok" },
            if moved.is_empty() { "none".to_string() } else { escape(&moved.join("; ")) }
        ));
    }
    s.push_str("</table>\n<h2>Charts</h2>\n");
    for (chart, svg) in charts {
        s.push_str(&format!(
            "<h3>{}</h3>{}\n",
            escape(&chart.title),
            img_data("image/svg+xml", svg, &chart.stem)
        ));
    }
    s.push_str("</body></html>\n");
    s
}
