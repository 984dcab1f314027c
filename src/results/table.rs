//! A small typed table, written as CSV (exact shortest round-trip floats, so that outputs are
//! byte-identical across runs) and as Parquet through polars (the only user of polars).

use polars::prelude::{Column, DataFrame, NamedFrom, ParquetWriter, PolarsError, Series, StatisticsOptions};
use std::io::Write;

/// Column types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    U64,
    F64,
    Str,
    Bool,
}

/// One value; `Null` is written as an empty CSV field.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    U64(u64),
    F64(f64),
    Str(String),
    Bool(bool),
    Null,
}

impl Value {
    /// A float, or Null when not finite.
    pub fn f(v: f64) -> Value {
        if v.is_finite() {
            Value::F64(v)
        } else {
            Value::Null
        }
    }

    pub fn opt(v: Option<f64>) -> Value {
        v.map_or(Value::Null, Value::f)
    }

    /// CSV text of the value. Strings are sanitised (no commas, quotes or newlines), so fields
    /// never need quoting.
    pub fn csv(&self) -> String {
        match self {
            Value::U64(v) => v.to_string(),
            Value::F64(v) => format!("{v}"),
            Value::Str(s) => sanitize(s),
            Value::Bool(b) => b.to_string(),
            Value::Null => String::new(),
        }
    }
}

/// Replaces characters that would need CSV quoting.
pub fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            ',' => ';',
            '"' => '\'',
            '\n' | '\r' => ' ',
            c => c,
        })
        .collect()
}

/// A schema: column names and kinds, in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Schema {
    pub columns: Vec<(String, Kind)>,
}

impl Schema {
    pub fn push(&mut self, name: impl Into<String>, kind: Kind) {
        self.columns.push((name.into(), kind));
    }

    pub fn header(&self) -> String {
        self.columns.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(",")
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.0 == name)
    }

    /// Parses one CSV line written by [`row_csv`] back into values.
    pub fn parse(&self, line: &str) -> Result<Vec<Value>, String> {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != self.columns.len() {
            return Err(format!("expected {} fields, got {}", self.columns.len(), fields.len()));
        }
        fields
            .iter()
            .zip(&self.columns)
            .map(|(f, (name, kind))| {
                if f.is_empty() && *kind != Kind::Str {
                    return Ok(Value::Null);
                }
                let bad = |e: String| format!("column {name}: `{f}`: {e}");
                Ok(match kind {
                    Kind::U64 => Value::U64(f.parse().map_err(|e: std::num::ParseIntError| bad(e.to_string()))?),
                    Kind::F64 => Value::F64(f.parse().map_err(|e: std::num::ParseFloatError| bad(e.to_string()))?),
                    Kind::Bool => Value::Bool(f.parse().map_err(|e: std::str::ParseBoolError| bad(e.to_string()))?),
                    Kind::Str => Value::Str(f.to_string()),
                })
            })
            .collect()
    }
}

/// One CSV line (without newline).
pub fn row_csv(row: &[Value]) -> String {
    row.iter().map(Value::csv).collect::<Vec<_>>().join(",")
}

/// A polars DataFrame of the rows (for Parquet).
pub fn data_frame(schema: &Schema, rows: &[Vec<Value>]) -> Result<DataFrame, PolarsError> {
    let mut cols: Vec<Column> = Vec::with_capacity(schema.columns.len());
    for (j, (name, kind)) in schema.columns.iter().enumerate() {
        let name = name.as_str().into();
        let series = match kind {
            Kind::U64 => {
                let v: Vec<Option<u64>> = rows
                    .iter()
                    .map(|r| if let Value::U64(x) = r[j] { Some(x) } else { None })
                    .collect();
                Series::new(name, v)
            }
            Kind::F64 => {
                let v: Vec<Option<f64>> = rows
                    .iter()
                    .map(|r| if let Value::F64(x) = r[j] { Some(x) } else { None })
                    .collect();
                Series::new(name, v)
            }
            Kind::Bool => {
                let v: Vec<Option<bool>> = rows
                    .iter()
                    .map(|r| if let Value::Bool(x) = r[j] { Some(x) } else { None })
                    .collect();
                Series::new(name, v)
            }
            Kind::Str => {
                let v: Vec<Option<String>> = rows
                    .iter()
                    .map(|r| {
                        if let Value::Str(x) = &r[j] {
                            Some(x.clone())
                        } else {
                            None
                        }
                    })
                    .collect();
                Series::new(name, v)
            }
        };
        cols.push(series.into());
    }
    DataFrame::new(cols)
}

/// Writes the rows as one Parquet file.
pub fn write_parquet(path: &std::path::Path, schema: &Schema, rows: &[Vec<Value>]) -> Result<(), String> {
    let mut df = data_frame(schema, rows).map_err(|e| e.to_string())?;
    let file = std::fs::File::create(path).map_err(|e| format!("creating {}: {e}", path.display()))?;
    ParquetWriter::new(file)
        .finish(&mut df)
        .map_err(|e| format!("writing {}: {e}", path.display()))?;
    Ok(())
}

/// A Parquet file written in batches, so that memory does not grow with the number of rows.
pub struct BatchedParquet {
    writer: Option<polars::io::parquet::write::BatchedWriter<std::fs::File>>,
    path: std::path::PathBuf,
}

impl BatchedParquet {
    pub fn create(path: &std::path::Path, schema: &Schema) -> Result<Self, String> {
        let empty = data_frame(schema, &[]).map_err(|e| e.to_string())?;
        let file = std::fs::File::create(path).map_err(|e| format!("creating {}: {e}", path.display()))?;
        // No column statistics: the writer keeps every row group's metadata until the footer,
        // and min/max statistics for ~70 columns per 1024-row group made that the one part of a
        // sweep's memory that grew with the number of episodes.
        let writer = ParquetWriter::new(file)
            .with_statistics(StatisticsOptions {
                min_value: false,
                max_value: false,
                distinct_count: false,
                null_count: false,
            })
            .set_parallel(false)
            .batched(empty.schema())
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
        Ok(BatchedParquet {
            writer: Some(writer),
            path: path.to_path_buf(),
        })
    }

    pub fn write(&mut self, schema: &Schema, rows: &[Vec<Value>]) -> Result<(), String> {
        if rows.is_empty() {
            return Ok(());
        }
        let df = data_frame(schema, rows).map_err(|e| e.to_string())?;
        let w = self.writer.as_mut().ok_or("writer already finished")?;
        w.write_batch(&df)
            .map_err(|e| format!("writing {}: {e}", self.path.display()))
    }

    pub fn finish(mut self) -> Result<(), String> {
        if let Some(w) = self.writer.take() {
            w.finish()
                .map_err(|e| format!("finishing {}: {e}", self.path.display()))?;
        }
        Ok(())
    }
}

/// Writes a whole CSV file (header + rows).
pub fn write_csv(path: &std::path::Path, schema: &Schema, rows: &[Vec<Value>]) -> Result<(), String> {
    let mut out =
        std::io::BufWriter::new(std::fs::File::create(path).map_err(|e| format!("creating {}: {e}", path.display()))?);
    writeln!(out, "{}", schema.header()).map_err(|e| e.to_string())?;
    for r in rows {
        writeln!(out, "{}", row_csv(r)).map_err(|e| e.to_string())?;
    }
    out.flush().map_err(|e| format!("writing {}: {e}", path.display()))
}
