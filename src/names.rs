//! How a name a user writes meets a name the tool knows: letter case and the choice of `-`, `_`
//! or nothing between words do not matter (`sequential_transfer`, `Epsilon-Greedy`, `mfea-2`,
//! `test-episodes` all name what the tool spells `sequential-transfer`, `epsilon_greedy`,
//! `mfea2`, `test_episodes`), and an unknown name is answered with the known ones closest to it.
//!
//! Pure. Not here: what the names are (each list belongs to its owner: algorithms, environments,
//! settings keys, ...).

/// The form two spellings of one name share: lower case, without `-` and `_`.
fn folded(name: &str) -> String {
    name.chars().filter(|c| !matches!(c, '-' | '_')).flat_map(char::to_lowercase).collect()
}

/// Whether `written` is a spelling of `known`.
pub fn same(written: &str, known: &str) -> bool {
    folded(written) == folded(known)
}

/// The known name `written` spells, if any.
pub fn find<'a>(written: &str, known: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let wanted = folded(written);
    known.into_iter().find(|k| folded(k) == wanted)
}

/// Edits (insertions, deletions, substitutions, swaps of neighbours) from `a` to `b`.
fn distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    // Three rows of the table: two back (for swaps), the last, the current.
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut last: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut row = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let substitution = last[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            row[j] = substitution.min(last[j] + 1).min(row[j - 1] + 1);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                row[j] = row[j].min(before[j - 2] + 1);
            }
        }
        before = std::mem::replace(&mut last, row);
    }
    last[b.len()]
}

/// Up to three known names closest to `written`, closest first: those within a third of its
/// length in edits (at least one), or that start with it or it with them.
pub fn closest<'a>(written: &str, known: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let wanted = folded(written);
    let limit = (wanted.chars().count() / 3).max(1);
    let mut near: Vec<(usize, &'a str)> = known
        .into_iter()
        .filter_map(|k| {
            let candidate = folded(k);
            let d = distance(&wanted, &candidate);
            let prefix =
                wanted.len() >= 3 && (candidate.starts_with(&wanted) || wanted.starts_with(&candidate));
            (d <= limit || prefix).then_some((d, k))
        })
        .collect();
    near.sort();
    near.dedup_by(|a, b| a.1 == b.1);
    near.into_iter().take(3).map(|(_, k)| k).collect()
}

/// `; did you mean `x`?` (or `x` or `y`), or nothing where no known name is close.
pub fn did_you_mean<'a>(written: &str, known: impl IntoIterator<Item = &'a str>) -> String {
    let near: Vec<String> = closest(written, known).into_iter().map(|k| format!("`{k}`")).collect();
    match near.as_slice() {
        [] => String::new(),
        [one] => format!("; did you mean {one}?"),
        [rest @ .., last] => format!("; did you mean {} or {last}?", rest.join(", ")),
    }
}

/// An enum of algorithms, each variant with its name and (if it has any) its options, written
/// once: the enum, `NAMES` in the list's order (the order comparisons list them), `name` and
/// `parse` (the variant of a name, its options at their `Default`) all follow from the list, so
/// no list of names is kept by hand beside it.
macro_rules! algorithms {
    (
        $(#[$meta:meta])*
        pub enum $enum:ident {
            $( $(#[$doc:meta])* $variant:ident $(($options:ty))? = $name:literal, )*
        }
    ) => {
        $(#[$meta])*
        pub enum $enum {
            $( $(#[$doc])* $variant $(($options))?, )*
        }

        impl $enum {
            /// Every name, in the order comparisons list them.
            pub const NAMES: [&'static str; [$($name),*].len()] = [$($name),*];

            /// The name, as the `algorithm` key writes it.
            pub fn name(&self) -> &'static str {
                match self {
                    $($enum::$variant { .. } => $name,)*
                }
            }

            /// The algorithm of this name with its default options.
            pub fn parse(name: &str) -> Option<Self> {
                match name {
                    $($name => Some($enum::$variant $((<$options>::default()))?),)*
                    _ => None,
                }
            }
        }
    };
}
pub(crate) use algorithms;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings_differ_only_in_case_and_word_separators() {
        assert!(same("mfea-2", "mfea2") && same("Epsilon-Greedy", "epsilon_greedy"));
        assert!(same("sequential_transfer", "sequential-transfer") && !same("mfea", "mfea2"));
        assert_eq!(find("PER-TASK", ["global", "per_task"]), Some("per_task"));
    }

    #[test]
    fn an_unknown_name_is_answered_with_the_closest_known_ones() {
        let keys = ["population", "generations", "episodes", "test_episodes", "rmp"];
        assert_eq!(closest("populaton", keys), ["population"]);
        assert_eq!(closest("genrations", keys), ["generations"]);
        assert_eq!(closest("episode", keys), ["episodes"]);
        assert_eq!(did_you_mean("xyz", keys), "");
        assert_eq!(did_you_mean("rnp", keys), "; did you mean `rmp`?");
        assert_eq!(distance("ab", "ba"), 1);
        assert_eq!(closest("cec2017", ["cartpole", "cec17", "gymnasium"]), ["cec17"]);
    }
}
