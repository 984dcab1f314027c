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
            Value::F64(v) => super::decimal::f64_text(*v),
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
/// row group. The builders of a batch are made only once the previous batch is written, each
/// reserved for the rows the batch will hold (no doubling reallocations on the way).
pub struct BatchedParquet {
    writer: Option<polars::io::parquet::write::BatchedWriter<std::fs::File>>,
    path: std::path::PathBuf,
    /// The columns every row holds, as given to [`BatchedParquet::create`].
    schema: Schema,
    /// The builders of the current batch (empty until its first row).
    columns: Vec<ColumnBuilder>,
    rows: usize,
    /// Rows the next batch's builders reserve.
    reserve: usize,
}

enum ColumnBuilder {
    U64(PrimitiveChunkedBuilder<UInt64Type>),
    F64(PrimitiveChunkedBuilder<Float64Type>),
    Bool(BooleanChunkedBuilder),
    Str(StringChunkedBuilder),
}

fn column_builders(schema: &Schema, rows: usize) -> Vec<ColumnBuilder> {
    schema
        .columns
        .iter()
        .map(|(name, kind)| {
            let name = name.as_str().into();
            match kind {
                Kind::U64 => ColumnBuilder::U64(PrimitiveChunkedBuilder::new(name, rows)),
                Kind::F64 => ColumnBuilder::F64(PrimitiveChunkedBuilder::new(name, rows)),
                Kind::Bool => ColumnBuilder::Bool(BooleanChunkedBuilder::new(name, rows)),
                Kind::Str => ColumnBuilder::Str(StringChunkedBuilder::new(name, rows)),
            }
        })
        .collect()
}

impl BatchedParquet {
    /// A writer whose first batch reserves `reserve` rows (see [`BatchedParquet::reserve`]).
    pub fn create(path: &std::path::Path, schema: &Schema, reserve: usize) -> Result<Self, ResultsError> {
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
            schema: schema.clone(),
            columns: Vec::new(),
            rows: 0,
            reserve,
        })
    }

    /// Rows the builders of the next batch reserve (a batch may still grow beyond them).
    pub fn reserve(&mut self, rows: usize) {
        self.reserve = rows;
    }

    /// Appends one row (typed as the schema says; anything else is stored as null, as
    /// [`data_frame`] does).
    pub fn push(&mut self, row: &[Value]) {
        if self.columns.is_empty() {
            self.columns = column_builders(&self.schema, self.reserve.max(1));
        }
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
    pub fn flush(&mut self) -> Result<(), ResultsError> {
        if self.rows == 0 {
            return Ok(());
        }
        let done = std::mem::take(&mut self.columns);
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

    pub fn finish(mut self) -> Result<(), ResultsError> {
        self.flush()?;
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
        let mut writer = BatchedParquet::create(&path, &schema, 3).expect("create");
        for (i, row) in rows.iter().enumerate() {
            writer.push(row);
            if i == 3 {
                writer.flush().expect("a first row group");
            }
        }
        writer.finish().expect("finish");
        let read = ParquetReader::new(std::fs::File::open(&path).expect("open"))
            .finish()
            .expect("read");
        std::fs::remove_file(&path).ok();
        let expected = data_frame(&schema, &rows).expect("frame");
        assert!(read.equals_missing(&expected), "{read}\nvs\n{expected}");
    }

    #[test]
    fn batched_parquet_bytes_do_not_depend_on_the_rows_its_builders_reserve_issue15() {
        let mut schema = Schema::default();
        for (name, kind) in [("u", Kind::U64), ("f", Kind::F64), ("b", Kind::Bool), ("s", Kind::Str)] {
            schema.push(name, kind);
        }
        let row = |i: u64| {
            vec![
                Value::U64(i),
                Value::f(if i.is_multiple_of(5) { f64::NAN } else { i as f64 * 0.1 }),
                Value::Bool(i.is_multiple_of(3)),
                Value::Str(format!("s{}", i % 7)),
            ]
        };
        let write = |reserve: usize, tag: &str| {
            let path = std::env::temp_dir().join(format!("driftsweep-reserve-{tag}-{}.parquet", std::process::id()));
            let mut writer = BatchedParquet::create(&path, &schema, reserve).expect("create");
            for i in 0..1000u64 {
                writer.push(&row(i));
                if writer.buffered() >= 300 {
                    writer.flush().expect("a row group");
                    writer.reserve(reserve / 2);
                }
            }
            writer.finish().expect("finish");
            let bytes = std::fs::read(&path).expect("read");
            std::fs::remove_file(&path).ok();
            bytes
        };
        let grown = write(1, "grown");
        for (reserve, tag) in [(300, "exact"), (100, "short"), (5000, "long")] {
            assert!(
                write(reserve, tag) == grown,
                "reserving {reserve} rows changed the file"
            );
        }
    }
}
