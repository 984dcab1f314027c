//! Heatmaps as small multiples (issue 14): for every pair of swept axes, one panel per value of
//! the third swept axis (across) and of the fourth (down); further swept axes get one figure per
//! value. Every panel shares the figure's colour scale, draws its axes in numeric order, the
//! p_max boundary of the failure rate, and the rate and n of every cell. `heatmaps/figures.json`
//! lists each figure with the cells each panel shows, so a test (or a reader) can count them.

use super::{axis_title, cell_index, value_label, Metric, ReportError, FONT, METRICS};
use crate::drawing::{err, DrawError};
use crate::results::run_dir::TableData;
use crate::sweep::Sweep;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One panel of a figure: a scene, and the value index of every axis other than the two drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub scene: usize,
    /// Value indices of every axis (those of the two drawn axes are ignored).
    pub base: Vec<usize>,
    pub caption: String,
    /// The cells (rows of cells.csv) this panel shows, filled in when drawn.
    pub cells: Vec<usize>,
}

/// One heatmap figure: a pair of axes, a grid of panels, one metric.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File name without extension (PNG and SVG are written).
    pub stem: String,
    pub metric: Metric,
    /// The axis drawn across each panel (x) and up (y), as indices into `sweep.axes`.
    pub x: usize,
    pub y: usize,
    /// Panel grid: rows × columns, panels in row-major order.
    pub rows: usize,
    pub columns: usize,
    pub panels: Vec<Panel>,
    /// What the whole figure holds fixed (axes beyond the fourth, one-valued axes).
    pub fixed: String,
    /// The scene of a one-scene figure (named in its title).
    pub scene_title: Option<String>,
}

/// Value indices of an axis in numeric order.
fn numeric_order(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
    order
}

/// Every combination of value indices of `axes` (each in numeric order), the last fastest.
fn combinations(sweep: &Sweep, axes: &[usize]) -> Vec<Vec<(usize, usize)>> {
    let mut out: Vec<Vec<(usize, usize)>> = vec![Vec::new()];
    for &a in axes {
        let order = numeric_order(&sweep.axes[a].values);
        out = out
            .into_iter()
            .flat_map(|prefix| {
                order.iter().map(move |&i| {
                    let mut p = prefix.clone();
                    p.push((a, i));
                    p
                })
            })
            .collect();
    }
    out
}

/// `symbol = value unit` of axis `a` at value index `i` (yaw rates also in deg/s), short enough
/// for a panel caption; the axis names in full are in the axis titles and the subtitle.
fn setting(sweep: &Sweep, a: usize, i: usize) -> String {
    let k = sweep.axes[a].kind;
    let v = sweep.axes[a].values[i];
    let number = value_label(k, v);
    let number = number.split(' ').next().unwrap_or("");
    let symbol = super::axis_symbol(k);
    if k.is_yaw_rate() {
        format!("{symbol} = {number} {} ({:.2}°/s)", k.unit(), v.to_degrees())
    } else {
        format!("{symbol} = {number} {}", k.unit())
    }
}

/// The figures of one metric (layout only; `Panel::cells` is empty until drawn).
pub fn layout(sweep: &Sweep, metric: Metric) -> Vec<Figure> {
    let swept: Vec<usize> = (0..sweep.axes.len())
        .filter(|&i| sweep.axes[i].values.len() >= 2)
        .collect();
    let single: Vec<String> = (0..sweep.axes.len())
        .filter(|&i| sweep.axes[i].values.len() < 2)
        .map(|i| setting(sweep, i, 0))
        .collect();
    let mut figures = Vec::new();
    for (x, y) in super::axis_pairs(sweep) {
        let others: Vec<usize> = swept.iter().copied().filter(|&a| a != x && a != y).collect();
        let (across, down) = (others.first().copied(), others.get(1).copied());
        let extra: Vec<usize> = others.iter().skip(2).copied().collect();
        for fixed in combinations(sweep, &extra) {
            let mut base = vec![0usize; sweep.axes.len()];
            for &(a, i) in &fixed {
                base[a] = i;
            }
            let mut held: Vec<String> = fixed.iter().map(|&(a, i)| setting(sweep, a, i)).collect();
            held.extend(single.iter().cloned());
            let mut stem = format!(
                "{}__{}__vs__{}",
                metric.key,
                sweep.axes[y].kind.name(),
                sweep.axes[x].kind.name()
            );
            for &(a, i) in &fixed {
                stem.push_str(&format!(
                    "__{}={}",
                    sweep.axes[a].kind.name(),
                    value_label(sweep.axes[a].kind, sweep.axes[a].values[i])
                        .split(' ')
                        .next()
                        .unwrap_or("")
                ));
            }
            let Some(across) = across else {
                // Two swept axes: the scenes side by side in one figure (README's file names).
                let panels = (0..sweep.scenes.len())
                    .map(|s| Panel {
                        scene: s,
                        base: base.clone(),
                        caption: sweep.scenes[s].scene.name.clone(),
                        cells: Vec::new(),
                    })
                    .collect();
                figures.push(Figure {
                    scene_title: None,
                    stem: stem.clone(),
                    metric,
                    x,
                    y,
                    rows: 1,
                    columns: sweep.scenes.len(),
                    panels,
                    fixed: held.join(", "),
                });
                continue;
            };
            // More axes: one figure per scene, the third axis across and the fourth down.
            let cols = numeric_order(&sweep.axes[across].values);
            let rows = down.map_or(vec![0], |d| numeric_order(&sweep.axes[d].values));
            for (s, sc) in sweep.scenes.iter().enumerate() {
                let mut panels = Vec::new();
                for &r in &rows {
                    for &c in &cols {
                        let mut b = base.clone();
                        b[across] = c;
                        let mut caption = setting(sweep, across, c);
                        if let Some(d) = down {
                            b[d] = r;
                            caption.push_str(&format!(", {}", setting(sweep, d, r)));
                        }
                        panels.push(Panel {
                            scene: s,
                            base: b,
                            caption,
                            cells: Vec::new(),
                        });
                    }
                }
                figures.push(Figure {
                    scene_title: Some(sc.scene.name.clone()),
                    stem: format!("{stem}__{}", sc.scene.name),
                    metric,
                    x,
                    y,
                    rows: rows.len(),
                    columns: cols.len(),
                    panels,
                    fixed: held.join(", "),
                });
            }
        }
    }
    figures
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

/// The top of a metric's colour scale, shared by every panel and figure: 1 for rates, else the
/// largest finite value of the column.
pub fn scale_max(metric: &Metric, cells: &TableData) -> f64 {
    if metric.is_rate {
        return 1.0;
    }
    (0..cells.rows.len())
        .map(|i| cells.f64(i, metric.column))
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-9)
}

struct PanelStyle {
    max: f64,
    cell_font: i32,
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    sweep: &Sweep,
    fig: &Figure,
    panel: &Panel,
    cells: &TableData,
    style: &PanelStyle,
) -> Result<Vec<usize>, DrawError> {
    let (ax, ay) = (&sweep.axes[fig.x], &sweep.axes[fig.y]);
    let (xo, yo) = (numeric_order(&ax.values), numeric_order(&ay.values));
    let (nx, ny) = (xo.len(), yo.len());
    let cell_of = |i: usize, j: usize| {
        let mut idx = panel.base.clone();
        idx[fig.x] = xo[i];
        idx[fig.y] = yo[j];
        cell_index(sweep, panel.scene, &idx)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.caption, (FONT, 14))
        .margin(10)
        .x_label_area_size(52)
        .y_label_area_size(if ay.kind.is_yaw_rate() { 96 } else { 64 })
        // A segmented range 0..n has n + 1 segments; 0..n-1 gives one per value (n >= 2 here).
        .build_cartesian_2d((0..nx - 1).into_segmented(), (0..ny - 1).into_segmented())
        .map_err(err)?;
    let (xk, yk) = (ax.kind, ay.kind);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(axis_title(xk))
        .y_desc(axis_title(yk))
        .x_labels(nx)
        .y_labels(ny)
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(i) if *i < nx => value_label(xk, ax.values[xo[*i]]),
            _ => String::new(),
        })
        .y_label_formatter(&|v| match v {
            SegmentValue::CenterOf(j) if *j < ny => value_label(yk, ay.values[yo[*j]]),
            _ => String::new(),
        })
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 13))
        .draw()
        .map_err(err)?;
    let mut shown = Vec::with_capacity(nx * ny);
    let value = |i: usize, j: usize, col: &str| {
        let c = cell_of(i, j);
        if c < cells.rows.len() {
            cells.f64(c, col)
        } else {
            f64::NAN
        }
    };
    let grid = (0..nx).flat_map(|i| (0..ny).map(move |j| (i, j)));
    chart
        .draw_series(grid.clone().map(|(i, j)| {
            Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ],
                colour(value(i, j, fig.metric.column), style.max).filled(),
            )
        }))
        .map_err(err)?;
    let f = style.cell_font;
    for (i, j) in grid {
        let v = value(i, j, fig.metric.column);
        let label = match (v.is_finite(), fig.metric.is_rate) {
            (false, _) => "–".to_string(),
            (true, true) => format!("{v:.2}"),
            (true, false) => format!("{v:.3}"),
        };
        let ink = text_colour(v, style.max);
        let centred = |size: i32| {
            TextStyle::from((FONT, size).into_font())
                .color(&ink)
                .pos(Pos::new(HPos::Center, VPos::Center))
        };
        let n = value(i, j, "n");
        let n = if n.is_finite() { format!("n={n}") } else { "n=0".into() };
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)))
                    + Text::new(label, (0, -f / 2), centred(f))
                    + Text::new(n, (0, f / 2 + 2), centred(f - 3)),
            ))
            .map_err(err)?;
        shown.push(cell_of(i, j));
    }
    // The p_max boundary: cell edges between failure rates <= p_max and > p_max.
    let p = sweep.stats.p_max;
    let above = |i: usize, j: usize| {
        let r = value(i, j, "failure_rate");
        r.is_finite() && r > p
    };
    let mut edges = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            if i + 1 < nx && above(i, j) != above(i + 1, j) {
                edges.push([(i + 1, j), (i + 1, j + 1)]);
            }
            if j + 1 < ny && above(i, j) != above(i, j + 1) {
                edges.push([(i, j + 1), (i + 1, j + 1)]);
            }
        }
    }
    chart
        .draw_series(edges.into_iter().map(|e| {
            PathElement::new(
                e.iter()
                    .map(|&(a, b)| (SegmentValue::Exact(a), SegmentValue::Exact(b)))
                    .collect::<Vec<_>>(),
                RED.stroke_width(4),
            )
        }))
        .map_err(err)?;
    Ok(shown)
}

fn draw_colour_bar<DB: DrawingBackend>(
    bar: &DrawingArea<DB, Shift>,
    metric: &Metric,
    max: f64,
    p_max: f64,
) -> Result<(), DrawError> {
    let mut cb = ChartBuilder::on(bar)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(6)
        .y_label_area_size(100)
        .build_cartesian_2d(0.0..1.0, 0.0..max)
        .map_err(err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_desc(metric.bar_label)
        .y_label_formatter(&|v| {
            if metric.is_rate {
                format!("{v:.1}")
            } else {
                format!("{v:.3}")
            }
        })
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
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
            vec![(0.0, p_max), (1.0, p_max)],
            RED.stroke_width(3),
        )))
        .map_err(err)?;
    }
    Ok(())
}

/// Pixel size of a figure.
pub fn figure_size(fig: &Figure) -> (u32, u32) {
    let (w, h) = if fig.rows == 1 && fig.columns <= 2 {
        (560, 540)
    } else {
        (430, 400)
    };
    (w * fig.columns as u32 + 150, h * fig.rows as u32 + 80)
}

/// Draws one figure on `root`; returns the cells of each panel.
pub fn draw_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    sweep: &Sweep,
    fig: &Figure,
    cells: &TableData,
    max: f64,
) -> Result<Vec<Vec<usize>>, DrawError> {
    root.fill(&WHITE).map_err(err)?;
    let title = format!(
        "{}{}: {} — red: failure rate = {} (the stability limit)",
        sweep.name,
        fig.scene_title
            .as_ref()
            .map_or(String::new(), |s| format!(", scene {s}")),
        fig.metric.title,
        sweep.stats.p_max
    );
    // The title at 22 px, smaller (down to 12 px) where a long sweep name would not fit.
    let (width_px, _) = root.dim_in_pixel();
    let title_px = (12..=22)
        .rev()
        .find(|&px| {
            root.estimate_text_size(&title, &(FONT, px as f64).into_text_style(&root))
                .is_ok_and(|(tw, _)| tw + 20 <= width_px)
        })
        .unwrap_or(12);
    let root = root.titled(&title, (FONT, title_px as f64)).map_err(err)?;
    let subtitle = format!(
        "{} replicates per cell; profile {}, estimator {}{}",
        sweep.replicates,
        sweep.profile.name,
        sweep.estimator.name(),
        if fig.fixed.is_empty() {
            String::new()
        } else {
            format!("; {}", fig.fixed)
        }
    );
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w.saturating_sub(150));
    let main = main.titled(&subtitle, (FONT, 14)).map_err(err)?;
    let (panel_w, panel_h) = {
        let (mw, mh) = main.dim_in_pixel();
        (mw / fig.columns as u32, mh / fig.rows as u32)
    };
    let (nx, ny) = (sweep.axes[fig.x].values.len(), sweep.axes[fig.y].values.len());
    let cell_px = ((panel_w.saturating_sub(110)) / nx as u32).min(panel_h.saturating_sub(90) / ny as u32);
    let style = PanelStyle {
        max,
        cell_font: (cell_px as i32 / 4).clamp(9, 14),
    };
    let areas = main.split_evenly((fig.rows, fig.columns));
    let mut shown = Vec::new();
    for (area, panel) in areas.iter().zip(&fig.panels) {
        shown.push(draw_panel(area, sweep, fig, panel, cells, &style)?);
    }
    draw_colour_bar(&bar, &fig.metric, max, sweep.stats.p_max)?;
    root.present().map_err(err)?;
    Ok(shown)
}

/// Draws every heatmap figure into `dir/heatmaps/` as PNG and SVG and writes
/// `heatmaps/figures.json`. Returns the figures with the cells each panel shows.
pub fn heatmaps(dir: &Path, sweep: &Sweep, cells: &TableData) -> Result<Vec<Figure>, ReportError> {
    crate::drawing::register_font()?;
    let out = dir.join("heatmaps");
    crate::drawing::io(std::fs::create_dir_all(&out), || format!("creating {}", out.display()))?;
    let mut drawn = Vec::new();
    for metric in METRICS {
        let max = scale_max(&metric, cells);
        for mut fig in layout(sweep, metric) {
            let size = figure_size(&fig);
            let png = out.join(format!("{}.png", fig.stem));
            let shown = draw_figure(
                BitMapBackend::new(&png, size).into_drawing_area(),
                sweep,
                &fig,
                cells,
                max,
            )?;
            let svg = out.join(format!("{}.svg", fig.stem));
            draw_figure(SVGBackend::new(&svg, size).into_drawing_area(), sweep, &fig, cells, max)?;
            for (p, s) in fig.panels.iter_mut().zip(shown) {
                p.cells = s;
            }
            drawn.push(fig);
        }
    }
    let index = figures_json(sweep, &drawn);
    let text = serde_json::to_string_pretty(&index).map_err(|e| ReportError::Encode(e.to_string()))? + "\n";
    crate::results::run_dir::write_atomic(&out.join("figures.json"), text.as_bytes())?;
    Ok(drawn)
}

/// `heatmaps/figures.json`: every figure, its panels and the cells they show.
pub fn figures_json(sweep: &Sweep, figures: &[Figure]) -> serde_json::Value {
    serde_json::json!({
        "cells_in_grid": sweep.cells(),
        "figures": figures.iter().map(|f| serde_json::json!({
            "png": format!("heatmaps/{}.png", f.stem),
            "svg": format!("heatmaps/{}.svg", f.stem),
            "metric": f.metric.key,
            "x_axis": sweep.axes[f.x].kind.name(),
            "y_axis": sweep.axes[f.y].kind.name(),
            "rows": f.rows,
            "columns": f.columns,
            "fixed": f.fixed,
            "panels": f.panels.iter().map(|p| serde_json::json!({
                "scene": sweep.scenes[p.scene].scene.name,
                "caption": p.caption,
                "cells": p.cells,
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolver(path: &str) -> Result<String, std::io::Error> {
        std::fs::read_to_string(format!("{}/sweeps/{path}", env!("CARGO_MANIFEST_DIR")))
    }

    #[test]
    fn the_nightly_layout_puts_the_third_axis_across_and_the_fourth_down() {
        let text =
            std::fs::read_to_string(format!("{}/sweeps/nightly.toml", env!("CARGO_MANIFEST_DIR"))).expect("nightly");
        let sweep = Sweep::from_toml(&text, "nightly.toml", &resolver).expect("valid");
        let figs = layout(&sweep, METRICS[0]);
        // 6 pairs of 4 axes, one figure per scene (6 scenario families) each.
        assert_eq!(figs.len(), 36);
        let f = &figs[0];
        assert_eq!((f.rows, f.columns, f.panels.len()), (3, 3, 9));
        assert!(f.stem.ends_with("__highway_curve"), "{}", f.stem);
    }

    #[test]
    fn axes_are_drawn_in_numeric_order() {
        assert_eq!(numeric_order(&[-0.1, -0.5, -1.0]), vec![2, 1, 0]);
    }
}
