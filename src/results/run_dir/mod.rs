//! Run folders of sweeps (engine.md §5, §7): chunk files written as units finish (temporary name,
//! then rename, so a killed run loses at most the chunks in flight), resume, traces of selected
//! failures, manifests, and the final tables built by streaming the chunks of one or more
//! folders (shards) in unit order.
//!
//! Layout of a run folder: `manifest.json`, `chunks/chunk-NNNNNN.csv` (episode rows),
//! `chunks/chunk-NNNNNN.aux` (unit, wall time, Lyapunov window norms) and
//! `chunks/chunk-NNNNNN.sum` (their checksum, written last), `traces/unit-N.csv`, and
//! after finalisation `episodes.{csv,parquet}`, `cells.{csv,parquet}`, `timings.csv`.
//!
//! Files: [`chunks`] (layout, shards, chunk files and their checksums, folders), [`manifest`]
//! (the typed manifest, written and read there only), [`schema`] (the columns and rows of `episodes.csv` and `cells.csv`), [`finalize`]
//! (streaming the chunks into the final tables), [`readers`] (reading finalised folders back),
//! [`run`] (the results-folder API: open, resume, run chunks, finalise, merge shards; the
//! manifest's status), [`replay`] (one unit rerun from the manifest).

mod chunks;
mod finalize;
mod manifest;
mod readers;
mod replay;
mod run;
mod scenario_columns;
mod schema;

pub use chunks::{
    chunk_count, chunk_rows_path, chunk_units, create_run_dir_guard, create_writable_dir, remove_chunk, scan_chunks,
    write_atomic, write_chunk, write_json, ChunkScan, Shard, ShardError, CHUNK_DIR, MANIFEST, OUTPUT_PATHS, TRACE_DIR,
};
pub use finalize::{finalize, FinalSummary};
pub use manifest::{
    read_manifest, Manifest, ManifestAxis, ManifestShard, ManifestStatistics, RunContext, RunSegment, RunState,
};
pub use readers::{episode_line, read_cells, sweep_from_manifest, TableData};
pub use replay::{replay_unit, Replayed, StoredRow};
pub use run::{lock_and_check, LoadedSweep, MergePlan, Notice, RunEnv, ShardMerge, SweepRun};
pub use schema::{cells_row, cells_schema, episode_row, episode_schema};
