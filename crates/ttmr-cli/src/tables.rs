//! Parquet tables (docs/sweep.md, docs/scenario.md): `runs.parquet` beside `runs.csv` and, with
//! `[output] parquet = true`, `trajectory.parquet` beside `trajectory.csv`.
//!
//! Same columns, names and values as the CSV (floats bit for bit; an empty CSV cell is a null),
//! typed: `run` INT64, metrics and trajectory columns DOUBLE (nullable), a varied key INT64,
//! DOUBLE, BOOLEAN or UTF-8 string by its values, `error` a nullable string, `jackknifed`
//! BOOLEAN. One row group, uncompressed, written with the `parquet` crate's column writers (no
//! Arrow); the file's key-value metadata holds `ttmr.version`.
//!
//! Built with the CLI's default cargo feature `parquet`; without it, no Parquet is written.

use std::sync::Arc;

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::errors::ParquetError;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use ttmr_core::Record;

/// The values of one column.
pub enum Values {
    /// INT64, never null.
    Int(Vec<i64>),
    /// DOUBLE, null where `None`.
    Float(Vec<Option<f64>>),
    /// BOOLEAN, never null.
    Bool(Vec<bool>),
    /// UTF-8 string, null where `None`.
    Text(Vec<Option<String>>),
}

/// One named column.
pub struct Column {
    /// Its name (the CSV header's).
    pub name: String,
    /// Its values, one per row.
    pub values: Values,
}

/// The trajectory's columns: every record column as nullable DOUBLE (NaN, the CSV's empty cell,
/// is null).
pub fn trajectory(record: &Record) -> Vec<Column> {
    record
        .columns
        .iter()
        .zip(&record.data)
        .map(|(name, data)| Column {
            name: name.clone(),
            values: Values::Float(
                (0..record.len())
                    .map(|row| data.get(row).copied().filter(|v| !v.is_nan()))
                    .collect(),
            ),
        })
        .collect()
}

/// A Parquet file of `columns` (all of one length) as bytes.
pub fn to_bytes(columns: &[Column]) -> Result<Vec<u8>, ParquetError> {
    let fields = columns
        .iter()
        .map(|column| {
            let (physical, repetition, logical) = match column.values {
                Values::Int(_) => (Physical::INT64, Repetition::REQUIRED, None),
                Values::Float(_) => (Physical::DOUBLE, Repetition::OPTIONAL, None),
                Values::Bool(_) => (Physical::BOOLEAN, Repetition::REQUIRED, None),
                Values::Text(_) => (
                    Physical::BYTE_ARRAY,
                    Repetition::OPTIONAL,
                    Some(LogicalType::String),
                ),
            };
            Type::primitive_type_builder(&column.name, physical)
                .with_repetition(repetition)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let schema = Type::group_type_builder("ttmr")
        .with_fields(fields)
        .build()?;
    let properties = WriterProperties::builder()
        .set_created_by(format!("ttmr {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(Some(vec![KeyValue::new(
            "ttmr.version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        )]))
        .build();
    let mut bytes = Vec::new();
    let mut writer = SerializedFileWriter::new(&mut bytes, Arc::new(schema), Arc::new(properties))?;
    let mut group = writer.next_row_group()?;
    for column in columns {
        let Some(mut out) = group.next_column()? else {
            return Err(ParquetError::General(format!(
                "no column writer for {}",
                column.name
            )));
        };
        match &column.values {
            Values::Int(values) => {
                out.typed::<Int64Type>().write_batch(values, None, None)?;
            }
            Values::Bool(values) => {
                out.typed::<BoolType>().write_batch(values, None, None)?;
            }
            Values::Float(values) => {
                let (present, levels) = split(values, |v| *v);
                out.typed::<DoubleType>()
                    .write_batch(&present, Some(&levels), None)?;
            }
            Values::Text(values) => {
                let (present, levels) = split(values, |v| ByteArray::from(v.as_bytes().to_vec()));
                out.typed::<ByteArrayType>()
                    .write_batch(&present, Some(&levels), None)?;
            }
        }
        out.close()?;
    }
    group.close()?;
    writer.close()?;
    Ok(bytes)
}

/// The present values of a nullable column and its definition levels (1 present, 0 null).
fn split<T, U>(values: &[Option<T>], convert: impl Fn(&T) -> U) -> (Vec<U>, Vec<i16>) {
    let present = values.iter().flatten().map(convert).collect();
    let levels = values.iter().map(|v| i16::from(v.is_some())).collect();
    (present, levels)
}

/// The columns of a Parquet log for `ttmr fit` (docs/fit.md): every column by name, in the
/// file's order, as floats (DOUBLE, FLOAT and integer columns; a null is NaN), the columns
/// pandas adds for a DataFrame's index (`__index_level_0__`, …) left out. Uncompressed or
/// Snappy-compressed (what ttmr and pandas write); an error says why in words that follow
/// `cannot be read: `.
pub fn read_log(path: &std::path::Path) -> Result<ttmr_core::fit::LogColumns, String> {
    use parquet::basic::Compression;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    let data =
        crate::input::read_bytes(path, crate::input::Kind::Referenced).map_err(|e| e.describe())?;
    let reader = SerializedFileReader::new(bytes::Bytes::from(data))
        .map_err(|e| format!("it is not a Parquet file ({e})"))?;
    for group in reader.metadata().row_groups() {
        for column in group.columns() {
            let codec = column.compression();
            if !matches!(codec, Compression::UNCOMPRESSED | Compression::SNAPPY) {
                return Err(format!(
                    "column {} is compressed with {codec}, which ttmr does not read: write the \
                     log uncompressed or with Snappy (pandas: compression=\"snappy\")",
                    column.column_path()
                ));
            }
        }
    }
    let schema = reader.metadata().file_metadata().schema_descr_ptr();
    let root = schema.root_schema();
    if root.get_fields().iter().any(|f| !f.is_primitive()) {
        return Err("it has nested columns; a log has one flat column per signal".into());
    }
    let all: Vec<String> = root
        .get_fields()
        .iter()
        .map(|f| f.name().to_string())
        .collect();
    let kept: Vec<bool> = all
        .iter()
        .map(|n| !n.starts_with("__index_level_"))
        .collect();
    let names: Vec<String> = all
        .iter()
        .zip(&kept)
        .filter(|(_, &k)| k)
        .map(|(n, _)| n.clone())
        .collect();
    let rows = reader.metadata().file_metadata().num_rows().max(0) as usize;
    let mut columns = vec![Vec::with_capacity(rows); names.len()];
    let iter = reader
        .get_row_iter(None)
        .map_err(|e| format!("its rows cannot be read ({e})"))?;
    for (r, row) in iter.enumerate() {
        let row = row.map_err(|e| format!("row {r} cannot be read ({e})"))?;
        let mut j = 0;
        for ((name, field), &keep) in row.get_column_iter().zip(&kept) {
            if !keep {
                continue;
            }
            let value = match field {
                Field::Null => f64::NAN,
                Field::Double(v) => *v,
                Field::Float(v) => f64::from(*v),
                Field::Byte(v) => f64::from(*v),
                Field::Short(v) => f64::from(*v),
                Field::Int(v) => f64::from(*v),
                Field::Long(v) => *v as f64,
                Field::UByte(v) => f64::from(*v),
                Field::UShort(v) => f64::from(*v),
                Field::UInt(v) => f64::from(*v),
                Field::ULong(v) => *v as f64,
                other => {
                    return Err(format!(
                        "column {name}, row {r}: {other} is not a number (a log's columns are \
                         floats or integers)"
                    ))
                }
            };
            columns[j].push(value);
            j += 1;
        }
    }
    Ok((names, columns))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_reads_back_with_its_types_and_nulls() {
        use parquet::file::reader::{FileReader, SerializedFileReader};
        use parquet::record::Field;
        let bytes = to_bytes(&[
            Column {
                name: "run".into(),
                values: Values::Int(vec![0, 1]),
            },
            Column {
                name: "x".into(),
                values: Values::Float(vec![Some(0.1), None]),
            },
            Column {
                name: "error".into(),
                values: Values::Text(vec![None, Some("diverged, \"badly\"".into())]),
            },
            Column {
                name: "jackknifed".into(),
                values: Values::Bool(vec![false, true]),
            },
        ])
        .unwrap();
        assert_eq!(&bytes[..4], b"PAR1");
        assert_eq!(&bytes[bytes.len() - 4..], b"PAR1");
        let path = std::env::temp_dir().join(format!("ttmr-tables-{}.parquet", std::process::id()));
        std::fs::write(&path, &bytes).unwrap();
        let reader = SerializedFileReader::new(std::fs::File::open(&path).unwrap()).unwrap();
        let rows: Vec<Vec<(String, Field)>> = reader
            .get_row_iter(None)
            .unwrap()
            .map(|row| {
                row.unwrap()
                    .get_column_iter()
                    .map(|(name, field)| (name.clone(), field.clone()))
                    .collect()
            })
            .collect();
        std::fs::remove_file(&path).unwrap();
        let column = |name: &str| -> Vec<Field> {
            rows.iter()
                .map(|row| row.iter().find(|(n, _)| n == name).unwrap().1.clone())
                .collect()
        };
        assert_eq!(column("run"), [Field::Long(0), Field::Long(1)]);
        assert_eq!(column("x"), [Field::Double(0.1), Field::Null]);
        assert_eq!(
            column("error"),
            [Field::Null, Field::Str("diverged, \"badly\"".into())]
        );
        assert_eq!(
            column("jackknifed"),
            [Field::Bool(false), Field::Bool(true)]
        );
        let metadata = reader.metadata().file_metadata();
        let version = metadata.key_value_metadata().unwrap();
        assert_eq!(version[0].key, "ttmr.version");
    }
}
