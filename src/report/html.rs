//! `report.html` (issue 14): one self-contained page per results folder — what was run, the
//! limits with their intervals, the heatmaps, the Lyapunov check, the worst cells with their
//! `replay` commands and episode pictures, and validation or comparison verdicts where present.
//! Images are inline (base64 `data:` URLs); no network, no script, only a small inline style
//! sheet, so that the file opens from a CI artifact store.

use super::{fmt_limit, value_label, Figure, GridLimit, METRICS};
use crate::comparison::failure_counts;
use crate::limits::fmt_slice;
use crate::results::run_dir::TableData;
use crate::sweep::Sweep;

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An inline PNG image.
pub fn img(png: &[u8], alt: &str) -> String {
    img_data("image/png", png, alt)
}

/// An inline image of any type (`image/png`, `image/svg+xml`).
pub fn img_data(mime: &str, bytes: &[u8], alt: &str) -> String {
    format!(
        "<img alt=\"{}\" src=\"data:{mime};base64,{}\">",
        escape(alt),
        base64(bytes)
    )
}

/// The style sheet shared by `report.html` and `trend.html`.
pub const STYLE: &str = "body{font-family:DejaVu Sans,Helvetica,Arial,sans-serif;max-width:1400px;margin:1em auto;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;margin-top:1.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}
th{background:#f3f3f3}img{max-width:100%;height:auto;border:1px solid #eee;margin:.3em 0}
code{background:#f5f5f5;padding:0 3px}.bad{color:#b00;font-weight:bold}.ok{color:#070;font-weight:bold}
details{margin:.4em 0}summary{cursor:pointer;font-weight:bold}";

/// A worst cell with its replay command and, if drawn, a picture of a failing episode.
#[derive(Debug, Clone)]
pub struct WorstCell {
    pub cell: usize,
    pub unit: u64,
    pub replay_command: String,
    pub picture: Option<Vec<u8>>,
}

/// The cells with the highest failure rate (ties: lower cell first), at most `k`, failures only.
pub fn worst_cells(cells: &TableData, k: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..cells.rows.len())
        .filter(|&i| failure_counts(cells, i).0 > 0)
        .collect();
    order.sort_by(|&a, &b| {
        cells
            .f64(b, "failure_rate")
            .total_cmp(&cells.f64(a, "failure_rate"))
            .then(a.cmp(&b))
    });
    order.truncate(k);
    order
}

/// Everything `report.html` shows.
pub struct ReportInputs<'a> {
    pub sweep: &'a Sweep,
    pub manifest: &'a serde_json::Value,
    pub cells: &'a TableData,
    pub limits: &'a [GridLimit],
    pub figures: &'a [Figure],
    /// The SVG bytes of a figure stem (read by the caller).
    pub figure_svg: &'a dyn Fn(&str) -> Option<Vec<u8>>,
    pub worst: &'a [WorstCell],
    /// `validate.json` and `compare.json` of the folder, if present.
    pub validate: Option<&'a serde_json::Value>,
    pub compare: Option<&'a serde_json::Value>,
}

fn cell_values(sweep: &Sweep, cells: &TableData, i: usize) -> String {
    sweep
        .axes
        .iter()
        .map(|a| {
            format!(
                "{} = {}",
                a.kind.name(),
                value_label(a.kind, cells.f64(i, a.kind.name()))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn limits_table(sweep: &Sweep, limits: &[&GridLimit]) -> String {
    let mut s = String::from("<table><tr><th>scene</th><th>axis</th><th>slice (other axes)</th><th>limit |value| [conservative, optimistic]</th></tr>\n");
    for l in limits {
        let slice = fmt_slice(sweep, l);
        s.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&l.scene),
            l.axis.name(),
            escape(if slice.is_empty() { "–" } else { &slice }),
            escape(&fmt_limit(l))
        ));
    }
    s + "</table>\n"
}

fn run_section(r: &ReportInputs<'_>) -> String {
    let (sweep, m) = (r.sweep, r.manifest);
    let f = |k: &str| escape(m[k].to_string().trim_matches('"'));
    let axes: Vec<String> = sweep
        .axes
        .iter()
        .map(|a| {
            let mut v = a.values.clone();
            v.sort_by(f64::total_cmp);
            format!(
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                a.kind.name(),
                a.kind.unit(),
                v.iter().map(|x| value_label(a.kind, *x)).collect::<Vec<_>>().join(", ")
            )
        })
        .collect();
    format!(
        "<h2>What was run</h2><table>
<tr><th>sweep file</th><td><code>{}</code> (hash <code>{}</code>)</td></tr>
<tr><th>driftsweep</th><td>{} at commit <code>{}</code></td></tr>
<tr><th>grid</th><td>{} scenes ({}) × {} axis cells × {} replicates = {} episodes</td></tr>
<tr><th>settings</th><td>profile <code>{}</code>, estimator <code>{}</code>, {} planning, frame limit {}, master seed {}</td></tr>
<tr><th>run</th><td>host <code>{}</code>, {} threads, {} → {}, status {}</td></tr>
<tr><th>statistics</th><td>{} p_max = {}; intervals at {:.0} %</td></tr>
</table>
<table><tr><th>axis</th><th>unit</th><th>values (numeric order; yaw rates also in deg/s)</th></tr>{}</table>\n",
        f("sweep_file"),
        escape(&sweep.hash),
        f("driftsweep_version"),
        f("git_commit"),
        sweep.scenes.len(),
        escape(&sweep.scenes.iter().map(|s| s.scene.name.as_str()).collect::<Vec<_>>().join(", ")),
        sweep.cells() / sweep.scenes.len().max(1) as u64,
        sweep.replicates,
        sweep.units(),
        escape(&sweep.profile.name),
        sweep.estimator.name(),
        sweep.mode.name(),
        sweep.frame_limit,
        sweep.master_seed,
        f("host"),
        f("threads"),
        f("started"),
        f("finished"),
        f("status"),
        escape(&sweep.failure.describe()),
        sweep.stats.p_max,
        100.0 * (1.0 - sweep.stats.alpha),
        axes.join("")
    )
}

fn lyapunov_section(r: &ReportInputs<'_>) -> String {
    let c = r.cells;
    let mut s = format!("<h2>Lyapunov check</h2><p>Per cell, η and ρ̄ are the maxima over the even (calibration) replicates; the odd (held-out) replicates are tested against the ball B<sub>η+ρ̄</sub> (ℓ = {} m/rad): a violation is a held-out episode that never enters the ball or leaves it after entering.</p><table><tr><th>scene</th><th>held-out episodes</th><th>never enter</th><th>leave after entry</th><th>cells with a violation</th></tr>\n", r.sweep.stats.lyapunov.heading_scale);
    for sc in &r.sweep.scenes {
        let rows: Vec<usize> = (0..c.rows.len())
            .filter(|&i| c.str(i, "scene") == sc.scene.name)
            .collect();
        let sum = |col: &str| {
            rows.iter()
                .map(|&i| c.f64(i, col))
                .filter(|v| v.is_finite())
                .sum::<f64>()
        };
        let with = rows
            .iter()
            .filter(|&&i| c.f64(i, "heldout_never_enter") + c.f64(i, "heldout_leave_after_entry") > 0.0)
            .count();
        s.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{with} of {}</td></tr>\n",
            escape(&sc.scene.name),
            sum("heldout_n"),
            sum("heldout_never_enter"),
            sum("heldout_leave_after_entry"),
            rows.len()
        ));
    }
    s + "</table>\n"
}

fn worst_section(r: &ReportInputs<'_>) -> String {
    let mut s = String::from("<h2>Worst cells</h2>\n");
    if r.worst.is_empty() {
        return s + "<p class=\"ok\">No cell had a failure.</p>\n";
    }
    for w in r.worst {
        let (f, n) = failure_counts(r.cells, w.cell);
        s.push_str(&format!(
            "<h3>cell {} ({}): failure rate {:.2} ({f}/{n}) [{:.2}, {:.2}]</h3><p>{}</p><p>Replay a failing episode: <code>{}</code></p>\n",
            w.cell,
            escape(r.cells.str(w.cell, "scene")),
            r.cells.f64(w.cell, "failure_rate"),
            r.cells.f64(w.cell, "failure_cp_lo"),
            r.cells.f64(w.cell, "failure_cp_hi"),
            escape(&cell_values(r.sweep, r.cells, w.cell)),
            escape(&w.replay_command)
        ));
        if let Some(png) = &w.picture {
            s.push_str(&img(png, &format!("unit {} of cell {}", w.unit, w.cell)));
        }
    }
    s
}

fn verdict_section(r: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    if let Some(v) = r.validate {
        let verdict = v["verdict"].as_str().unwrap_or("?");
        let class = if verdict == "PASS" { "ok" } else { "bad" };
        s.push_str(&format!(
            "<h2>Validation</h2><p>Verdict: <span class=\"{class}\">{}</span></p>\n",
            escape(verdict)
        ));
    }
    if let Some(c) = r.compare {
        let changed = c["changed"].as_array().map_or(0, Vec::len);
        s.push_str(&format!(
            "<h2>Comparison with <code>{}</code></h2><p class=\"{}\">{changed} of {} cells changed significantly (Holm-corrected Fisher exact tests at α = {}).</p>\n",
            escape(c["old"].as_str().unwrap_or("?")),
            if changed == 0 { "ok" } else { "bad" },
            c["cells"],
            c["alpha"]
        ));
    }
    s
}

/// The whole `report.html` page.
pub fn report_html(r: &ReportInputs<'_>) -> String {
    let sweep = r.sweep;
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>driftsweep report: {0}</title><style>{STYLE}</style></head><body>\n<h1>driftsweep sweep <code>{0}</code></h1>\n",
        escape(&sweep.name)
    );
    s.push_str(&run_section(r));
    s.push_str(&verdict_section(r));
    let headline: Vec<&GridLimit> = r.limits.iter().filter(|l| l.headline).collect();
    s.push_str("<h2>Stability limits</h2><p>The smallest |value| along an axis at which the failure rate exceeds p_max (grid interpolation), in brackets the crossings of the Clopper–Pearson upper (conservative) and lower (optimistic) bounds. Headline: every other axis at its smallest |value| (its best sensor).</p>\n");
    s.push_str(&limits_table(sweep, &headline));
    if r.limits.len() > headline.len() {
        let all: Vec<&GridLimit> = r.limits.iter().collect();
        s.push_str(&format!(
            "<details><summary>Every slice ({} limits)</summary>{}</details>\n",
            all.len(),
            limits_table(sweep, &all)
        ));
    }
    s.push_str("<h2>Heatmaps</h2><p>Each panel: one cell per pair of values with its rate and n; axes in numeric order; red line: the failure-rate boundary p_max. Panels share the colour scale. Every failure-rate figure is shown; of the other quantities the figures of the first pair of axes, the rest are linked (<code>heatmaps/</code>, PNG and SVG).</p>\n");
    let first_pair = r.figures.first().map(|f| (f.x, f.y));
    for (k, metric) in METRICS.iter().enumerate() {
        let figs: Vec<&Figure> = r.figures.iter().filter(|f| f.metric.key == metric.key).collect();
        let open = if k == 0 { " open" } else { "" };
        s.push_str(&format!(
            "<details{open}><summary>{} ({} figures)</summary>\n",
            escape(metric.title),
            figs.len()
        ));
        let mut linked = Vec::new();
        for f in figs {
            let inline = k == 0 || Some((f.x, f.y)) == first_pair;
            match (inline, (r.figure_svg)(&f.stem)) {
                (true, Some(svg)) => s.push_str(&format!(
                    "<p>{}</p>{}\n",
                    escape(&f.stem),
                    img_data("image/svg+xml", &svg, &f.stem)
                )),
                _ => linked.push(format!("<a href=\"heatmaps/{0}.svg\">{0}</a>", escape(&f.stem))),
            }
        }
        if !linked.is_empty() {
            s.push_str(&format!("<p>More figures: {}</p>\n", linked.join(", ")));
        }
        s.push_str("</details>\n");
    }
    s.push_str(&lyapunov_section(r));
    s.push_str(&worst_section(r));
    s.push_str("</body></html>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }
}
