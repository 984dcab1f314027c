//! Reading finalised run folders back: one episode row, the sweep from the manifest, tables.

use super::chunks::MANIFEST;
use super::manifest::Manifest;
use super::schema::cells_schema;
use crate::results::error::read_input;
use crate::results::table::{Schema, Value};
use crate::results::ResultsError;
use crate::sweep::Sweep;
use std::fs;
use std::io::{BufRead, BufReader};
use std::path::Path;

/// The episode row of one unit, read from a finalised run folder's `episodes.csv`.
pub fn episode_line(dir: &Path, unit: u64) -> Result<Option<String>, ResultsError> {
    let path = dir.join("episodes.csv");
    let f = read_input(fs::File::open(&path), || format!("reading {}", path.display()))?;
    let prefix = format!("{unit},");
    for line in BufReader::new(f).lines().skip(1) {
        let line = read_input(line, || format!("reading {}", path.display()))?;
        if line.starts_with(&prefix) {
            return Ok(Some(line));
        }
    }
    Ok(None)
}

/// Rebuilds the sweep of a results folder from its manifest alone (the sweep text and every
/// file it referenced are recorded there), and checks that it reproduces the recorded hash.
pub fn sweep_from_manifest(dir: &Path) -> Result<(Sweep, Manifest), ResultsError> {
    let m = Manifest::read(dir)?;
    for (key, value) in [("sweep_text", &m.sweep_text), ("sweep_file", &m.sweep_file)] {
        if value.is_empty() {
            return Err(ResultsError::Malformed(format!(
                "{}: field `{key}` missing",
                dir.join(MANIFEST).display()
            )));
        }
    }
    let resolver = |p: &str| {
        m.referenced_files
            .get(p)
            .cloned()
            .ok_or_else(|| crate::sweep::ResolveError::new(format!("{p} is not recorded in the manifest")))
    };
    let sweep = Sweep::from_toml(&m.sweep_text, &m.sweep_file, &resolver)?;
    if !m.is_run_of(&sweep) {
        return Err(ResultsError::Malformed(format!(
            "{}: the recorded sweep does not reproduce its hash",
            dir.display()
        )));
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

fn read_table(path: &Path, schema: Schema) -> Result<TableData, ResultsError> {
    let text = read_input(fs::read_to_string(path), || format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    if lines.next() != Some(schema.header().as_str()) {
        return Err(ResultsError::Malformed(format!(
            "{}: the header does not match this sweep's columns",
            path.display()
        )));
    }
    let rows = lines
        .filter(|l| !l.is_empty())
        .enumerate()
        .map(|(i, l)| {
            schema
                .parse(l)
                .map_err(|e| ResultsError::Malformed(format!("{}: row {}: {e}", path.display(), i + 1)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(TableData { schema, rows })
}

/// Reads `cells.csv` of a finalised results folder, with the sweep from its manifest.
pub fn read_cells(dir: &Path) -> Result<(Sweep, TableData), ResultsError> {
    let (sweep, _) = sweep_from_manifest(dir)?;
    let schema = cells_schema(&sweep);
    let t = read_table(&dir.join("cells.csv"), schema)?;
    Ok((sweep, t))
}
