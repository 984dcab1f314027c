//! Finalisation: the chunks of one folder (or of every shard) streamed in unit order into
//! `episodes.*`, `cells.*` and `timings.csv`.

use super::chunks::{chunk_indices, chunk_path, read_chunk, TRACE_DIR};
use super::schema::{cells_row, cells_schema, episode_schema};
use crate::episode::Outcome;
use crate::metrics::LyapunovKind;
use crate::results::error::{broken, io};
use crate::results::table::{write_csv, write_parquet, BatchedParquet, Schema, Value};
use crate::results::ResultsError;
use crate::stats::{cell_stats, EpisodeSummary};
use crate::sweep::Sweep;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

fn outcome_from_name(name: &str) -> Result<Outcome, ResultsError> {
    Outcome::ALL
        .into_iter()
        .find(|o| o.name() == name)
        .ok_or_else(|| broken(format!("unknown outcome `{name}`")))
}

fn kind_from_name(name: &str) -> LyapunovKind {
    match name {
        "terminal" => LyapunovKind::Terminal,
        "lane_keeping" => LyapunovKind::LaneKeeping,
        _ => LyapunovKind::None,
    }
}

/// Column positions needed to read episode summaries back.
struct SummaryColumns {
    unit: usize,
    cell: usize,
    replicate: usize,
    outcome: usize,
    failure: usize,
    lane_departures: usize,
    lane_departure_max_m: usize,
    eps: [[usize; 3]; 3],
    eps_norm_max: usize,
    lyap_kind: usize,
    window: usize,
    eta: usize,
    rho: usize,
    radius: usize,
}

impl SummaryColumns {
    fn new(s: &Schema) -> Result<Self, ResultsError> {
        let i = |n: &str| {
            s.index(n)
                .ok_or_else(|| broken(format!("the episode schema has no column {n} (a bug)")))
        };
        let mut eps = [[0; 3]; 3];
        for (row, c) in eps.iter_mut().zip(["eps_x", "eps_y", "eps_yaw"]) {
            for (slot, st) in row.iter_mut().zip(["mean", "std", "max_abs"]) {
                *slot = i(&format!("{c}_{st}"))?;
            }
        }
        Ok(SummaryColumns {
            unit: i("unit")?,
            cell: i("cell")?,
            replicate: i("replicate")?,
            outcome: i("outcome")?,
            failure: i("failure")?,
            lane_departures: i("lane_departures")?,
            lane_departure_max_m: i("lane_departure_max_m")?,
            eps,
            eps_norm_max: i("eps_norm_max")?,
            lyap_kind: i("lyap_kind")?,
            window: i("lyap_window_frames")?,
            eta: i("eta_hat")?,
            rho: i("rho_bar_hat")?,
            radius: i("terminal_radius")?,
        })
    }
}

fn get_u(row: &[Value], i: usize) -> u64 {
    if let Value::U64(v) = row[i] {
        v
    } else {
        0
    }
}

fn get_f(row: &[Value], i: usize) -> f64 {
    if let Value::F64(v) = row[i] {
        v
    } else {
        f64::NAN
    }
}

fn get_b(row: &[Value], i: usize) -> bool {
    matches!(row[i], Value::Bool(true))
}

fn get_s(row: &[Value], i: usize) -> &str {
    if let Value::Str(v) = &row[i] {
        v
    } else {
        ""
    }
}

/// Reads the units of one run folder in order, chunk by chunk.
struct ChunkStream {
    dir: PathBuf,
    chunks: Vec<u64>,
    next_chunk: usize,
    rows: std::vec::IntoIter<(u64, String, String)>,
}

impl ChunkStream {
    fn open(dir: &Path) -> Result<Self, ResultsError> {
        let chunks: Vec<u64> = chunk_indices(dir)?.into_iter().collect();
        Ok(ChunkStream {
            dir: dir.to_path_buf(),
            chunks,
            next_chunk: 0,
            rows: Vec::new().into_iter(),
        })
    }

    /// The next (unit, episode row line, aux line), or None at the end.
    fn next(&mut self) -> Result<Option<(u64, String, String)>, ResultsError> {
        loop {
            if let Some(r) = self.rows.next() {
                return Ok(Some(r));
            }
            let Some(&k) = self.chunks.get(self.next_chunk) else {
                return Ok(None);
            };
            self.next_chunk += 1;
            let csv_path = chunk_path(&self.dir, k, "csv");
            let (csv, aux) = read_chunk(&self.dir, k)?.map_err(|problem| {
                broken(format!(
                    "chunk {} {}; rerun the sweep with --resume to recompute it",
                    csv_path.display(),
                    problem.describe()
                ))
            })?;
            let lines: Vec<&str> = csv.lines().skip(1).collect();
            let aux_lines: Vec<&str> = aux.lines().collect();
            if lines.len() != aux_lines.len() {
                return Err(broken(format!(
                    "{}: {} rows but {} aux lines",
                    csv_path.display(),
                    lines.len(),
                    aux_lines.len()
                )));
            }
            let mut rows = Vec::with_capacity(lines.len());
            for (l, a) in lines.iter().zip(&aux_lines) {
                let unit: u64 = l
                    .split(',')
                    .next()
                    .and_then(|u| u.parse().ok())
                    .ok_or_else(|| broken(format!("{}: a row without a unit number", csv_path.display())))?;
                rows.push((unit, l.to_string(), a.to_string()));
            }
            self.rows = rows.into_iter();
        }
    }
}

/// What finalisation wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalSummary {
    pub units: u64,
    pub cells: u64,
    pub failures: u64,
    pub errors: u64,
}

/// Rows per Parquet row group of the episode table. polars' writer keeps state for every row
/// group until the footer, and a buffered row costs ~0.6 KB in column builders: finalising a
/// 10^5-episode folder peaked at 23.9 MiB with 2048 rows, 22.1 with 4096 and 21.1 with 8192.
/// The row groups are part of the file's bytes; each group's builders reserve its rows
/// ([`BatchedParquet::reserve`]), which does not change them.
const PARQUET_BATCH_ROWS: usize = 8192;

/// Builds `episodes.*`, `cells.*` and `timings.csv` in `out` from the chunks of `sources` (one
/// folder for a single run, one per shard for a merge), streaming units in order. Every unit
/// must be present exactly once.
pub fn finalize(out: &Path, sources: &[PathBuf], sweep: &Sweep) -> Result<FinalSummary, ResultsError> {
    let schema = episode_schema(sweep);
    let cols = SummaryColumns::new(&schema)?;
    let total = sweep.units();
    let mut streams: Vec<ChunkStream> = sources.iter().map(|d| ChunkStream::open(d)).collect::<Result<_, _>>()?;
    let mut heads: Vec<Option<(u64, String, String)>> = Vec::with_capacity(streams.len());
    for s in streams.iter_mut() {
        heads.push(s.next()?);
    }
    let episodes_tmp = out.join("episodes.csv.tmp");
    let mut episodes_csv = BufWriter::new(io(fs::File::create(&episodes_tmp), || {
        format!("creating {}", episodes_tmp.display())
    })?);
    let write_err = |error: std::io::Error| ResultsError::Io {
        what: format!("writing {}", episodes_tmp.display()),
        error,
    };
    writeln!(episodes_csv, "{}", schema.header()).map_err(write_err)?;
    let parquet_tmp = out.join("episodes.parquet.tmp");
    let group_rows = |written: u64| PARQUET_BATCH_ROWS.min((total - written).try_into().unwrap_or(usize::MAX));
    let mut parquet = BatchedParquet::create(&parquet_tmp, &schema, group_rows(0))?;
    // Streamed like the episode table, so that nothing held here grows with the episodes.
    let timings_tmp = out.join("timings.csv.tmp");
    let mut timings = BufWriter::new(io(fs::File::create(&timings_tmp), || {
        format!("creating {}", timings_tmp.display())
    })?);
    let timings_err = |error: std::io::Error| ResultsError::Io {
        what: format!("writing {}", timings_tmp.display()),
        error,
    };
    writeln!(timings, "unit,wall_ms").map_err(timings_err)?;
    let cells_schema = cells_schema(sweep);
    let mut cell_rows: Vec<Vec<Value>> = Vec::new();
    let mut current_cell: Vec<EpisodeSummary> = Vec::new();
    // Scenario families: the control columns of each row, tallied per cell.
    let control_cols = (schema.index("failure"), schema.index("infeasible_scenario"));
    let new_tally = || crate::sweep::scenario_runs::ControlTally {
        infeasible_counts: sweep.failure.infeasible_scenario,
        ..Default::default()
    };
    let mut tally = new_tally();
    let (mut failures, mut errors) = (0u64, 0u64);
    for expected in 0..total {
        let (unit, source) = next_unit(&heads, sources, expected, total)?;
        let Some((_, line, aux)) = heads[source].take() else {
            return Err(broken(format!(
                "{}: unit {unit}: no row to read",
                sources[source].display()
            )));
        };
        heads[source] = streams[source].next()?;
        let row = schema
            .parse(&line)
            .map_err(|e| broken(format!("{}: unit {unit}: {e}", sources[source].display())))?;
        if get_u(&row, cols.unit) != unit || get_u(&row, cols.cell) != unit / sweep.replicates {
            return Err(broken(format!(
                "{}: unit {unit}: the row does not belong to this sweep",
                sources[source].display()
            )));
        }
        writeln!(episodes_csv, "{line}").map_err(write_err)?;
        let (wall, norms) = split_aux(&aux);
        writeln!(timings, "{unit},{wall}").map_err(timings_err)?;
        let summary = episode_summary(&row, &cols, norms)?;
        failures += summary.failure as u64;
        errors += (summary.outcome == Outcome::Error) as u64;
        current_cell.push(summary);
        if let (Some(f), Some(i)) = control_cols {
            tally.add(get_b(&row, f), get_b(&row, i));
        }
        parquet.push(&row);
        if parquet.buffered() >= PARQUET_BATCH_ROWS {
            parquet.flush()?;
            parquet.reserve(group_rows(unit + 1));
        }
        if (unit + 1) % sweep.replicates == 0 {
            let params = sweep.cell(unit / sweep.replicates);
            let mut cell_row = cells_row(sweep, &params, &cell_stats(&current_cell, sweep.stats.alpha));
            if control_cols.1.is_some() {
                cell_row.extend(super::scenario_columns::control_tally_values(&tally, sweep.stats.alpha));
            }
            cell_rows.push(cell_row);
            current_cell.clear();
            tally = new_tally();
        }
    }
    if let Some((unit, i)) = heads.iter().enumerate().find_map(|(i, h)| h.as_ref().map(|h| (h.0, i))) {
        return Err(broken(format!(
            "{}: unit {unit} is beyond the sweep's {total} units",
            sources[i].display()
        )));
    }
    parquet.finish()?;
    episodes_csv.flush().map_err(write_err)?;
    drop(episodes_csv);
    io(fs::rename(&episodes_tmp, out.join("episodes.csv")), || {
        "renaming episodes.csv".to_string()
    })?;
    io(fs::rename(&parquet_tmp, out.join("episodes.parquet")), || {
        "renaming episodes.parquet".to_string()
    })?;
    write_csv(&out.join("cells.csv"), &cells_schema, &cell_rows)?;
    write_parquet(&out.join("cells.parquet"), &cells_schema, &cell_rows)?;
    timings.flush().map_err(timings_err)?;
    drop(timings);
    io(fs::rename(&timings_tmp, out.join("timings.csv")), || {
        "renaming timings.csv".to_string()
    })?;
    gather_traces(out, sources)?;
    Ok(FinalSummary {
        units: total,
        cells: sweep.cells(),
        failures,
        errors,
    })
}

/// The next unit to write: the smallest of the sources' heads, which must be `expected`.
/// Returns (unit, index of its source).
fn next_unit(
    heads: &[Option<(u64, String, String)>],
    sources: &[PathBuf],
    expected: u64,
    total: u64,
) -> Result<(u64, usize), ResultsError> {
    // The smallest head is the next unit.
    let pick = heads
        .iter()
        .enumerate()
        .filter_map(|(i, h)| h.as_ref().map(|h| (h.0, i)))
        .min();
    let (unit, source) = match pick {
        Some(p) => p,
        None => {
            return Err(broken(format!(
                "unit {expected} is missing: no run folder produced it (of {total} units)"
            )))
        }
    };
    if unit != expected {
        return Err(broken(if unit < expected {
            format!(
                "unit {unit} appears more than once (again in {})",
                sources[source].display()
            )
        } else {
            format!("unit {expected} is missing: no run folder produced it (of {total} units)")
        }));
    }
    Ok((unit, source))
}

/// A chunk row's auxiliary part (`unit,wall_ms,norms...`): the wall time as written and the
/// per-frame error norms.
fn split_aux(aux: &str) -> (&str, Vec<f64>) {
    let mut aux_parts = aux.splitn(3, ',');
    let _ = aux_parts.next();
    let wall = aux_parts.next().unwrap_or("");
    let norms: Vec<f64> = aux_parts
        .next()
        .unwrap_or("")
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    (wall, norms)
}

/// The episode summary read back from an episode-table row and its error norms.
fn episode_summary(row: &[Value], cols: &SummaryColumns, norms: Vec<f64>) -> Result<EpisodeSummary, ResultsError> {
    let outcome = outcome_from_name(get_s(row, cols.outcome))?;
    let failure = get_b(row, cols.failure);
    Ok(EpisodeSummary {
        replicate: get_u(row, cols.replicate),
        outcome,
        failure,
        lane_departures: get_u(row, cols.lane_departures),
        lane_departure_max_m: get_f(row, cols.lane_departure_max_m),
        eps: cols.eps.map(|c| c.map(|i| get_f(row, i))),
        eps_norm_max: get_f(row, cols.eps_norm_max),
        lyap_kind: kind_from_name(get_s(row, cols.lyap_kind)),
        window_frames: get_u(row, cols.window),
        eta_hat: get_f(row, cols.eta),
        rho_bar_hat: get_f(row, cols.rho),
        terminal_radius: get_f(row, cols.radius),
        norms,
    })
}

/// Traces of the sources (shards) are gathered into the output folder.
fn gather_traces(out: &Path, sources: &[PathBuf]) -> Result<(), ResultsError> {
    let out_traces = out.join(TRACE_DIR);
    io(fs::create_dir_all(&out_traces), || {
        format!("creating {}", out_traces.display())
    })?;
    for src in sources {
        let traces = src.join(TRACE_DIR);
        if traces.exists() && traces != out_traces {
            for entry in io(fs::read_dir(&traces), || format!("reading {}", traces.display()))? {
                let entry = io(entry, || format!("reading {}", traces.display()))?;
                let dest = out_traces.join(entry.file_name());
                io(fs::copy(entry.path(), &dest), || {
                    format!("copying {}", entry.path().display())
                })?;
            }
        }
    }
    Ok(())
}
