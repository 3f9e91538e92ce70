//! Where in a pipeline file a value is, and what is wrong with it: byte offsets become
//! `file line N` errors, and each kind of value (counts, ranges, choices, layer widths) has one
//! checker that says the rule it breaks.
//!
//! Not here: which keys exist (see the families: `evolution`, `network`, `gradient`, `hybrid`),
//! or tasks (see `tasks`).

use std::path::Path;

use toml::Spanned;

use crate::learn::gradient::TargetUpdate;
use crate::policy::MAX_LAYER_WIDTH;
use crate::{Error, Result};

/// Turns byte offsets into `file line N` messages.
pub(super) struct Locator<'a> {
    pub path: &'a Path,
    pub source: &'a str,
}

impl Locator<'_> {
    pub(crate) fn line_of(&self, offset: usize) -> usize {
        self.source[..offset.min(self.source.len())].matches('\n').count() + 1
    }

    /// A TOML or serde error at `offset`, with the line's text as the parser saw it.
    pub(crate) fn serde_error(&self, offset: usize, message: &str) -> Error {
        let line = self.line_of(offset);
        let text = self.source.lines().nth(line - 1).unwrap_or("").trim();
        Error::Pipeline {
            path: self.path.to_path_buf(),
            line,
            message: format!("{} (at `{text}`)", message.trim()),
        }
    }

    /// A TOML parse error, or a value of the wrong type, at its position; types are said as
    /// the file writes them ("a whole number"), not as Rust names them (`i64`).
    pub(crate) fn toml_error(&self, error: &toml::de::Error) -> Error {
        self.serde_error(error.span().map_or(0, |s| s.start), &plain_types(error.message()))
    }

    pub fn error(&self, offset: usize, message: String) -> Error {
        Error::Pipeline { path: self.path.to_path_buf(), line: self.line_of(offset), message }
    }

    pub fn at<T>(&self, value: &Spanned<T>, key: &str, message: impl std::fmt::Display) -> Error {
        self.error(value.span().start, format!("`{key}` {message}"))
    }

    pub fn count<T: TryFrom<i64>>(&self, v: &Spanned<i64>, key: &str, min: i64, max: i64) -> Result<T> {
        let n = *v.get_ref();
        if n < min || n > max {
            return Err(self.at(v, key, format!("must be an integer from {min} to {max}, got {n}")));
        }
        T::try_from(n).map_err(|_| self.at(v, key, format!("is out of range: {n}")))
    }

    pub fn range(&self, v: &Spanned<f64>, key: &str, min: f64, max: f64) -> Result<f64> {
        let x = *v.get_ref();
        if !(x >= min && x <= max) {
            return Err(self.at(v, key, format!("must be a number in [{min}, {max}], got {x}")));
        }
        Ok(x)
    }

    pub fn unit(&self, v: &Spanned<f64>, key: &str) -> Result<f64> {
        self.range(v, key, 0.0, 1.0)
    }

    /// A number in (0, max].
    pub fn positive(&self, v: &Spanned<f64>, key: &str, max: f64) -> Result<f64> {
        let x = *v.get_ref();
        if !(x > 0.0 && x <= max) {
            return Err(self.at(v, key, format!("must be a number in (0, {max}], got {x}")));
        }
        Ok(x)
    }

    /// keras-rl's `target_model_update`: below 1 a soft update rate, from 1 up a whole number
    /// of updates between hard copies.
    pub fn target_update(&self, v: &Spanned<f64>) -> Result<TargetUpdate> {
        let x = *v.get_ref();
        if x > 0.0 && x < 1.0 {
            Ok(TargetUpdate::Soft(x as f32))
        } else if x >= 1.0 && x.fract() == 0.0 && x <= 1e9 {
            Ok(TargetUpdate::Hard(x as u64))
        } else {
            Err(self.at(
                v,
                "target_update",
                format!("must be a soft rate in (0, 1) or a whole number of updates from 1 to 1e9, got {x}"),
            ))
        }
    }

    pub fn epsilon(&self, v: &Spanned<Vec<f64>>) -> Result<(f64, f64)> {
        match v.get_ref()[..] {
            [start, end] if (0.0..=1.0).contains(&start) && (0.0..=1.0).contains(&end) => Ok((start, end)),
            _ => Err(self.at(
                v,
                "epsilon",
                format!("must be [start, end], both in [0, 1], got {:?}", v.get_ref()),
            )),
        }
    }

    /// What `key`'s value names: one of `known` in any of its spellings (see `names`), parsed.
    pub fn choice<T>(
        &self,
        v: &Spanned<String>,
        key: &str,
        known: &[&'static str],
        parse: impl Fn(&str) -> Option<T>,
    ) -> Result<T> {
        crate::names::find(v.get_ref(), known.iter().copied())
            .and_then(parse)
            .ok_or_else(|| self.unknown(v, key, known))
    }

    /// `key`'s value names none of `known`: they are listed, the closest first.
    pub fn unknown(&self, v: &Spanned<String>, key: &str, known: &[&str]) -> Error {
        let near = crate::names::did_you_mean(v.get_ref(), known.iter().copied());
        self.at(v, key, format!("must be one of {}, got `{}`{near}", known.join(", "), v.get_ref()))
    }

    pub fn hidden(&self, v: &Spanned<Vec<i64>>) -> Result<Vec<usize>> {
        let widths = v.get_ref();
        if widths.len() > 16 {
            return Err(self.at(v, "hidden", format!("allows at most 16 layers, got {}", widths.len())));
        }
        widths
            .iter()
            .map(|&w| {
                if (1..=MAX_LAYER_WIDTH as i64).contains(&w) {
                    Ok(w as usize)
                } else {
                    Err(self.at(
                        v,
                        "hidden",
                        format!("layer widths must be from 1 to {MAX_LAYER_WIDTH}, got {w}"),
                    ))
                }
            })
            .collect()
    }

    pub fn rmp_bounds(&self, v: &Spanned<Vec<f64>>) -> Result<(f64, f64)> {
        match v.get_ref()[..] {
            [lo, hi] if 0.0 <= lo && lo <= hi && hi <= 1.0 => Ok((lo, hi)),
            _ => Err(self.at(
                v,
                "rmp_bounds",
                format!("must be [min, max] with 0 <= min <= max <= 1, got {:?}", v.get_ref()),
            )),
        }
    }

    pub fn weight_range(&self, v: &Spanned<Vec<f64>>) -> Result<(f64, f64)> {
        match v.get_ref()[..] {
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi && lo.abs() <= f32::MAX as f64 && hi.abs() <= f32::MAX as f64 => Ok((lo, hi)),
            _ => Err(self.at(
                v,
                "weight_range",
                format!("must be [lo, hi] with lo < hi, both finite and within f32's range (|x| <= 3.4028235e38: weights are f32), got {:?}", v.get_ref()),
            )),
        }
    }
}

pub(super) fn kind_of(value: &toml::Value) -> &'static str {
    match value {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// serde's words for types, as a pipeline file's reader knows them.
fn plain_types(message: &str) -> String {
    const WORDS: [(&str, &str); 15] = [
        ("expected i64", "expected a whole number"),
        ("expected u64", "expected a whole number of 0 or more"),
        ("expected u32", "expected a whole number of 0 or more"),
        ("expected i32", "expected a whole number"),
        ("expected usize", "expected a whole number of 0 or more"),
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
        ("expected a boolean", "expected true or false"),
        ("expected a sequence", "expected a list ([...])"),
        ("expected a map", "expected a table ({ ... })"),
        ("invalid type: string", "invalid type: a string"),
        ("invalid type: integer", "invalid type: a whole number"),
        ("invalid type: floating point", "invalid type: a number"),
        ("invalid type: boolean", "invalid type: a boolean"),
        ("invalid type: sequence", "invalid type: a list"),
    ];
    WORDS.iter().fold(message.to_string(), |text, (serde, ours)| text.replace(serde, ours))
}
