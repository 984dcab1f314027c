//! Run folders of sweeps (engine.md §5, §7): chunk files written as units finish (temporary name,
//! then rename, so a killed run loses at most the chunks in flight), resume, traces of selected
//! failures, manifests, and the final tables built by streaming the chunks of one or more
//! folders (shards) in unit order.
//!
//! Layout of a run folder: `manifest.json`, `chunks/chunk-NNNNNN.csv` (episode rows),
//! `chunks/chunk-NNNNNN.aux` (unit, wall time, Lyapunov window norms) and
//! `chunks/chunk-NNNNNN.sum` (their checksum, written last), `traces/unit-N.csv`, and
//! after finalisation `episodes.{csv,parquet}`, `cells.{csv,parquet}`, `timings.csv`.

use super::integrity::{check_chunk, chunk_checksum, ChunkProblem, PathKind};
use super::table::{row_csv, sanitize, write_csv, write_parquet, BatchedParquet, Kind, Schema, Value};
use crate::episode::Outcome;
use crate::metrics::LyapunovKind;
use crate::stats::{cell_stats, CellStats, EpisodeSummary, Rate};
use crate::sweep::{CellParams, Sweep, UnitResult};
use std::collections::BTreeSet;
use std::fs;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

pub const CHUNK_DIR: &str = "chunks";
pub const TRACE_DIR: &str = "traces";
pub const MANIFEST: &str = "manifest.json";

/// Every path a run writes into its folder (with the temporary names of the streamed tables),
/// checked before the first episode (issue 10: a folder named `episodes.csv` was found only
/// after every episode had run).
pub const OUTPUT_PATHS: &[(&str, PathKind)] = &[
    (MANIFEST, PathKind::File),
    ("manifest.json.tmp", PathKind::File),
    (CHUNK_DIR, PathKind::Folder),
    (TRACE_DIR, PathKind::Folder),
    ("episodes.csv", PathKind::File),
    ("episodes.csv.tmp", PathKind::File),
    ("episodes.parquet", PathKind::File),
    ("episodes.parquet.tmp", PathKind::File),
    ("cells.csv", PathKind::File),
    ("cells.parquet", PathKind::File),
    ("timings.csv", PathKind::File),
    ("timings.csv.tmp", PathKind::File),
    ("limits.json", PathKind::File),
    ("report.md", PathKind::File),
    ("report.html", PathKind::File),
    ("heatmaps", PathKind::Folder),
];

/// Which part of the units a run covers: u mod count = index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Number of units in this shard.
    pub fn units(&self, total: u64) -> u64 {
        if self.index >= total {
            0
        } else {
            (total - self.index).div_ceil(self.count)
        }
    }
}

/// Number of chunks of a shard.
pub fn chunk_count(sweep: &Sweep, shard: Shard) -> u64 {
    shard.units(sweep.units()).div_ceil(sweep.chunk_units)
}

/// The units of chunk `k` of a shard, in order.
pub fn chunk_units(sweep: &Sweep, shard: Shard, k: u64) -> Vec<u64> {
    let n = shard.units(sweep.units());
    let first = k * sweep.chunk_units;
    (first..(first + sweep.chunk_units).min(n))
        .map(|j| shard.index + j * shard.count)
        .collect()
}

fn io<T>(r: std::io::Result<T>, what: impl FnOnce() -> String) -> Result<T, String> {
    r.map_err(|e| format!("{}: {e}", what()))
}

/// Writes `contents` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), String> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    io(fs::write(&tmp, contents), || format!("writing {}", tmp.display()))?;
    io(fs::rename(&tmp, path), || {
        format!("renaming {} to {}", tmp.display(), path.display())
    })
}

/// The columns of `episodes.csv`.
pub fn episode_schema(sweep: &Sweep) -> Schema {
    let mut s = Schema::default();
    for name in ["unit", "cell", "replicate"] {
        s.push(name, Kind::U64);
    }
    s.push("scene", Kind::Str);
    for a in &sweep.axes {
        s.push(a.kind.name(), Kind::F64);
    }
    s.push("outcome", Kind::Str);
    s.push("failure", Kind::Bool);
    s.push("frames", Kind::U64);
    for name in [
        "end_time",
        "first_collision_time",
        "first_off_road_time",
        "max_off_road_m",
        "min_gap_m",
    ] {
        s.push(name, Kind::F64);
    }
    s.push("lane_changes", Kind::U64);
    s.push("divider_crossings_same_lane", Kind::U64);
    for c in ["eps_x", "eps_y", "eps_yaw"] {
        for stat in ["mean", "std", "max_abs"] {
            s.push(format!("{c}_{stat}"), Kind::F64);
        }
    }
    s.push("eps_norm_max", Kind::F64);
    s.push("heading_scale", Kind::F64);
    s.push("lyap_kind", Kind::Str);
    s.push("lyap_window_frames", Kind::U64);
    for name in [
        "eta_hat",
        "rho_bar_hat",
        "rho_p99",
        "eps_bar_hat",
        "frac_condition_violated",
        "entry_time",
        "contained_after_entry",
        "terminal_radius",
    ] {
        s.push(name, Kind::F64);
    }
    s.push("error", Kind::Str);
    s
}

/// One row of `episodes.csv`.
pub fn episode_row(sweep: &Sweep, r: &UnitResult) -> Vec<Value> {
    let params = sweep.cell(r.cell);
    let m = &r.metrics;
    let l = &r.lyapunov;
    let mut row = vec![
        Value::U64(r.unit),
        Value::U64(r.cell),
        Value::U64(r.replicate),
        Value::Str(sweep.scenes[r.scene].scene.name.clone()),
    ];
    row.extend(params.values.iter().map(|&v| Value::f(v)));
    row.push(Value::Str(m.outcome.name().to_string()));
    row.push(Value::Bool(m.outcome.is_failure()));
    row.push(Value::U64(m.frames as u64));
    row.extend([
        Value::f(m.end_time),
        Value::opt(m.first_collision_time),
        Value::opt(m.first_off_road_time),
        Value::f(m.max_off_road_m),
        Value::f(m.min_gap_m),
    ]);
    row.push(Value::U64(m.lane_changes as u64));
    row.push(Value::U64(m.divider_crossings_same_lane as u64));
    for s in [&m.eps_x, &m.eps_y, &m.eps_yaw] {
        row.extend([Value::f(s.mean), Value::f(s.std), Value::f(s.max_abs)]);
    }
    row.push(Value::f(m.eps_norm_max));
    row.push(Value::f(sweep.stats.lyapunov.heading_scale));
    row.push(Value::Str(l.kind.name().to_string()));
    row.push(Value::U64(l.window_frames as u64));
    row.extend([
        Value::f(l.eta_hat),
        Value::f(l.rho_bar_hat),
        Value::f(l.rho_p99),
        Value::f(l.eps_bar_hat),
        Value::f(l.frac_condition_violated),
        Value::opt(l.entry_time),
        Value::f(l.contained_after_entry),
        Value::f(l.terminal_radius),
    ]);
    row.push(Value::Str(r.error.as_deref().map(sanitize).unwrap_or_default()));
    row
}

/// The auxiliary line of a unit: `unit,wall_ms,norm norm ...`.
fn aux_line(r: &UnitResult) -> String {
    let norms: Vec<String> = r.lyapunov.norms.iter().map(|n| format!("{n}")).collect();
    format!("{},{},{}", r.unit, r.wall_ms, norms.join(" "))
}

fn chunk_path(dir: &Path, k: u64, ext: &str) -> PathBuf {
    dir.join(CHUNK_DIR).join(format!("chunk-{k:06}.{ext}"))
}

/// Writes chunk `k` of a run: traces of kept episodes, the aux file, then the episode rows
/// (whose presence marks the chunk as done).
pub fn write_chunk(dir: &Path, k: u64, sweep: &Sweep, results: &[UnitResult]) -> Result<(), String> {
    for r in results {
        if let Some(ep) = &r.episode {
            let path = dir.join(TRACE_DIR).join(format!("unit-{}.csv", r.unit));
            write_atomic(&path, super::trace_csv(ep).as_bytes())?;
        }
    }
    let aux: String = results.iter().map(|r| aux_line(r) + "\n").collect();
    write_atomic(&chunk_path(dir, k, "aux"), aux.as_bytes())?;
    let schema = episode_schema(sweep);
    let mut csv = schema.header() + "\n";
    for r in results {
        csv.push_str(&row_csv(&episode_row(sweep, r)));
        csv.push('\n');
    }
    write_atomic(&chunk_path(dir, k, "csv"), csv.as_bytes())?;
    // The checksum goes last: its presence marks the chunk as done.
    write_atomic(
        &chunk_path(dir, k, "sum"),
        format!("{}\n", chunk_checksum(&csv, &aux)).as_bytes(),
    )
}

/// Indices of every chunk with any file (rows, aux or checksum) in a run folder.
fn chunk_indices(dir: &Path) -> Result<BTreeSet<u64>, String> {
    let chunks = dir.join(CHUNK_DIR);
    let mut found = BTreeSet::new();
    if !chunks.exists() {
        return Ok(found);
    }
    for entry in io(fs::read_dir(&chunks), || format!("reading {}", chunks.display()))? {
        let entry = io(entry, || format!("reading {}", chunks.display()))?;
        let name = entry.file_name().to_string_lossy().to_string();
        if let Some(k) = name.strip_prefix("chunk-").and_then(|n| {
            [".csv", ".aux", ".sum"]
                .iter()
                .find_map(|ext| n.strip_suffix(ext))
                .and_then(|n| n.parse().ok())
        }) {
            found.insert(k);
        }
    }
    Ok(found)
}

/// A chunk's rows and aux lines, verified against its checksum. `Ok(Err(problem))` when the
/// chunk cannot be trusted; `Err` on an IO error other than a missing file.
fn read_chunk(dir: &Path, k: u64) -> Result<Result<(String, String), ChunkProblem>, String> {
    let read = |ext: &str| -> Result<Option<String>, String> {
        let path = chunk_path(dir, k, ext);
        match fs::read(&path) {
            Ok(bytes) => Ok(Some(String::from_utf8(bytes).unwrap_or_default())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!("reading {}: {e}", path.display())),
        }
    };
    let (csv, aux, sum) = (read("csv")?, read("aux")?, read("sum")?);
    let (Some(csv), Some(aux)) = (csv, aux) else {
        return Ok(Err(ChunkProblem::Incomplete));
    };
    Ok(check_chunk(&csv, &aux, sum.as_deref()).map(|()| (csv, aux)))
}

/// The chunks of a run folder that can be trusted, and those that cannot (with why).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChunkScan {
    pub good: BTreeSet<u64>,
    pub bad: Vec<(u64, ChunkProblem)>,
}

/// Verifies every chunk of a run folder against its checksum (resume reruns the bad ones).
pub fn scan_chunks(dir: &Path) -> Result<ChunkScan, String> {
    let mut scan = ChunkScan::default();
    for k in chunk_indices(dir)? {
        match read_chunk(dir, k)? {
            Ok(_) => {
                scan.good.insert(k);
            }
            Err(problem) => scan.bad.push((k, problem)),
        }
    }
    Ok(scan)
}

/// Removes every file of chunk `k` (before it is run again).
pub fn remove_chunk(dir: &Path, k: u64) -> Result<(), String> {
    for ext in ["sum", "csv", "aux"] {
        let path = chunk_path(dir, k, ext);
        match fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("removing {}: {e}", path.display())),
        }
    }
    Ok(())
}

/// The path of chunk `k`'s rows (for messages).
pub fn chunk_rows_path(dir: &Path, k: u64) -> PathBuf {
    chunk_path(dir, k, "csv")
}

/// Creates the folders of a run.
pub fn create_run_dir_guard(dir: &Path) -> Result<(), String> {
    create_writable_dir(dir)?;
    for d in [dir.join(CHUNK_DIR), dir.join(TRACE_DIR)] {
        io(fs::create_dir_all(&d), || format!("creating {}", d.display()))?;
    }
    Ok(())
}

/// Creates an output folder and proves it is writable, before any work is done.
pub fn create_writable_dir(dir: &Path) -> Result<(), String> {
    io(fs::create_dir_all(dir), || {
        format!("creating output folder {}", dir.display())
    })?;
    let probe = dir.join(".driftsweep-write-test");
    io(fs::write(&probe, b""), || {
        format!("output folder {} is not writable", dir.display())
    })?;
    let _ = fs::remove_file(probe);
    Ok(())
}

/// Reads a run folder's manifest.
pub fn read_manifest(dir: &Path) -> Result<serde_json::Value, String> {
    let path = dir.join(MANIFEST);
    let text = io(fs::read_to_string(&path), || format!("reading {}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The columns of `cells.csv`.
pub fn cells_schema(sweep: &Sweep) -> Schema {
    let mut s = Schema::default();
    s.push("cell", Kind::U64);
    s.push("scene", Kind::Str);
    for a in &sweep.axes {
        s.push(a.kind.name(), Kind::F64);
        if a.kind.is_yaw_rate() {
            s.push(format!("{}_degps", a.kind.name()), Kind::F64);
        }
    }
    s.push("n", Kind::U64);
    for o in Outcome::ALL {
        s.push(format!("n_{}", o.name()), Kind::U64);
    }
    for rate in ["failure", "collision", "off_road", "planner_starved"] {
        for col in ["rate", "wilson_lo", "wilson_hi", "cp_lo", "cp_hi"] {
            s.push(format!("{rate}_{col}"), Kind::F64);
        }
    }
    for c in ["eps_x", "eps_y", "eps_yaw"] {
        for stat in ["mean", "std", "max_abs"] {
            s.push(format!("{c}_{stat}"), Kind::F64);
        }
    }
    for name in [
        "eps_norm_max_median",
        "eps_norm_max_max",
        "terminal_radius_median",
        "terminal_radius_median_lo",
        "terminal_radius_median_hi",
        "terminal_radius_p95",
        "terminal_radius_p95_lo",
        "terminal_radius_p95_hi",
    ] {
        s.push(name, Kind::F64);
    }
    s.push("lyap_kind", Kind::Str);
    s.push("eta_hat_max", Kind::F64);
    s.push("rho_bar_hat_max", Kind::F64);
    s.push("heldout_radius", Kind::F64);
    for name in [
        "heldout_calibration_n",
        "heldout_n",
        "heldout_never_enter",
        "heldout_leave_after_entry",
    ] {
        s.push(name, Kind::U64);
    }
    for col in ["rate", "cp_lo", "cp_hi"] {
        s.push(format!("heldout_violation_{col}"), Kind::F64);
    }
    s
}

/// One row of `cells.csv`.
pub fn cells_row(sweep: &Sweep, params: &CellParams, st: &CellStats) -> Vec<Value> {
    let mut row = vec![
        Value::U64(params.cell),
        Value::Str(sweep.scenes[params.scene].scene.name.clone()),
    ];
    for (a, &v) in sweep.axes.iter().zip(&params.values) {
        row.push(Value::f(v));
        if a.kind.is_yaw_rate() {
            row.push(Value::f(v.to_degrees()));
        }
    }
    row.push(Value::U64(st.n));
    row.extend(st.outcome_counts.iter().map(|&c| Value::U64(c)));
    for r in [&st.failure, &st.collision, &st.off_road, &st.planner_starved] {
        row.extend(rate_values(r, true));
    }
    for c in 0..3 {
        row.extend([
            Value::f(st.eps_mean[c]),
            Value::f(st.eps_std[c]),
            Value::f(st.eps_max_abs[c]),
        ]);
    }
    row.extend([
        Value::f(st.eps_norm_max_median),
        Value::f(st.eps_norm_max_max),
        Value::f(st.terminal_radius_median.value),
        Value::f(st.terminal_radius_median.lo),
        Value::f(st.terminal_radius_median.hi),
        Value::f(st.terminal_radius_p95.value),
        Value::f(st.terminal_radius_p95.lo),
        Value::f(st.terminal_radius_p95.hi),
    ]);
    row.push(Value::Str(st.lyap_kind.name().to_string()));
    row.push(Value::f(st.eta_hat_max));
    row.push(Value::f(st.rho_bar_hat_max));
    row.push(Value::f(st.held_out.radius));
    row.extend([
        Value::U64(st.held_out.calibration_episodes as u64),
        Value::U64(st.held_out.held_out_episodes as u64),
        Value::U64(st.held_out.never_enter as u64),
        Value::U64(st.held_out.leave_after_entry as u64),
    ]);
    row.extend(rate_values(&st.held_out_violation, false));
    row
}

fn rate_values(r: &Rate, with_wilson: bool) -> Vec<Value> {
    let mut v = vec![Value::f(r.rate)];
    if with_wilson {
        v.extend([Value::f(r.wilson.lo), Value::f(r.wilson.hi)]);
    }
    v.extend([Value::f(r.clopper_pearson.lo), Value::f(r.clopper_pearson.hi)]);
    v
}

fn outcome_from_name(name: &str) -> Result<Outcome, String> {
    Outcome::ALL
        .into_iter()
        .find(|o| o.name() == name)
        .ok_or_else(|| format!("unknown outcome `{name}`"))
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
    eps: [[usize; 3]; 3],
    eps_norm_max: usize,
    lyap_kind: usize,
    window: usize,
    eta: usize,
    rho: usize,
    radius: usize,
}

impl SummaryColumns {
    fn new(s: &Schema) -> Self {
        let i = |n: &str| s.index(n).expect("the episode schema has every summary column");
        let eps = ["eps_x", "eps_y", "eps_yaw"].map(|c| ["mean", "std", "max_abs"].map(|st| i(&format!("{c}_{st}"))));
        SummaryColumns {
            unit: i("unit"),
            cell: i("cell"),
            replicate: i("replicate"),
            outcome: i("outcome"),
            eps,
            eps_norm_max: i("eps_norm_max"),
            lyap_kind: i("lyap_kind"),
            window: i("lyap_window_frames"),
            eta: i("eta_hat"),
            rho: i("rho_bar_hat"),
            radius: i("terminal_radius"),
        }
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
    fn open(dir: &Path) -> Result<Self, String> {
        let chunks: Vec<u64> = chunk_indices(dir)?.into_iter().collect();
        Ok(ChunkStream {
            dir: dir.to_path_buf(),
            chunks,
            next_chunk: 0,
            rows: Vec::new().into_iter(),
        })
    }

    /// The next (unit, episode row line, aux line), or None at the end.
    fn next(&mut self) -> Result<Option<(u64, String, String)>, String> {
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
                format!(
                    "chunk {} {}; rerun the sweep with --resume to recompute it",
                    csv_path.display(),
                    problem.describe()
                )
            })?;
            let lines: Vec<&str> = csv.lines().skip(1).collect();
            let aux_lines: Vec<&str> = aux.lines().collect();
            if lines.len() != aux_lines.len() {
                return Err(format!(
                    "{}: {} rows but {} aux lines",
                    csv_path.display(),
                    lines.len(),
                    aux_lines.len()
                ));
            }
            let mut rows = Vec::with_capacity(lines.len());
            for (l, a) in lines.iter().zip(&aux_lines) {
                let unit: u64 = l
                    .split(',')
                    .next()
                    .and_then(|u| u.parse().ok())
                    .ok_or_else(|| format!("{}: a row without a unit number", csv_path.display()))?;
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
const PARQUET_BATCH_ROWS: usize = 8192;

/// Builds `episodes.*`, `cells.*` and `timings.csv` in `out` from the chunks of `sources` (one
/// folder for a single run, one per shard for a merge), streaming units in order. Every unit
/// must be present exactly once.
pub fn finalize(out: &Path, sources: &[PathBuf], sweep: &Sweep) -> Result<FinalSummary, String> {
    let schema = episode_schema(sweep);
    let cols = SummaryColumns::new(&schema);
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
    let write_err = |e: std::io::Error| format!("writing {}: {e}", episodes_tmp.display());
    writeln!(episodes_csv, "{}", schema.header()).map_err(write_err)?;
    let parquet_tmp = out.join("episodes.parquet.tmp");
    let mut parquet = BatchedParquet::create(&parquet_tmp, &schema)?;
    // Streamed like the episode table, so that nothing held here grows with the episodes.
    let timings_tmp = out.join("timings.csv.tmp");
    let mut timings = BufWriter::new(io(fs::File::create(&timings_tmp), || {
        format!("creating {}", timings_tmp.display())
    })?);
    let timings_err = |e: std::io::Error| format!("writing {}: {e}", timings_tmp.display());
    writeln!(timings, "unit,wall_ms").map_err(timings_err)?;
    let cells_schema = cells_schema(sweep);
    let mut cell_rows: Vec<Vec<Value>> = Vec::new();
    let mut current_cell: Vec<EpisodeSummary> = Vec::new();
    let (mut failures, mut errors) = (0u64, 0u64);
    for expected in 0..total {
        // The smallest head is the next unit.
        let pick = heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.as_ref().map(|h| (h.0, i)))
            .min();
        let (unit, source) = match pick {
            Some(p) => p,
            None => {
                return Err(format!(
                    "unit {expected} is missing: no run folder produced it (of {total} units)"
                ))
            }
        };
        if unit != expected {
            return Err(if unit < expected {
                format!(
                    "unit {unit} appears more than once (again in {})",
                    sources[source].display()
                )
            } else {
                format!("unit {expected} is missing: no run folder produced it (of {total} units)")
            });
        }
        let (_, line, aux) = heads[source].take().expect("picked a present head");
        heads[source] = streams[source].next()?;
        let row = schema
            .parse(&line)
            .map_err(|e| format!("{}: unit {unit}: {e}", sources[source].display()))?;
        if get_u(&row, cols.unit) != unit || get_u(&row, cols.cell) != unit / sweep.replicates {
            return Err(format!(
                "{}: unit {unit}: the row does not belong to this sweep",
                sources[source].display()
            ));
        }
        writeln!(episodes_csv, "{line}").map_err(write_err)?;
        let mut aux_parts = aux.splitn(3, ',');
        let _ = aux_parts.next();
        let wall = aux_parts.next().unwrap_or("");
        let norms: Vec<f64> = aux_parts
            .next()
            .unwrap_or("")
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        writeln!(timings, "{unit},{wall}").map_err(timings_err)?;
        let outcome = outcome_from_name(get_s(&row, cols.outcome))?;
        failures += outcome.is_failure() as u64;
        errors += (outcome == Outcome::Error) as u64;
        current_cell.push(EpisodeSummary {
            replicate: get_u(&row, cols.replicate),
            outcome,
            eps: cols.eps.map(|c| c.map(|i| get_f(&row, i))),
            eps_norm_max: get_f(&row, cols.eps_norm_max),
            lyap_kind: kind_from_name(get_s(&row, cols.lyap_kind)),
            window_frames: get_u(&row, cols.window),
            eta_hat: get_f(&row, cols.eta),
            rho_bar_hat: get_f(&row, cols.rho),
            terminal_radius: get_f(&row, cols.radius),
            norms,
        });
        parquet.push(&row);
        if parquet.buffered() >= PARQUET_BATCH_ROWS {
            parquet.flush(&schema)?;
        }
        if (unit + 1) % sweep.replicates == 0 {
            let params = sweep.cell(unit / sweep.replicates);
            cell_rows.push(cells_row(sweep, &params, &cell_stats(&current_cell, sweep.stats.alpha)));
            current_cell.clear();
        }
    }
    if let Some((unit, i)) = heads.iter().enumerate().find_map(|(i, h)| h.as_ref().map(|h| (h.0, i))) {
        return Err(format!(
            "{}: unit {unit} is beyond the sweep's {total} units",
            sources[i].display()
        ));
    }
    parquet.finish(&schema)?;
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
    // Traces of the sources (shards) are gathered into the output folder.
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
    Ok(FinalSummary {
        units: total,
        cells: sweep.cells(),
        failures,
        errors,
    })
}

/// The episode row of one unit, read from a finalised run folder's `episodes.csv`.
pub fn episode_line(dir: &Path, unit: u64) -> Result<Option<String>, String> {
    let path = dir.join("episodes.csv");
    let f = io(fs::File::open(&path), || format!("reading {}", path.display()))?;
    let prefix = format!("{unit},");
    for line in BufReader::new(f).lines().skip(1) {
        let line = io(line, || format!("reading {}", path.display()))?;
        if line.starts_with(&prefix) {
            return Ok(Some(line));
        }
    }
    Ok(None)
}

/// Rebuilds the sweep of a results folder from its manifest alone (the sweep text and every
/// file it referenced are recorded there), and checks that it reproduces the recorded hash.
pub fn sweep_from_manifest(dir: &Path) -> Result<(Sweep, serde_json::Value), String> {
    let m = read_manifest(dir)?;
    let field = |k: &str| {
        m[k].as_str()
            .map(str::to_string)
            .ok_or_else(|| format!("{}: field `{k}` missing", dir.join(MANIFEST).display()))
    };
    let text = field("sweep_text")?;
    let file = field("sweep_file")?;
    let files: std::collections::BTreeMap<String, String> = m["referenced_files"]
        .as_object()
        .map(|o| {
            o.iter()
                .filter_map(|(k, v)| v.as_str().map(|t| (k.clone(), t.to_string())))
                .collect()
        })
        .unwrap_or_default();
    let resolver = |p: &str| {
        files
            .get(p)
            .cloned()
            .ok_or_else(|| format!("{p} is not recorded in the manifest"))
    };
    let sweep = Sweep::from_toml(&text, &file, &resolver).map_err(|e| e.to_string())?;
    if m["sweep_hash"].as_str() != Some(sweep.hash.as_str()) {
        return Err(format!(
            "{}: the recorded sweep does not reproduce its hash",
            dir.display()
        ));
    }
    Ok((sweep, m))
}

/// A finalised table read back: its schema and typed rows.
#[derive(Debug, Clone)]
pub struct TableData {
    pub schema: Schema,
    pub rows: Vec<Vec<Value>>,
}

impl TableData {
    /// The value of column `name` in row `i`.
    pub fn get(&self, i: usize, name: &str) -> Option<&Value> {
        self.schema.index(name).map(|j| &self.rows[i][j])
    }

    pub fn f64(&self, i: usize, name: &str) -> f64 {
        match self.get(i, name) {
            Some(Value::F64(v)) => *v,
            Some(Value::U64(v)) => *v as f64,
            _ => f64::NAN,
        }
    }

    pub fn str(&self, i: usize, name: &str) -> &str {
        match self.get(i, name) {
            Some(Value::Str(s)) => s,
            _ => "",
        }
    }
}

fn read_table(path: &Path, schema: Schema) -> Result<TableData, String> {
    let text = io(fs::read_to_string(path), || format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    if lines.next() != Some(schema.header().as_str()) {
        return Err(format!(
            "{}: the header does not match this sweep's columns",
            path.display()
        ));
    }
    let rows = lines
        .filter(|l| !l.is_empty())
        .enumerate()
        .map(|(i, l)| {
            schema
                .parse(l)
                .map_err(|e| format!("{}: row {}: {e}", path.display(), i + 1))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(TableData { schema, rows })
}

/// Reads `cells.csv` of a finalised results folder, with the sweep from its manifest.
pub fn read_cells(dir: &Path) -> Result<(Sweep, TableData), String> {
    let (sweep, _) = sweep_from_manifest(dir)?;
    let schema = cells_schema(&sweep);
    let t = read_table(&dir.join("cells.csv"), schema)?;
    Ok((sweep, t))
}

/// Reads `episodes.csv` of a finalised results folder (the whole table: for analysis of small
/// sweeps; large ones are better read from `episodes.parquet` with polars).
pub fn read_episodes(dir: &Path) -> Result<(Sweep, TableData), String> {
    let (sweep, _) = sweep_from_manifest(dir)?;
    let schema = episode_schema(&sweep);
    let t = read_table(&dir.join("episodes.csv"), schema)?;
    Ok((sweep, t))
}
