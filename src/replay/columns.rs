//! Columns of our tables as any Parquet writer may hand them back. pandas, polars and pyarrow
//! rewrite `task` as plain or large strings or as a dictionary with other key types, integers at
//! other widths (and nullable integers as floats), so readers take each column by name and by
//! what it holds, and refuse, naming the column and its type, what cannot hold our values.
//!
//! Not here: what the tables mean (see `tables` and `schemas/`).

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type, UInt32Type,
    UInt64Type,
};
use arrow_array::{Array, ArrayRef, RecordBatch};
use arrow_schema::DataType;

/// A column of a batch by name, or why not.
pub(crate) fn column<'a>(batch: &'a RecordBatch, name: &str) -> Result<&'a ArrayRef, String> {
    batch.column_by_name(name).ok_or_else(|| format!("no column `{name}`"))
}

fn wrong(name: &str, column: &dyn Array, wanted: &str) -> String {
    format!("column `{name}` is {}, not {wanted}", column.data_type())
}

/// A text column's values, row by row (`None` for a null): plain, large or view strings, or a
/// dictionary of them under any key type.
pub(crate) fn texts(name: &str, column: &dyn Array) -> Result<Vec<Option<String>>, String> {
    if let Some(dictionary) = column.as_any_dictionary_opt() {
        let values = texts(name, dictionary.values().as_ref())?;
        let keys = dictionary.normalized_keys();
        return Ok((0..column.len())
            .map(|row| column.is_valid(row).then(|| values.get(keys[row]).cloned().flatten()).flatten())
            .collect());
    }
    let at = |row: usize, value: &str| column.is_valid(row).then(|| value.to_string());
    Ok(match column.data_type() {
        DataType::Utf8 => {
            column.as_string::<i32>().iter().enumerate().map(|(r, v)| v.and_then(|v| at(r, v))).collect()
        }
        DataType::LargeUtf8 => {
            column.as_string::<i64>().iter().enumerate().map(|(r, v)| v.and_then(|v| at(r, v))).collect()
        }
        DataType::Utf8View => {
            column.as_string_view().iter().enumerate().map(|(r, v)| v.and_then(|v| at(r, v))).collect()
        }
        _ => return Err(wrong(name, column, "a text column")),
    })
}

/// A whole-number column's values (`None` for a null) from any integer width, or from floats
/// that hold whole numbers (pandas' nullable integers, NaN for null); a value outside `u64` is
/// refused with its row.
pub(crate) fn naturals(name: &str, column: &dyn Array) -> Result<Vec<Option<u64>>, String> {
    let out_of_range = |row: usize, value: String| {
        format!("column `{name}` row {row} holds {value}, not a whole number of ours")
    };
    macro_rules! signed {
        ($t:ty) => {
            column
                .as_primitive::<$t>()
                .iter()
                .enumerate()
                .map(|(row, v)| {
                    v.map(|v| u64::try_from(v).map_err(|_| out_of_range(row, v.to_string()))).transpose()
                })
                .collect()
        };
    }
    macro_rules! floats {
        ($t:ty) => {
            column
                .as_primitive::<$t>()
                .iter()
                .enumerate()
                .map(|(row, v)| match v.map(f64::from) {
                    None => Ok(None),
                    Some(v) if v.is_nan() => Ok(None),
                    Some(v) if v.fract() == 0.0 && (0.0..18_446_744_073_709_551_616.0).contains(&v) => {
                        Ok(Some(v as u64))
                    }
                    Some(v) => Err(out_of_range(row, v.to_string())),
                })
                .collect()
        };
    }
    match column.data_type() {
        DataType::UInt8 => Ok(column.as_primitive::<UInt8Type>().iter().map(|v| v.map(u64::from)).collect()),
        DataType::UInt16 => {
            Ok(column.as_primitive::<UInt16Type>().iter().map(|v| v.map(u64::from)).collect())
        }
        DataType::UInt32 => {
            Ok(column.as_primitive::<UInt32Type>().iter().map(|v| v.map(u64::from)).collect())
        }
        DataType::UInt64 => Ok(column.as_primitive::<UInt64Type>().iter().collect()),
        DataType::Int8 => signed!(Int8Type),
        DataType::Int16 => signed!(Int16Type),
        DataType::Int32 => signed!(Int32Type),
        DataType::Int64 => signed!(Int64Type),
        DataType::Float32 => floats!(Float32Type),
        DataType::Float64 => floats!(Float64Type),
        _ => Err(wrong(name, column, "a whole-number column")),
    }
}

/// A number column's values (`None` for a null) from `f64` or `f32` (widened exactly).
pub(crate) fn numbers(name: &str, column: &dyn Array) -> Result<Vec<Option<f64>>, String> {
    match column.data_type() {
        DataType::Float64 => Ok(column.as_primitive::<Float64Type>().iter().collect()),
        DataType::Float32 => {
            Ok(column.as_primitive::<Float32Type>().iter().map(|v| v.map(f64::from)).collect())
        }
        _ => Err(wrong(name, column, "a number column")),
    }
}

/// The values of a column that must hold one in every row.
pub(crate) fn required<T>(name: &str, values: Vec<Option<T>>) -> Result<Vec<T>, String> {
    values
        .into_iter()
        .enumerate()
        .map(|(row, v)| v.ok_or_else(|| format!("column `{name}` row {row} is null")))
        .collect()
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use arrow_array::{
        DictionaryArray, Float64Array, Int64Array, LargeStringArray, StringArray, UInt32Array,
    };

    use super::*;

    #[test]
    fn text_and_whole_number_columns_are_read_as_any_writer_encodes_them() {
        let plain = StringArray::from(vec![Some("cartpole:A"), None]);
        let large = LargeStringArray::from(vec![Some("cartpole:A"), None]);
        let keys = arrow_array::Int8Array::from(vec![Some(0), None]);
        let dictionary = DictionaryArray::new(keys, Arc::new(StringArray::from(vec!["cartpole:A"])));
        for column in [&plain as &dyn Array, &large, &dictionary] {
            assert_eq!(texts("task", column).unwrap(), [Some("cartpole:A".to_string()), None]);
        }
        assert_eq!(naturals("g", &Int64Array::from(vec![7, 0])).unwrap(), [Some(7), Some(0)]);
        assert_eq!(
            naturals("g", &Float64Array::from(vec![Some(3.0), Some(f64::NAN)])).unwrap(),
            [Some(3), None]
        );
        assert_eq!(naturals("g", &UInt32Array::from(vec![5])).unwrap(), [Some(5)]);
        assert!(
            naturals("g", &Int64Array::from(vec![-1])).unwrap_err().contains("column `g` row 0 holds -1")
        );
        assert!(naturals("g", &Float64Array::from(vec![1.5])).is_err());
        assert!(
            texts("task", &Int64Array::from(vec![1]))
                .unwrap_err()
                .contains("column `task` is Int64, not a text column")
        );
    }
}
