//! A small typed table, written as CSV (exact shortest round-trip floats, so that outputs are
//! byte-identical across runs) and as Parquet through polars (the only user of polars).

use crate::results::error::io;
use crate::results::ResultsError;
use polars::prelude::{
    BooleanChunkedBuilder, ChunkedBuilder, Column, DataFrame, Float64Type, IntoSeries, NamedFrom, ParquetWriter,
    PolarsError, PrimitiveChunkedBuilder, Series, StatisticsOptions, StringChunkedBuilder, UInt64Type,
};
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
    pub fn parse(&self, line: &str) -> Result<Vec<Value>, ResultsError> {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != self.columns.len() {
            return Err(ResultsError::Malformed(format!(
                "expected {} fields, got {}",
                self.columns.len(),
                fields.len()
            )));
        }
        fields
            .iter()
            .zip(&self.columns)
            .map(|(f, (name, kind))| {
                if f.is_empty() && *kind != Kind::Str {
                    return Ok(Value::Null);
                }
                let bad = |e: String| ResultsError::Malformed(format!("column {name}: `{f}`: {e}"));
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
pub fn write_parquet(path: &std::path::Path, schema: &Schema, rows: &[Vec<Value>]) -> Result<(), ResultsError> {
    let mut df = data_frame(schema, rows).map_err(encode)?;
    let file = io(std::fs::File::create(path), || format!("creating {}", path.display()))?;
    ParquetWriter::new(file)
        .finish(&mut df)
        .map_err(|e| ResultsError::Encode(format!("writing {}: {e}", path.display())))?;
    Ok(())
}

/// A Parquet file written in batches, so that memory does not grow with the number of rows.
/// Rows are appended straight into typed column builders (8 bytes a number instead of a
/// 32-byte [`Value`] and a second copy when the batch is converted), and each batch becomes one
/// row group.
pub struct BatchedParquet {
    writer: Option<polars::io::parquet::write::BatchedWriter<std::fs::File>>,
    path: std::path::PathBuf,
    columns: Vec<ColumnBuilder>,
    rows: usize,
}

enum ColumnBuilder {
    U64(PrimitiveChunkedBuilder<UInt64Type>),
    F64(PrimitiveChunkedBuilder<Float64Type>),
    Bool(BooleanChunkedBuilder),
    Str(StringChunkedBuilder),
}

fn column_builders(schema: &Schema) -> Vec<ColumnBuilder> {
    schema
        .columns
        .iter()
        .map(|(name, kind)| {
            let name = name.as_str().into();
            match kind {
                Kind::U64 => ColumnBuilder::U64(PrimitiveChunkedBuilder::new(name, 1024)),
                Kind::F64 => ColumnBuilder::F64(PrimitiveChunkedBuilder::new(name, 1024)),
                Kind::Bool => ColumnBuilder::Bool(BooleanChunkedBuilder::new(name, 1024)),
                Kind::Str => ColumnBuilder::Str(StringChunkedBuilder::new(name, 1024)),
            }
        })
        .collect()
}

impl BatchedParquet {
    pub fn create(path: &std::path::Path, schema: &Schema) -> Result<Self, ResultsError> {
        let empty = data_frame(schema, &[]).map_err(encode)?;
        let file = io(std::fs::File::create(path), || format!("creating {}", path.display()))?;
        // No column statistics, one encoder thread: less state held until the footer.
        let writer = ParquetWriter::new(file)
            .with_statistics(StatisticsOptions {
                min_value: false,
                max_value: false,
                distinct_count: false,
                null_count: false,
            })
            .set_parallel(false)
            .batched(empty.schema())
            .map_err(|e| ResultsError::Encode(format!("writing {}: {e}", path.display())))?;
        Ok(BatchedParquet {
            writer: Some(writer),
            path: path.to_path_buf(),
            columns: column_builders(schema),
            rows: 0,
        })
    }

    /// Appends one row (typed as the schema says; anything else is stored as null, as
    /// [`data_frame`] does).
    pub fn push(&mut self, row: &[Value]) {
        for (builder, value) in self.columns.iter_mut().zip(row) {
            match (builder, value) {
                (ColumnBuilder::U64(b), Value::U64(x)) => b.append_value(*x),
                (ColumnBuilder::U64(b), _) => b.append_null(),
                (ColumnBuilder::F64(b), Value::F64(x)) => b.append_value(*x),
                (ColumnBuilder::F64(b), _) => b.append_null(),
                (ColumnBuilder::Bool(b), Value::Bool(x)) => b.append_value(*x),
                (ColumnBuilder::Bool(b), _) => b.append_null(),
                (ColumnBuilder::Str(b), Value::Str(x)) => b.append_value(x),
                (ColumnBuilder::Str(b), _) => b.append_null(),
            }
        }
        self.rows += 1;
    }

    /// Rows appended since the last row group was written.
    pub fn buffered(&self) -> usize {
        self.rows
    }

    /// Writes the buffered rows as one row group.
    pub fn flush(&mut self, schema: &Schema) -> Result<(), ResultsError> {
        if self.rows == 0 {
            return Ok(());
        }
        let done = std::mem::replace(&mut self.columns, column_builders(schema));
        self.rows = 0;
        let cols: Vec<Column> = done
            .into_iter()
            .map(|b| match b {
                ColumnBuilder::U64(b) => b.finish().into_series().into(),
                ColumnBuilder::F64(b) => b.finish().into_series().into(),
                ColumnBuilder::Bool(b) => b.finish().into_series().into(),
                ColumnBuilder::Str(b) => b.finish().into_series().into(),
            })
            .collect();
        let df = DataFrame::new(cols).map_err(encode)?;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| ResultsError::Encode("writer already finished".to_string()))?;
        w.write_batch(&df)
            .map_err(|e| ResultsError::Encode(format!("writing {}: {e}", self.path.display())))
    }

    pub fn finish(mut self, schema: &Schema) -> Result<(), ResultsError> {
        self.flush(schema)?;
        if let Some(w) = self.writer.take() {
            w.finish()
                .map_err(|e| ResultsError::Encode(format!("finishing {}: {e}", self.path.display())))?;
        }
        Ok(())
    }
}

/// Writes a whole CSV file (header + rows).
pub fn write_csv(path: &std::path::Path, schema: &Schema, rows: &[Vec<Value>]) -> Result<(), ResultsError> {
    let what = || format!("writing {}", path.display());
    let mut out = std::io::BufWriter::new(io(std::fs::File::create(path), || {
        format!("creating {}", path.display())
    })?);
    io(writeln!(out, "{}", schema.header()), what)?;
    for r in rows {
        io(writeln!(out, "{}", row_csv(r)), what)?;
    }
    io(out.flush(), what)
}

/// A polars error as [`ResultsError::Encode`].
fn encode(e: PolarsError) -> ResultsError {
    ResultsError::Encode(e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use polars::prelude::{ParquetReader, SerReader};

    #[test]
    fn batched_parquet_holds_the_rows_as_one_data_frame_would() {
        let mut schema = Schema::default();
        for (name, kind) in [("u", Kind::U64), ("f", Kind::F64), ("b", Kind::Bool), ("s", Kind::Str)] {
            schema.push(name, kind);
        }
        let rows: Vec<Vec<Value>> = (0..10u64)
            .map(|i| {
                vec![
                    if i % 3 == 0 { Value::Null } else { Value::U64(i) },
                    Value::f(if i % 4 == 0 { f64::NAN } else { i as f64 / 3.0 }),
                    if i % 5 == 0 {
                        Value::Null
                    } else {
                        Value::Bool(i % 2 == 0)
                    },
                    if i % 7 == 0 {
                        Value::Null
                    } else {
                        Value::Str(format!("r{i}"))
                    },
                ]
            })
            .collect();
        let path = std::env::temp_dir().join(format!("driftsweep-batched-{}.parquet", std::process::id()));
        let mut writer = BatchedParquet::create(&path, &schema).expect("create");
        for (i, row) in rows.iter().enumerate() {
            writer.push(row);
            if i == 3 {
                writer.flush(&schema).expect("a first row group");
            }
        }
        writer.finish(&schema).expect("finish");
        let read = ParquetReader::new(std::fs::File::open(&path).expect("open"))
            .finish()
            .expect("read");
        std::fs::remove_file(&path).ok();
        let expected = data_frame(&schema, &rows).expect("frame");
        assert!(read.equals_missing(&expected), "{read}\nvs\n{expected}");
    }
}
