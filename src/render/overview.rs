//! One picture of a whole episode (the worst cells of `report.html`).

use super::{boundary_lines, clip, draw_legend, draw_mesh, err, polygon, FONT};
use crate::drawing::{register_font, DrawError};
use crate::episode::{Episode, PlanningMode};
use crate::geometry::{BoxSize, OrientedBox};
use crate::road::Road;
use plotters::prelude::*;
use std::path::Path;

/// One picture of a whole episode in the scene frame (for the worst cells of `report.html`):
/// the road, the true ego path with its box every second, the obstacles at the last frame with
/// their paths, and where the episode ended. The window is fitted to the path and the road
/// beside it, at equal scale across and up.
pub fn episode_overview(
    png: &Path,
    ep: &Episode,
    road: &Road,
    _mode: PlanningMode,
    title: &str,
) -> Result<(), DrawError> {
    register_font()?;
    if let Some(parent) = png.parent() {
        crate::drawing::io(std::fs::create_dir_all(parent), || {
            format!("creating {}", parent.display())
        })?;
    }
    let path: Vec<(f64, f64)> = ep.records.iter().map(|r| (r.truth.pose.x, r.truth.pose.y)).collect();
    let (mut x0, mut x1, mut y0, mut y1) = path.iter().fold(
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
        |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    if !x0.is_finite() {
        return Err(DrawError::NoFrames);
    }
    let lines = boundary_lines(road);
    for &(x, y) in lines.iter().flatten() {
        if x >= x0 - 15.0 && x <= x1 + 15.0 {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    (x0, x1, y0, y1) = (x0 - 15.0, x1 + 15.0, y0 - 3.0, y1 + 3.0);
    let (width, plot_w) = (1100u32, 1100.0 - 80.0);
    let aspect = (y1 - y0) / (x1 - x0);
    let height = ((plot_w * aspect) as u32 + 110).clamp(320, 800);
    let plot_h = (height - 110) as f64;
    // Equal scale: widen whichever span is short.
    if (y1 - y0) / plot_h < (x1 - x0) / plot_w {
        let grow = (x1 - x0) / plot_w * plot_h - (y1 - y0);
        (y0, y1) = (y0 - 0.5 * grow, y1 + 0.5 * grow);
    } else {
        let grow = (y1 - y0) / plot_h * plot_w - (x1 - x0);
        (x0, x1) = (x0 - 0.5 * grow, x1 + 0.5 * grow);
    }
    let area = BitMapBackend::new(png, (width, height)).into_drawing_area();
    area.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&area)
        .caption(title, (FONT, 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    draw_mesh(
        &mut chart,
        (x0, x1),
        (y0, y1),
        ("x [m] (scene frame G)", "y [m] (scene frame G)"),
        true,
    )?;
    let (xr, yr) = ((x0, x1), (y0, y1));
    let ego_size = BoxSize {
        length: crate::geometry::EGO_SIZE.length,
        width: crate::geometry::EGO_SIZE.width,
    };
    {
        let plot = chart.plotting_area();
        let line = |points: Vec<(f64, f64)>, style: ShapeStyle| -> Result<(), DrawError> {
            for run in clip(points, xr, yr) {
                plot.draw(&PathElement::new(run, style)).map_err(err)?;
            }
            Ok(())
        };
        for l in &lines {
            line(l.clone(), BLACK.stroke_width(1))?;
        }
        let n_obstacles = ep.records.last().map_or(0, |r| r.obstacles.len());
        for k in 0..n_obstacles {
            let track: Vec<(f64, f64)> = ep
                .records
                .iter()
                .filter_map(|r| r.obstacles.get(k).map(|o| (o.pose.x, o.pose.y)))
                .collect();
            line(track, BLUE.mix(0.4).stroke_width(1))?;
        }
        if let Some(last) = ep.records.last() {
            for ob in &last.obstacles {
                line(
                    polygon(&OrientedBox::from_rear_pose(&ob.pose, ob.size, 0.0)),
                    BLUE.stroke_width(2),
                )?;
            }
        }
        line(path.clone(), GREEN.stroke_width(2))?;
        for r in ep.records.iter().step_by(10).chain(ep.records.last()) {
            line(
                polygon(&OrientedBox::from_rear_pose(&r.truth.pose, ego_size, 0.0)),
                GREEN.mix(0.6).stroke_width(1),
            )?;
        }
        if let Some(&end) = path.last() {
            plot.draw(&Cross::new(end, 8, RED.stroke_width(3))).map_err(err)?;
        }
    }
    let entries: [(&str, ShapeStyle); 5] = [
        ("road edges and lane dividers", BLACK.stroke_width(1)),
        ("ego path (truth) and box every 1 s", GREEN.stroke_width(2)),
        ("obstacles at the last frame", BLUE.stroke_width(2)),
        ("obstacle paths", BLUE.mix(0.4).stroke_width(1)),
        ("where the episode ended", RED.stroke_width(3)),
    ];
    draw_legend(&mut chart, entries, SeriesLabelPosition::UpperLeft, 11)?;
    area.present().map_err(err)
}
