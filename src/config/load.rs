//! Loading a pipeline file: the text into TOML, each table's keys handed to the family that
//! owns them (`evolution`, `network`, `gradient`, `hybrid`, each a serde struct that keeps
//! every value's position), then the families' settings applied in order (`[defaults]`, then
//! the experiment's own table) and checked together: a key the experiment's algorithm does
//! not take, a `source` that is not one of its tasks, more shared layers than layers.
//!
//! serde's `flatten` cannot combine the families, as it drops `deny_unknown_fields` and the
//! positions `Spanned` keeps; instead each table is split by key first (see [`split`]), with
//! positions intact, and a key no family owns is refused as serde refuses one.
//!
//! Not here: the checks of single values (see `locator`).

use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use serde::de::{DeserializeOwned, IntoDeserializer};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::evolution::EvolutionKeys;
use super::gradient::{GradientKeys, multitask_settings, transfer_settings};
use super::hybrid::{HybridKeys, hybrid_settings};
use super::learners::check_own_keys;
use super::locator::Locator;
use super::network::NetworkKeys;
use super::{AlgorithmSettings, Draft, Experiment, Family, Pipeline};
use crate::env::{GYMNASIUM, GymTask, TaskSpec};
use crate::learn::{GradientAlgorithm, GradientLearner, GradientSettings};
use crate::mfea::{Algorithm, Hybrid, MfeaSettings};
use crate::{Error, Result};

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
struct ExperimentKeys {
    name: Spanned<String>,
    tasks: Spanned<Vec<Spanned<toml::Value>>>,
}

/// The top level of a pipeline file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PipelineKeys {
    name: Spanned<String>,
    seed: Spanned<i64>,
}

/// An experiment's table, read.
struct ExperimentTable {
    name: Spanned<String>,
    tasks: Spanned<Vec<Spanned<toml::Value>>>,
    keys: SettingsTable,
    /// Its settings keys in file order.
    present: Vec<KeyAt>,
}

impl SettingsTable {
    /// Reads a table of settings keys only (`[defaults]`).
    fn read(table: Spanned<DeTable<'_>>, at: &Locator) -> Result<Self> {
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
    fn apply(&self, s: &mut Draft, at: &Locator) -> Result<()> {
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
    fn read(table: Spanned<DeTable<'_>>, at: &Locator) -> Result<Self> {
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
struct TableKeys<const N: usize> {
    families: fn() -> [&'static [&'static str]; N],
    all: std::sync::OnceLock<(Vec<&'static [&'static str]>, Vec<&'static str>)>,
}

impl<const N: usize> TableKeys<N> {
    const fn new(families: fn() -> [&'static [&'static str]; N]) -> Self {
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
type KeyAt = (&'static str, usize);

/// Splits `table` by key into one table per family, in order, every value keeping its position,
/// and lists its keys (as the tool spells them) in file order with their offsets. A key may be
/// written in any spelling of its name (`test-episodes`, see `names`); a key no family owns is
/// refused with the closest known keys.
fn split<'i, const N: usize>(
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
fn family<T: DeserializeOwned>(part: Spanned<DeTable<'_>>, at: &Locator) -> Result<T> {
    T::deserialize(part.into_deserializer()).map_err(|e| at.toml_error(&e))
}

/// The field names serde's derive gives `T`, read off the `deserialize_struct` call it makes.
fn fields_of<T: DeserializeOwned>() -> &'static [&'static str] {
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
/// Names become folder names: keep them portable.
fn check_name(at: &Locator, v: &Spanned<String>, key: &str) -> Result<String> {
    crate::run_folder::check_portable(v.get_ref()).map_err(|rule| at.at(v, key, rule))?;
    Ok(v.get_ref().clone())
}

/// The position among `tasks` of the task a `source` key names: a built-in task in any of its
/// spellings, or a Gymnasium task by its name (`gymnasium:ID`, with its keyword arguments as
/// the experiment's task list writes them).
pub(super) fn source_task(
    v: &Spanned<String>,
    tasks: &[TaskSpec],
    experiment: &str,
    at: &Locator,
) -> Result<usize> {
    let text = v.get_ref().trim();
    let names: Vec<String> = tasks.iter().map(TaskSpec::name).collect();
    let wanted = if text.starts_with(GYMNASIUM) {
        let (id, kwargs) = GymTask::parse_name(text).map_err(|err| at.at(v, "source", err))?;
        tasks.iter().position(|t| t.gym().is_some_and(|g| g.id == id && g.kwargs == kwargs))
    } else {
        let spec = TaskSpec::parse(text).map_err(|err| at.at(v, "source", err))?;
        tasks.iter().position(|t| t.name() == spec.name())
    };
    wanted.ok_or_else(|| {
        at.at(v, "source", format!("`{text}` is not a task of `{experiment}` ({})", names.join(", ")))
    })
}

impl Pipeline {
    /// Reads and validates a pipeline file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::load_only(path, &[])
    }

    /// Loads only the experiments named in `only` (all where it is empty): the others are not
    /// read further than their names, so a Gymnasium task of theirs is never started.
    pub fn load_only(path: impl AsRef<Path>, only: &[String]) -> Result<Self> {
        let path = path.as_ref();
        let source = std::fs::read_to_string(path).map_err(|source| Error::Io {
            what: "cannot read the pipeline",
            path: path.to_path_buf(),
            cause: source,
        })?;
        Self::parse_only(path, source, only)
    }

    /// Validates a pipeline's text; `path` names it in errors.
    pub fn parse(path: &Path, source: String) -> Result<Self> {
        Self::parse_only(path, source, &[])
    }

    /// Validates a pipeline's text, of the experiments named in `only` (all where it is empty).
    pub fn parse_only(path: &Path, source: String, only: &[String]) -> Result<Self> {
        let at = Locator { path, source: &source };
        let document = DeTable::parse(&source).map_err(|e| at.toml_error(&e))?;
        static KEYS: TableKeys<2> =
            TableKeys::new(|| [fields_of::<PipelineKeys>(), &["defaults", "experiment"]]);
        let ([top, mut sections], _) = split(document, &KEYS, &at)?;
        let PipelineKeys { name, seed } = family(top, &at)?;
        let name = check_name(&at, &name, "name")?;
        let seed = u64::try_from(*seed.get_ref()).map_err(|_| {
            at.at(&seed, "seed", format!("must be a non-negative integer, got {}", seed.get_ref()))
        })?;
        let defaults_table = match sections.get_mut().remove("defaults") {
            None => None,
            Some(value) => Some(SettingsTable::read(table_of(value, "defaults", &at)?, &at)?),
        };
        let raw_experiments = match sections.get_mut().remove("experiment") {
            None => Vec::new(),
            Some(value) => {
                let span = value.span();
                let DeValue::Array(items) = value.into_inner() else {
                    return Err(at.error(
                        span.start,
                        "`experiment` must be an array of tables (`[[experiment]]`)".into(),
                    ));
                };
                items
                    .iter()
                    .map(|item| ExperimentTable::read(table_of(item.clone(), "experiment", &at)?, &at))
                    .collect::<Result<Vec<_>>>()?
            }
        };
        let mut defaults = Draft::default();
        if let Some(d) = &defaults_table {
            d.apply(&mut defaults, &at)?;
        }
        if raw_experiments.is_empty() {
            return Err(Error::Pipeline {
                path: path.to_path_buf(),
                line: 1,
                message: "no `[[experiment]]`".into(),
            });
        }
        let mut experiments: Vec<Experiment> = Vec::new();
        let mut names: Vec<String> = Vec::new();
        for e in &raw_experiments {
            let name = check_name(&at, &e.name, "name")?;
            if names.contains(&name) {
                return Err(at.at(&e.name, "name", format!("`{name}` is used by an earlier experiment")));
            }
            names.push(name.clone());
            if !only.is_empty() && !only.contains(&name) {
                continue;
            }
            if e.tasks.get_ref().is_empty() {
                return Err(at.at(&e.tasks, "tasks", "must list at least one task"));
            }
            let mut tasks: Vec<TaskSpec> = Vec::new();
            for item in e.tasks.get_ref() {
                for task in at.tasks(item)? {
                    if tasks.iter().any(|t| t.name() == task.name()) {
                        return Err(at.error(item.span().start, format!("task `{task}` is listed twice")));
                    }
                    tasks.push(task);
                }
            }
            let mut settings = defaults.clone();
            e.keys.apply(&mut settings, &at)?;
            check_own_keys(&settings, &e.present, &name, &at)?;
            if let Family::Gradient(gradient) = &settings.family {
                // The learner's options from `[defaults]` then this table, onto its defaults.
                let g = match &gradient.algorithm {
                    GradientAlgorithm::Multitask(_) => {
                        multitask_settings(&at, defaults_table.as_ref(), &e.keys)?
                    }
                    GradientAlgorithm::Transfer(_) => transfer_settings(
                        &at,
                        defaults_table.as_ref(),
                        &e.keys,
                        &tasks,
                        &name,
                        settings.shared_layers,
                        settings.hidden.len() + 1,
                    )?,
                    other => {
                        let mut g = GradientSettings::new(other.clone());
                        if let Some(d) = &defaults_table {
                            d.gradient.apply(&mut g, &at, false)?;
                        }
                        e.keys.gradient.apply(&mut g, &at, true)?;
                        g
                    }
                };
                // Evolution's settings mean nothing to a learner: keep them at their defaults so
                // that the log's header says only what is in force (multitask-dql's trunk is the
                // `shared_layers` in force).
                if !g.algorithm.concurrent() {
                    settings.shared_layers = 0;
                }
                settings.family = Family::Gradient(g);
                settings.mfea = MfeaSettings::default();
                settings.weight_range = Draft::default().weight_range;
            } else if let Family::Hybrid(_) = settings.family {
                settings.family = Family::Hybrid(hybrid_settings(&at, defaults_table.as_ref(), &e.keys)?);
            }
            let layers = settings.hidden.len() + 1;
            if settings.shared_layers > layers {
                // Point at the key the user wrote: this experiment's, else the defaults'.
                let defaults_table = defaults_table.as_ref();
                let hidden =
                    e.keys.network.hidden.as_ref().or(defaults_table.and_then(|d| d.network.hidden.as_ref()));
                let shared = e
                    .keys
                    .network
                    .shared_layers
                    .as_ref()
                    .or(defaults_table.and_then(|d| d.network.shared_layers.as_ref()));
                let message = match (hidden, shared) {
                    (Some(v), _) => (
                        v.span().start,
                        format!(
                            "`hidden` = {:?} makes {layers} layer(s) (the hidden ones and the output), fewer than {}; set `shared_layers` to at most {layers}",
                            settings.hidden,
                            match shared {
                                Some(_) => format!("`shared_layers` = {}", settings.shared_layers),
                                None => format!("the default `shared_layers` = {}", settings.shared_layers),
                            }
                        ),
                    ),
                    (None, shared) => (
                        shared.map_or(e.name.span().start, |v| v.span().start),
                        format!(
                            "`shared_layers` must be at most the number of layers ({layers}: {} hidden and the output), got {}",
                            settings.hidden.len(),
                            settings.shared_layers
                        ),
                    ),
                };
                return Err(at.error(message.0, message.1));
            }
            if !matches!(settings.family, Family::Gradient(_)) {
                // The algorithm's own options: its defaults, then `[defaults]`' keys that fit
                // it, then this table's, which must all fit it.
                let mut algorithm =
                    Algorithm::parse(settings.mfea.algorithm.name()).expect("a known algorithm's name");
                if let Some(d) = &defaults_table {
                    d.evolution.apply_algorithm_options(&mut algorithm, &at)?;
                }
                e.keys.evolution.apply_algorithm_options(&mut algorithm, &at)?;
                settings.mfea.algorithm = algorithm;
            }
            let source = e
                .keys
                .evolution
                .source
                .as_ref()
                .or(defaults_table.as_ref().and_then(|d| d.evolution.source.as_ref()));
            if let (Some(v), Algorithm::SequentialTransfer(options)) = (source, &mut settings.mfea.algorithm)
            {
                options.source = source_task(v, &tasks, &name, &at)?;
            }
            let experiment = Experiment { name, tasks, settings: settings.finish() };
            let checked = experiment.layout().and_then(|layout| {
                let mfea = match &experiment.settings.algorithm {
                    AlgorithmSettings::Gradient(gradient) => {
                        return GradientLearner::new(gradient.clone(), &experiment.evaluator()?, 0).map(drop);
                    }
                    AlgorithmSettings::Hybrid { mfea, hybrid } => {
                        Hybrid::new(mfea.clone(), hybrid.clone(), &experiment.evaluator()?, 0)?;
                        mfea
                    }
                    AlgorithmSettings::Evolution(mfea) => mfea,
                };
                // How large a population may be is the memory rule's to say (`footprint`), checked
                // against this machine before anything runs.
                mfea.validate(experiment.tasks.len(), layout.slots.len())?;
                mfea.validate_observations(&experiment.tasks)
            });
            if let Err(error) = checked {
                return Err(at.at(&e.name, "experiment", format!("`{}`: {error}", experiment.name)));
            }
            experiments.push(experiment);
        }
        if let Some(unknown) = only.iter().find(|n| !names.contains(n)) {
            return Err(Error::UnknownExperiment { name: unknown.clone(), known: names.join(", ") });
        }
        Ok(Self { path: path.to_path_buf(), source: source.clone(), name, seed, experiments })
    }
}

/// A section of the file that must be a table (`[defaults]`, each `[[experiment]]`).
fn table_of<'i>(value: Spanned<DeValue<'i>>, key: &str, at: &Locator) -> Result<Spanned<DeTable<'i>>> {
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
