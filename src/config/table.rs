//! A pipeline file's tables as the families read them: the text's tables split by key among
//! the families that own the keys (`evolution`, `network`, `gradient`, `hybrid`, each a serde
//! struct that keeps every value's position), the keys of `[defaults]` ([`SettingsTable`]) and
//! of an `[[experiment]]` ([`ExperimentTable`]).
//!
//! serde's `flatten` cannot combine the families, as it drops `deny_unknown_fields` and the
//! positions `Spanned` keeps; instead each table is split by key first (see [`split`]), with
//! positions intact, and a key no family owns is refused as serde refuses one.
//!
//! Not here: what the keys mean (each family's file), which apply to which learner
//! (`learners`), or the file as a whole (`load`).

use std::ops::Range;

use serde::Deserialize;
use serde::de::{DeserializeOwned, IntoDeserializer};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::Draft;
use super::evolution::EvolutionKeys;
use super::gradient::GradientKeys;
use super::hybrid::HybridKeys;
use super::locator::Locator;
use super::network::NetworkKeys;
use crate::Result;

/// The keys of one settings table (`[defaults]`, or an experiment's), each family's apart.
#[derive(Debug, Default)]
pub(super) struct SettingsTable {
    pub evolution: EvolutionKeys,
    pub network: NetworkKeys,
    pub gradient: GradientKeys,
    pub hybrid: HybridKeys,
}

/// What an experiment's table has beside its settings.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ExperimentKeys {
    pub name: Spanned<String>,
    pub tasks: Spanned<Vec<Spanned<toml::Value>>>,
}

/// The top level of a pipeline file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PipelineKeys {
    pub name: Spanned<String>,
    pub seed: Spanned<i64>,
}

/// An experiment's table, read.
pub(super) struct ExperimentTable {
    pub name: Spanned<String>,
    pub tasks: Spanned<Vec<Spanned<toml::Value>>>,
    pub keys: SettingsTable,
    /// Its settings keys in file order.
    pub present: Vec<KeyAt>,
}

impl SettingsTable {
    /// Reads a table of settings keys only (`[defaults]`).
    pub fn read(table: Spanned<DeTable<'_>>, at: &Locator) -> Result<Self> {
        static KEYS: TableKeys<4> = TableKeys::new(SettingsTable::families);
        let ([evolution, network, gradient, hybrid], _) = split(table, &KEYS, at)?;
        Self::from_parts([evolution, network, gradient, hybrid], at)
    }

    fn families() -> [&'static [&'static str]; 4] {
        [
            fields_of::<EvolutionKeys>(),
            fields_of::<NetworkKeys>(),
            fields_of::<GradientKeys>(),
            fields_of::<HybridKeys>(),
        ]
    }

    fn from_parts(
        [evolution, network, gradient, hybrid]: [Spanned<DeTable<'_>>; 4],
        at: &Locator,
    ) -> Result<Self> {
        Ok(SettingsTable {
            evolution: family(evolution, at)?,
            network: family(network, at)?,
            gradient: family(gradient, at)?,
            hybrid: family(hybrid, at)?,
        })
    }

    /// Applies the keys present to `s`, the algorithm's own options aside.
    pub fn apply(&self, s: &mut Draft, at: &Locator) -> Result<()> {
        self.evolution.apply(s, at)?;
        self.network.apply(s, at)
    }
}

/// Every key a settings table may hold.
#[cfg(test)]
pub(super) fn settings_keys() -> Vec<&'static str> {
    SettingsTable::families().concat()
}

impl ExperimentTable {
    /// Reads an `[[experiment]]`: its name and tasks, and its settings keys.
    pub fn read(table: Spanned<DeTable<'_>>, at: &Locator) -> Result<Self> {
        static KEYS: TableKeys<5> = TableKeys::new(|| {
            let [evolution, network, gradient, hybrid] = SettingsTable::families();
            [fields_of::<ExperimentKeys>(), evolution, network, gradient, hybrid]
        });
        let ([own, evolution, network, gradient, hybrid], mut present) = split(table, &KEYS, at)?;
        let ExperimentKeys { name, tasks } = family(own, at)?;
        let keys = SettingsTable::from_parts([evolution, network, gradient, hybrid], at)?;
        present.retain(|(key, _)| !fields_of::<ExperimentKeys>().contains(key));
        Ok(Self { name, tasks, keys, present })
    }
}

/// The keys of a kind of table, by family, and all of them in that order (what an unknown key's
/// error lists), worked out once.
pub(super) struct TableKeys<const N: usize> {
    families: fn() -> [&'static [&'static str]; N],
    all: std::sync::OnceLock<(Vec<&'static [&'static str]>, Vec<&'static str>)>,
}

impl<const N: usize> TableKeys<N> {
    pub const fn new(families: fn() -> [&'static [&'static str]; N]) -> Self {
        Self { families, all: std::sync::OnceLock::new() }
    }

    fn get(&'static self) -> (&'static [&'static [&'static str]], &'static [&'static str]) {
        let (families, all) = self.all.get_or_init(|| {
            let families = (self.families)();
            (families.to_vec(), families.concat())
        });
        (families, all)
    }
}

/// A key of a table as the tool spells it, with its offset in the file.
pub(super) type KeyAt = (&'static str, usize);

/// Splits `table` by key into one table per family, in order, every value keeping its position,
/// and lists its keys (as the tool spells them) in file order with their offsets. A key may be
/// written in any spelling of its name (`test-episodes`, see `names`); a key no family owns is
/// refused with the closest known keys.
pub(super) fn split<'i, const N: usize>(
    table: Spanned<DeTable<'i>>,
    keys: &'static TableKeys<N>,
    at: &Locator,
) -> Result<([Spanned<DeTable<'i>>; N], Vec<KeyAt>)> {
    let (families, all) = keys.get();
    let span: Range<usize> = table.span();
    let mut parts: [DeTable<'i>; N] = std::array::from_fn(|_| DeTable::new());
    let mut present = Vec::new();
    for (key, value) in table.into_inner() {
        let written = key.get_ref().as_ref();
        let Some(known) = crate::names::find(written, all.iter().copied()) else {
            let near = crate::names::did_you_mean(written, all.iter().copied());
            let message = match near.is_empty() {
                true => format!("unknown key `{written}` (the user guide's settings tables list every key)"),
                false => format!("unknown key `{written}`{near}"),
            };
            return Err(at.serde_error(key.span().start, &message));
        };
        let part = families.iter().position(|keys| keys.contains(&known)).expect("a key of a family");
        let key = Spanned::new(key.span(), std::borrow::Cow::Borrowed(known));
        if parts[part].contains_key(&key) {
            return Err(at.serde_error(key.span().start, &format!("key `{known}` is given twice")));
        }
        present.push((known, key.span().start));
        parts[part].insert(key, value);
    }
    present.sort_by_key(|&(_, offset)| offset);
    Ok((parts.map(|part| Spanned::new(span.clone(), part)), present))
}

/// Deserializes one family's part of a table, every error at the position of its value.
pub(super) fn family<T: DeserializeOwned>(part: Spanned<DeTable<'_>>, at: &Locator) -> Result<T> {
    T::deserialize(part.into_deserializer()).map_err(|e| at.toml_error(&e))
}

/// The field names serde's derive gives `T`, read off the `deserialize_struct` call it makes.
pub(super) fn fields_of<T: DeserializeOwned>() -> &'static [&'static str] {
    struct Probe<'a>(&'a mut &'static [&'static str]);

    impl<'de> serde::Deserializer<'de> for Probe<'_> {
        type Error = serde::de::value::Error;

        fn deserialize_any<V: serde::de::Visitor<'de>>(
            self,
            _: V,
        ) -> std::result::Result<V::Value, Self::Error> {
            Err(serde::de::Error::custom("not a struct"))
        }

        fn deserialize_struct<V: serde::de::Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> std::result::Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(serde::de::Error::custom("probed"))
        }

        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
            option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
            ignored_any
        }
    }

    let mut fields: &'static [&'static str] = &[];
    // The probe always fails, once it has the names.
    let _ = T::deserialize(Probe(&mut fields));
    fields
}
/// A section of the file that must be a table (`[defaults]`, each `[[experiment]]`).
pub(super) fn table_of<'i>(
    value: Spanned<DeValue<'i>>,
    key: &str,
    at: &Locator,
) -> Result<Spanned<DeTable<'i>>> {
    let span = value.span();
    match value.into_inner() {
        DeValue::Table(table) => Ok(Spanned::new(span, table)),
        _ => Err(at.error(span.start, format!("`{key}` must be a table"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_belongs_to_exactly_one_family_and_every_family_is_read() {
        let families = [
            fields_of::<PipelineKeys>(),
            fields_of::<ExperimentKeys>(),
            fields_of::<EvolutionKeys>(),
            fields_of::<NetworkKeys>(),
            fields_of::<GradientKeys>(),
            fields_of::<HybridKeys>(),
        ];
        assert!(families.iter().all(|keys| !keys.is_empty()), "the probe reads each struct's fields");
        let settings: Vec<&str> = families[2..].concat();
        let mut sorted = settings.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), settings.len(), "a key in two families would reach only the first");
        assert!(families[1].iter().all(|key| !settings.contains(key)));
    }
}
