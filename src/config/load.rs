//! Loading a pipeline file: its tables read (see `table`), then the families' settings applied
//! in order (`[defaults]`, then the experiment's own table) and checked together: a key the
//! experiment's algorithm does not take (see `learners`), a `source` that is not one of its
//! tasks, more shared layers than layers, settings a learner cannot train with.
//!
//! Not here: the checks of single values (see `locator`).

use std::path::Path;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use super::learners::{check_own_keys, hybrid_settings, multitask_settings, transfer_settings};
use super::locator::Locator;
use super::table::{
    ExperimentTable, PipelineKeys, SettingsTable, TableKeys, family, fields_of, split, table_of,
};
use super::{AlgorithmSettings, Draft, Experiment, Family, Pipeline};
use crate::env::TaskSpec;
use crate::learn::{GradientAlgorithm, GradientLearner, GradientSettings};
use crate::mfea::{Algorithm, Hybrid, MfeaSettings};
use crate::{Error, Result};

/// Names become folder names: keep them portable.
fn check_name(at: &Locator, v: &Spanned<String>, key: &str) -> Result<String> {
    crate::run_folder::check_portable(v.get_ref()).map_err(|rule| at.at(v, key, rule))?;
    Ok(v.get_ref().clone())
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
            experiments.push(experiment(e, name, &defaults, defaults_table.as_ref(), &at)?);
        }
        if let Some(unknown) = only.iter().find(|n| !names.contains(n)) {
            return Err(Error::UnknownExperiment { name: unknown.clone(), known: names.join(", ") });
        }
        Ok(Self { path: path.to_path_buf(), source: source.clone(), name, seed, experiments })
    }
}

/// One experiment of the file: its tasks, its settings from `defaults` (the `[defaults]` table
/// applied) and its own table, checked together and against what its learner can run.
fn experiment(
    e: &ExperimentTable,
    name: String,
    defaults: &Draft,
    defaults_table: Option<&SettingsTable>,
    at: &Locator,
) -> Result<Experiment> {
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
    e.keys.apply(&mut settings, at)?;
    check_own_keys(&settings, &e.present, &name, at)?;
    if let Family::Gradient(gradient) = &settings.family {
        // The learner's options from `[defaults]` then this table, onto its defaults.
        let g = match &gradient.algorithm {
            GradientAlgorithm::Multitask(_) => multitask_settings(at, defaults_table, &e.keys)?,
            GradientAlgorithm::Transfer(_) => transfer_settings(
                at,
                defaults_table,
                &e.keys,
                &tasks,
                &name,
                settings.shared_layers,
                settings.hidden.len() + 1,
            )?,
            other => {
                let mut g = GradientSettings::new(other.clone());
                if let Some(d) = defaults_table {
                    d.gradient.apply(&mut g, at, false)?;
                }
                e.keys.gradient.apply(&mut g, at, true)?;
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
        settings.family = Family::Hybrid(hybrid_settings(at, defaults_table, &e.keys)?);
    }
    check_shared_layers(&settings, e, defaults_table, at)?;
    if !matches!(settings.family, Family::Gradient(_)) {
        // The algorithm's own options: its defaults, then `[defaults]`' keys that fit
        // it, then this table's, which must all fit it.
        let mut algorithm =
            Algorithm::parse(settings.mfea.algorithm.name()).expect("a known algorithm's name");
        if let Some(d) = defaults_table {
            d.evolution.apply_algorithm_options(&mut algorithm, at)?;
        }
        e.keys.evolution.apply_algorithm_options(&mut algorithm, at)?;
        settings.mfea.algorithm = algorithm;
    }
    let source =
        e.keys.evolution.source.as_ref().or(defaults_table.and_then(|d| d.evolution.source.as_ref()));
    if let (Some(v), Algorithm::SequentialTransfer(options)) = (source, &mut settings.mfea.algorithm) {
        options.source = at.source_task(v, &tasks, &name)?;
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
    match checked {
        Ok(()) => Ok(experiment),
        Err(error) => Err(at.at(&e.name, "experiment", format!("`{}`: {error}", experiment.name))),
    }
}

/// Refuses more shared layers than the network has, pointing at the key the user wrote.
fn check_shared_layers(
    settings: &Draft,
    e: &ExperimentTable,
    defaults_table: Option<&SettingsTable>,
    at: &Locator,
) -> Result<()> {
    let layers = settings.hidden.len() + 1;
    if settings.shared_layers > layers {
        // Point at the key the user wrote: this experiment's, else the defaults'.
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
    Ok(())
}
