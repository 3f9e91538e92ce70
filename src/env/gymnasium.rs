//! A Gymnasium environment run out of process: what a task of `env = "gymnasium"` is (its id,
//! its keyword arguments and the spaces Gymnasium reported for them) and its canonical name.
//!
//! Pure data: the worker processes that step such a task live in `bridge`, and the spaces are
//! filled by asking Python once, when a pipeline is read (or read back from a log).

use crate::{Error, Result};

/// The family name of out-of-process tasks, as tasks write it.
pub const GYMNASIUM: &str = "gymnasium";

/// A keyword argument's value, as TOML and JSON both write it.
#[derive(Debug, Clone, PartialEq)]
pub enum KwValue {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
}

impl KwValue {
    /// JSON text of the value: what the name shows and the worker reads.
    pub(crate) fn to_json(&self) -> serde_json::Value {
        match self {
            KwValue::Bool(b) => serde_json::Value::Bool(*b),
            KwValue::Int(i) => serde_json::Value::from(*i),
            KwValue::Float(x) => serde_json::Number::from_f64(*x).map_or(serde_json::Value::Null, Into::into),
            KwValue::Str(s) => serde_json::Value::String(s.clone()),
        }
    }

    pub fn from_json(value: &serde_json::Value) -> Option<Self> {
        match value {
            serde_json::Value::Bool(b) => Some(KwValue::Bool(*b)),
            serde_json::Value::Number(n) => n.as_i64().map(KwValue::Int).or(n.as_f64().map(KwValue::Float)),
            serde_json::Value::String(s) => Some(KwValue::Str(s.clone())),
            _ => None,
        }
    }
}

/// What a Gymnasium environment's actions are, as its action space says.
#[derive(Debug, Clone, PartialEq)]
pub enum GymActions {
    /// `Discrete(n)`: the network picks the greatest of `n` outputs.
    Discrete(u32),
    /// A flat `Box`: one output per component, clipped to `[low, high]` before it is sent.
    Box { low: Vec<f64>, high: Vec<f64> },
}

/// The spaces of a made environment.
#[derive(Debug, Clone, PartialEq)]
pub struct GymSpaces {
    /// Components of the flat observation (cast to float32 for the network).
    pub obs_dim: usize,
    pub actions: GymActions,
    /// The registered `max_episode_steps` (0: none).
    pub time_limit: u32,
    /// The Gymnasium version that reported them, recorded so that a replay elsewhere can say
    /// why its episodes differ.
    pub gymnasium_version: String,
}

/// A Gymnasium task: `gymnasium.make(id, **kwargs)`.
#[derive(Debug, Clone, PartialEq)]
pub struct GymTask {
    pub id: String,
    pub kwargs: Vec<(String, KwValue)>,
    pub spaces: GymSpaces,
}

impl GymTask {
    /// Checks an id and keyword arguments before anything asks Python about them.
    pub(crate) fn check_request(id: &str, kwargs: &[(String, KwValue)]) -> Result<()> {
        let invalid = |reason: String| Error::TaskSyntax { spec: format!("{GYMNASIUM}:{id}"), reason };
        if id.is_empty() || id.chars().any(|c| c.is_whitespace() || "(),".contains(c)) {
            return Err(invalid("the id must be a Gymnasium id such as `LunarLander-v3`".to_string()));
        }
        for (i, (key, value)) in kwargs.iter().enumerate() {
            if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(invalid(format!("keyword `{key}` is not a Python identifier")));
            }
            if kwargs[..i].iter().any(|(earlier, _)| earlier == key) {
                return Err(invalid(format!("keyword `{key}` is given twice")));
            }
            if matches!(value, KwValue::Float(x) if !x.is_finite()) {
                return Err(invalid(format!("keyword `{key}` must be finite")));
            }
        }
        Ok(())
    }

    /// `gymnasium:ID` or `gymnasium:ID(key=value, ...)`, values in JSON.
    pub fn name(&self) -> String {
        let mut name = format!("{GYMNASIUM}:{}", self.id);
        if !self.kwargs.is_empty() {
            let list: Vec<String> = self.kwargs.iter().map(|(k, v)| format!("{k}={}", v.to_json())).collect();
            name.push('(');
            name.push_str(&list.join(", "));
            name.push(')');
        }
        name
    }

    /// The id and keyword arguments of a name written by [`GymTask::name`].
    pub(crate) fn parse_name(text: &str) -> Result<(String, Vec<(String, KwValue)>)> {
        let syntax = |reason: &str| Error::TaskSyntax { spec: text.to_string(), reason: reason.to_string() };
        let rest = text
            .trim()
            .strip_prefix(GYMNASIUM)
            .and_then(|r| r.strip_prefix(':'))
            .ok_or_else(|| syntax("a Gymnasium task is written `gymnasium:ID`"))?;
        let (id, kwargs) = match rest.split_once('(') {
            None => (rest.trim(), Vec::new()),
            Some((id, list)) => {
                let list = list.strip_suffix(')').ok_or_else(|| syntax("keyword list must end with `)`"))?;
                let kwargs = split_top_level(list)
                    .into_iter()
                    .filter(|item| !item.trim().is_empty())
                    .map(|item| {
                        let (key, value) =
                            item.split_once('=').ok_or_else(|| syntax("keywords are written key=value"))?;
                        let value: serde_json::Value = serde_json::from_str(value.trim())
                            .map_err(|_| syntax("a keyword's value must be JSON: true, 1.5, \"text\""))?;
                        let value = KwValue::from_json(&value)
                            .ok_or_else(|| syntax("a keyword's value must be a boolean, number or string"))?;
                        Ok((key.trim().to_string(), value))
                    })
                    .collect::<Result<Vec<_>>>()?;
                (id.trim(), kwargs)
            }
        };
        Self::check_request(id, &kwargs)?;
        Ok((id.to_string(), kwargs))
    }

    /// The keyword arguments as a JSON object, for the worker and outside readers (a JSON
    /// object's order is not kept: the name holds it).
    pub(crate) fn kwargs_json(kwargs: &[(String, KwValue)]) -> serde_json::Value {
        serde_json::Value::Object(kwargs.iter().map(|(k, v)| (k.clone(), v.to_json())).collect())
    }

    /// Network outputs: one per discrete action or per action component.
    pub fn outputs(&self) -> usize {
        match &self.spaces.actions {
            GymActions::Discrete(n) => *n as usize,
            GymActions::Box { low, .. } => low.len(),
        }
    }
}

/// Splits `a=1, b="x,y"` at the commas outside strings.
fn split_top_level(list: &str) -> Vec<&str> {
    let (mut items, mut start, mut quoted, mut escaped) = (Vec::new(), 0, false, false);
    for (i, c) in list.char_indices() {
        match c {
            _ if escaped => escaped = false,
            '\\' if quoted => escaped = true,
            '"' => quoted = !quoted,
            ',' if !quoted => {
                items.push(&list[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items.push(&list[start..]);
    items
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(kwargs: Vec<(String, KwValue)>) -> GymTask {
        GymTask {
            id: "LunarLander-v3".into(),
            kwargs,
            spaces: GymSpaces {
                obs_dim: 8,
                actions: GymActions::Discrete(4),
                time_limit: 1000,
                gymnasium_version: "1.4.0".into(),
            },
        }
    }

    #[test]
    fn a_name_parses_back_to_its_id_and_keywords() {
        let kwargs = vec![
            ("continuous".to_string(), KwValue::Bool(true)),
            ("gravity".to_string(), KwValue::Float(-9.5)),
            ("label".to_string(), KwValue::Str("a, \"b\"".into())),
            ("seed_offset".to_string(), KwValue::Int(3)),
        ];
        let t = task(kwargs.clone());
        assert_eq!(
            t.name(),
            r#"gymnasium:LunarLander-v3(continuous=true, gravity=-9.5, label="a, \"b\"", seed_offset=3)"#
        );
        assert_eq!(GymTask::parse_name(&t.name()).unwrap(), ("LunarLander-v3".to_string(), kwargs));
        assert_eq!(GymTask::parse_name("gymnasium:CartPole-v1").unwrap().0, "CartPole-v1");
    }

    #[test]
    fn bad_ids_and_keywords_are_refused_by_name() {
        let err = |text: &str| GymTask::parse_name(text).unwrap_err().to_string();
        assert!(err("gymnasium:").contains("must be a Gymnasium id"));
        assert!(err("gymnasium:X-v0(a=1, a=2)").contains("keyword `a` is given twice"));
        assert!(err("gymnasium:X-v0(a=[1])").contains("boolean, number or string"));
        assert!(err("gymnasium:X-v0(a b=1)").contains("not a Python identifier"));
    }
}
