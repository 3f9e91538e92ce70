//! The tasks a pipeline file names: an item of an experiment's `tasks` list (a built-in task in
//! any spelling, a table of parameters, a CEC 2017 problem, a Gymnasium task, whose spaces are
//! asked of Python), and the task a `source` key names among an experiment's.
//!
//! Not here: what a task is (see `env::TaskSpec`), or the Gymnasium workers (see `bridge`).

use toml::Spanned;

use super::locator::{Locator, kind_of};
use crate::Result;
use crate::env::{EnvKind, GYMNASIUM, GymTask, KwValue, TaskSpec};

impl Locator<'_> {
    /// The tasks an item of a `tasks` list stands for: one, or a CEC 2017 problem's two.
    pub fn tasks(&self, value: &Spanned<toml::Value>) -> Result<Vec<TaskSpec>> {
        match value.get_ref() {
            toml::Value::String(text) if !text.trim().starts_with(GYMNASIUM) => {
                TaskSpec::parse_list_item(text)
                    .map_err(|e| self.error(value.span().start, format!("task: {e}")))
            }
            _ => Ok(vec![self.task(value)?]),
        }
    }

    pub fn task(&self, value: &Spanned<toml::Value>) -> Result<TaskSpec> {
        let fail = |message: String| self.error(value.span().start, format!("task: {message}"));
        match value.get_ref() {
            toml::Value::String(text) if text.trim().starts_with(GYMNASIUM) => {
                let (id, kwargs) = GymTask::parse_name(text).map_err(|e| fail(e.to_string()))?;
                gymnasium_task(&id, kwargs).map_err(|e| fail(e.to_string()))
            }
            toml::Value::String(text) => TaskSpec::parse(text).map_err(|e| fail(e.to_string())),
            toml::Value::Table(table)
                if table.get("env").and_then(toml::Value::as_str) == Some(GYMNASIUM) =>
            {
                self.gymnasium_table(table).map_err(fail)
            }
            toml::Value::Table(table) => {
                let env = match table.get("env") {
                    Some(toml::Value::String(env)) => EnvKind::parse(env).map_err(|e| fail(e.to_string()))?,
                    _ => {
                        let known: Vec<String> = EnvKind::ALL.iter().map(|k| format!("\"{k}\"")).collect();
                        return Err(fail(format!(
                            "a task table needs `env = {} | \"{GYMNASIUM}\"`",
                            known.join(" | ")
                        )));
                    }
                };
                let preset = match table.get("preset") {
                    None => None,
                    Some(toml::Value::String(p)) => Some(p.as_str()),
                    Some(other) => {
                        return Err(fail(format!("`preset` must be a string, got {}", kind_of(other))));
                    }
                };
                let overrides = table
                    .iter()
                    .filter(|(key, _)| *key != "env" && *key != "preset")
                    .map(|(key, v)| match v {
                        toml::Value::Float(x) => Ok((key.clone(), *x)),
                        toml::Value::Integer(n) => Ok((key.clone(), *n as f64)),
                        other => {
                            Err(fail(format!("parameter `{key}` must be a number, got {}", kind_of(other))))
                        }
                    })
                    .collect::<Result<Vec<_>>>()?;
                TaskSpec::new(env, preset, overrides).map_err(|e| fail(e.to_string()))
            }
            other => {
                Err(fail(format!("must be a string like \"cartpole:A\" or a table, got {}", kind_of(other))))
            }
        }
    }

    /// The position among `tasks` of the task a `source` key names: a built-in task in any of its
    /// spellings, or a Gymnasium task by its name (`gymnasium:ID`, with its keyword arguments as
    /// the experiment's task list writes them).
    pub(crate) fn source_task(
        &self,
        v: &Spanned<String>,
        tasks: &[TaskSpec],
        experiment: &str,
    ) -> Result<usize> {
        let text = v.get_ref().trim();
        let names: Vec<String> = tasks.iter().map(TaskSpec::name).collect();
        let wanted = if text.starts_with(GYMNASIUM) {
            let (id, kwargs) = GymTask::parse_name(text).map_err(|err| self.at(v, "source", err))?;
            tasks.iter().position(|t| t.gym().is_some_and(|g| g.id == id && g.kwargs == kwargs))
        } else {
            let spec = TaskSpec::parse(text).map_err(|err| self.at(v, "source", err))?;
            tasks.iter().position(|t| t.name() == spec.name())
        };
        wanted.ok_or_else(|| {
            self.at(v, "source", format!("`{text}` is not a task of `{experiment}` ({})", names.join(", ")))
        })
    }

    /// `{ env = "gymnasium", id = "...", kwargs = { ... } }`: its spaces asked of Python.
    pub(crate) fn gymnasium_table(&self, table: &toml::Table) -> std::result::Result<TaskSpec, String> {
        if let Some(key) = table.keys().find(|k| !["env", "id", "kwargs"].contains(&k.as_str())) {
            return Err(format!("a Gymnasium task takes `id` and `kwargs`, not `{key}`"));
        }
        let id = match table.get("id") {
            Some(toml::Value::String(id)) => id.clone(),
            Some(other) => return Err(format!("`id` must be a string, got {}", kind_of(other))),
            None => return Err("a Gymnasium task needs `id`, such as `id = \"LunarLander-v3\"`".to_string()),
        };
        let kwargs = match table.get("kwargs") {
            None => Vec::new(),
            Some(toml::Value::Table(kwargs)) => kwargs
                .iter()
                .map(|(key, value)| {
                    let value = match value {
                        toml::Value::Boolean(b) => KwValue::Bool(*b),
                        toml::Value::Integer(n) => KwValue::Int(*n),
                        toml::Value::Float(x) => KwValue::Float(*x),
                        toml::Value::String(s) => KwValue::Str(s.clone()),
                        other => {
                            return Err(format!(
                                "keyword `{key}` must be a boolean, number or string, got {}",
                                kind_of(other)
                            ));
                        }
                    };
                    Ok((key.clone(), value))
                })
                .collect::<std::result::Result<_, String>>()?,
            Some(other) => return Err(format!("`kwargs` must be a table, got {}", kind_of(other))),
        };
        gymnasium_task(&id, kwargs).map_err(|e| e.to_string())
    }
}

fn gymnasium_task(id: &str, kwargs: Vec<(String, KwValue)>) -> Result<TaskSpec> {
    crate::bridge::probe(id, kwargs).map(TaskSpec::gymnasium)
}
