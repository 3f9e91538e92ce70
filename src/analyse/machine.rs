//! The analysis tables for machines: a [`Table`]'s plain columns as Parquet, beside the CSV
//! of the same columns. Not here: what the columns are (see `stats`).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::ArrayRef;
use arrow_array::builder::{Float64Builder, StringBuilder, UInt64Builder};
use arrow_schema::{DataType, Field, Schema};

use super::stats::{Kind, Table, Value};
use crate::Result;
use crate::fsutil::{AtomicFile, ClosedFile, Overwrite};
use crate::replay::{TableFile, TableOptions};

/// The schema's `mfea-rl.table` tag: which table, in which version of its columns.
pub fn tag(table: &str) -> String {
    format!("analysis/{table}/1")
}

/// Writes `table`'s machine columns for `path`, tagged `tag`: complete, still to be moved into
/// place.
pub(crate) fn write_parquet(path: &Path, table: &Table, tag: &str) -> Result<ClosedFile> {
    let columns = table.machine();
    let fields: Vec<Field> = columns
        .iter()
        .map(|c| {
            let kind = match c.kind {
                Kind::Text => DataType::Utf8,
                Kind::Integer => DataType::UInt64,
                Kind::Real => DataType::Float64,
            };
            Field::new(&c.name, kind, true)
        })
        .collect();
    let schema = Schema::new(fields).with_metadata(HashMap::from([("mfea-rl.table".into(), tag.into())]));
    let arrays: Vec<ArrayRef> = columns
        .iter()
        .map(|c| -> ArrayRef {
            match c.kind {
                Kind::Text => {
                    let mut b = StringBuilder::new();
                    c.values.iter().for_each(|v| b.append_option(text(v)));
                    Arc::new(b.finish())
                }
                Kind::Integer => {
                    let mut b = UInt64Builder::new();
                    c.values.iter().for_each(|v| b.append_option(integer(v)));
                    Arc::new(b.finish())
                }
                Kind::Real => {
                    let mut b = Float64Builder::new();
                    c.values.iter().for_each(|v| b.append_option(real(v)));
                    Arc::new(b.finish())
                }
            }
        })
        .collect();
    let file = AtomicFile::create(path, Overwrite::Replace)?;
    let mut writer = TableFile::create(file, schema, &TableOptions::default())?;
    if !table.rows.is_empty() {
        writer.write(arrays)?;
    }
    writer.close()?.close()
}

fn text(value: &Value) -> Option<&str> {
    match value {
        Value::Text(t) => Some(t),
        _ => None,
    }
}

fn integer(value: &Value) -> Option<u64> {
    match value {
        Value::Integer(n) => Some(*n),
        _ => None,
    }
}

fn real(value: &Value) -> Option<f64> {
    match value {
        Value::Real(v) => Some(*v),
        _ => None,
    }
}
