//! A table of named columns written as one uncompressed Parquet file with the parquet crate's
//! column writers (no arrow): integers, floats, strings, and fixed-length lists of floats or
//! variable lists of strings (Parquet's three-level LIST, as pyarrow and pandas read it).

use parquet::basic::{ConvertedType, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{ByteArray, ByteArrayType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use std::path::Path;
use std::sync::Arc;

/// One column's values, one entry per row.
pub enum Column {
    /// INT64.
    I64(Vec<i64>),
    /// FLOAT.
    F32(Vec<f32>),
    /// UTF-8 strings.
    Str(Vec<String>),
    /// A list of FLOAT per row.
    ListF32(Vec<Vec<f32>>),
    /// A list of UTF-8 strings per row.
    ListStr(Vec<Vec<String>>),
}

impl Column {
    fn rows(&self) -> usize {
        match self {
            Column::I64(v) => v.len(),
            Column::F32(v) => v.len(),
            Column::Str(v) => v.len(),
            Column::ListF32(v) => v.len(),
            Column::ListStr(v) => v.len(),
        }
    }

    fn schema(&self, name: &str) -> parquet::errors::Result<Type> {
        let leaf = |name: &str, physical: Physical, rep: Repetition| {
            let b = Type::primitive_type_builder(name, physical).with_repetition(rep);
            if physical == Physical::BYTE_ARRAY {
                b.with_logical_type(Some(LogicalType::String)).build()
            } else {
                b.build()
            }
        };
        let list = |physical: Physical| -> parquet::errors::Result<Type> {
            let element = leaf("element", physical, Repetition::REQUIRED)?;
            let repeated = Type::group_type_builder("list").with_repetition(Repetition::REPEATED).with_fields(vec![Arc::new(element)]).build()?;
            Type::group_type_builder(name)
                .with_repetition(Repetition::REQUIRED)
                .with_converted_type(ConvertedType::LIST)
                .with_logical_type(Some(LogicalType::List))
                .with_fields(vec![Arc::new(repeated)])
                .build()
        };
        match self {
            Column::I64(_) => leaf(name, Physical::INT64, Repetition::REQUIRED),
            Column::F32(_) => leaf(name, Physical::FLOAT, Repetition::REQUIRED),
            Column::Str(_) => leaf(name, Physical::BYTE_ARRAY, Repetition::REQUIRED),
            Column::ListF32(_) => list(Physical::FLOAT),
            Column::ListStr(_) => list(Physical::BYTE_ARRAY),
        }
    }
}

/// Repetition and definition levels of a required list of required elements, one list per row
/// (an empty list: one null entry at definition level 0).
fn levels<T: Clone>(rows: &[Vec<T>]) -> (Vec<T>, Vec<i16>, Vec<i16>) {
    let (mut values, mut def, mut rep) = (Vec::new(), Vec::new(), Vec::new());
    for row in rows {
        if row.is_empty() {
            def.push(0);
            rep.push(0);
        }
        for (i, v) in row.iter().enumerate() {
            values.push(v.clone());
            def.push(1);
            rep.push(if i == 0 { 0 } else { 1 });
        }
    }
    (values, def, rep)
}

/// Writes `columns` (all of one length) to `path` as one row group, with `metadata` as the
/// file's key-value metadata.
pub fn write(path: &Path, columns: &[(&str, Column)], metadata: Vec<(String, String)>) -> parquet::errors::Result<()> {
    let rows = columns.first().map_or(0, |(_, c)| c.rows());
    if let Some((name, _)) = columns.iter().find(|(_, c)| c.rows() != rows) {
        return Err(parquet::errors::ParquetError::General(format!("column {name} has another number of rows than the first")));
    }
    let fields = columns.iter().map(|(n, c)| c.schema(n).map(Arc::new)).collect::<parquet::errors::Result<Vec<_>>>()?;
    let schema = Arc::new(Type::group_type_builder("schema").with_fields(fields).build()?);
    let kv = metadata.into_iter().map(|(k, v)| KeyValue::new(k, v)).collect();
    let props = Arc::new(WriterProperties::builder().set_key_value_metadata(Some(kv)).set_created_by("cutbench".into()).build());
    let file = std::fs::File::create(path)?;
    let mut writer = SerializedFileWriter::new(file, schema, props)?;
    let mut group = writer.next_row_group()?;
    for (_, column) in columns {
        let mut w = group.next_column()?.ok_or_else(|| parquet::errors::ParquetError::General("fewer column writers than columns".into()))?;
        let bytes = |v: &[String]| v.iter().map(|s| ByteArray::from(s.as_str())).collect::<Vec<_>>();
        match column {
            Column::I64(v) => w.typed::<Int64Type>().write_batch(v, None, None).map(|_| ())?,
            Column::F32(v) => w.typed::<FloatType>().write_batch(v, None, None).map(|_| ())?,
            Column::Str(v) => w.typed::<ByteArrayType>().write_batch(&bytes(v), None, None).map(|_| ())?,
            Column::ListF32(v) => {
                let (values, def, rep) = levels(v);
                w.typed::<FloatType>().write_batch(&values, Some(&def), Some(&rep)).map(|_| ())?
            }
            Column::ListStr(v) => {
                let (values, def, rep) = levels(v);
                w.typed::<ByteArrayType>().write_batch(&bytes(&values), Some(&def), Some(&rep)).map(|_| ())?
            }
        }
        w.close()?;
    }
    group.close()?;
    writer.close()?;
    Ok(())
}
