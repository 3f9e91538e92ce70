//! Summary statistics and the tables they fill. A table holds typed cells ([`Cell`]); it is
//! read two ways from the same cells: formatted for people (Markdown, LaTeX, the report: "300.00
//! ± 0.00", "24 %") and as plain columns for machines ([`Table::machine`]: one number per cell,
//! snake_case names), which the analysis writes as CSV and Parquet. No file is written here.

/// Mean and (population) standard deviation of pooled values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
}

impl Stats {
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        Some(Self { n, mean, std })
    }
}

/// The values in ascending order (NaN last).
pub fn sorted(values: &[f64]) -> Vec<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted
}

/// The median of values already sorted.
pub fn median(sorted: &[f64]) -> Option<f64> {
    let n = sorted.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(sorted[n / 2]),
        _ => Some((sorted[n / 2 - 1] + sorted[n / 2]) / 2.0),
    }
}

/// The two-sided p-value of the Wilcoxon rank-sum (Mann-Whitney) test of `a` against `b`:
/// ranks over both samples with ties averaged, the normal approximation without continuity
/// correction and with the variance corrected for ties (as scipy's `mannwhitneyu(...,
/// method="asymptotic", use_continuity=False)`). `None` when a sample is empty; 1 when every
/// value is the same.
pub fn rank_sum_p(a: &[f64], b: &[f64]) -> Option<f64> {
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mut all: Vec<(f64, bool)> =
        a.iter().map(|&v| (v, true)).chain(b.iter().map(|&v| (v, false))).collect();
    all.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut rank_sum, mut ties, mut i) = (0.0, 0.0, 0);
    while i < all.len() {
        let j = (i..all.len()).find(|&j| all[j].0 != all[i].0).unwrap_or(all.len());
        // Ranks i + 1 ..= j share their average.
        let (t, average) = ((j - i) as f64, (i + 1 + j) as f64 / 2.0);
        rank_sum += average * all[i..j].iter().filter(|x| x.1).count() as f64;
        ties += t * t * t - t;
        i = j;
    }
    let n = n1 + n2;
    let variance = n1 * n2 / 12.0 * ((n + 1.0) - ties / (n * (n - 1.0)));
    if variance <= 0.0 {
        return Some(1.0);
    }
    let z = (rank_sum - n1 * (n + 1.0) / 2.0) / variance.sqrt();
    Some(libm::erfc(z.abs() / std::f64::consts::SQRT_2))
}

use crate::vecmath::fixed;

/// What a missing value reads as.
const DASH: &str = "–";

/// One value of a table. The variant fixes how it reads and which machine columns it fills;
/// every cell of a column has the same variant.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Text; `None` reads as a dash and is null for machines.
    Text(Option<String>),
    /// A whole number.
    Count(Option<u64>),
    /// A number shown with `decimals` digits; machines get it unrounded.
    Number { value: Option<f64>, decimals: usize },
    /// A percentage, "24 %" (or "+11.4 %" when `signed`); machines get the number of percent.
    Percent { value: Option<f64>, decimals: usize, signed: bool },
    /// "mean ± std" with two decimals; machines: `<name>_mean`, `<name>_std`.
    MeanStd(Option<Stats>),
    /// What the runs that reached a level spent: "mean ± std (reached/runs)", or "not reached
    /// (0/runs)" (a dash for no runs); machines: `<name>_mean`, `<name>_std`, `<name>_reached`
    /// (runs that reached).
    Reach { reached: Option<Stats>, runs: usize },
    /// Runs counted, and apart from them those left out because they diverged: "2", or "2 (+1
    /// diverged)"; machines: `<name>`, `<name>_diverged`.
    Runs { counted: usize, diverged: usize },
    /// A whole-number span: "200" where both ends agree, else "100 to 200"; machines:
    /// `<name>_min`, `<name>_max`.
    Span(Option<(u64, u64)>),
}

impl Cell {
    pub fn text(text: impl Into<String>) -> Self {
        Self::Text(Some(text.into()))
    }

    pub fn count(n: impl TryInto<u64>) -> Self {
        Self::Count(n.try_into().ok())
    }

    pub fn number(value: f64, decimals: usize) -> Self {
        Self::Number { value: Some(value).filter(|v| v.is_finite()), decimals }
    }

    pub(crate) fn maybe_number(value: Option<f64>, decimals: usize) -> Self {
        Self::Number { value: value.filter(|v| v.is_finite()), decimals }
    }

    pub(crate) fn percent(value: Option<f64>, decimals: usize, signed: bool) -> Self {
        Self::Percent { value: value.filter(|v| v.is_finite()), decimals, signed }
    }

    /// How much of a budget the runs that reached a level spent (`values`, one per such run).
    pub fn reach(values: &[f64], runs: usize) -> Self {
        Self::Reach { reached: Stats::of(values), runs }
    }

    /// How it reads in Markdown, LaTeX and the report.
    pub fn display(&self) -> String {
        match self {
            Self::Text(text) => text.clone().unwrap_or_else(|| DASH.to_string()),
            Self::Count(n) => n.map_or(DASH.to_string(), |n| n.to_string()),
            Self::Number { value, decimals } => value.map_or(DASH.to_string(), |v| fixed(v, *decimals)),
            Self::Percent { value: None, .. } => DASH.to_string(),
            Self::Percent { value: Some(v), decimals, signed: true } => format!("{v:+.decimals$} %"),
            Self::Percent { value: Some(v), decimals, signed: false } => {
                format!("{} %", fixed(*v, *decimals))
            }
            Self::MeanStd(stats) => {
                stats.map_or(DASH.to_string(), |s| format!("{} ± {:.2}", fixed(s.mean, 2), s.std))
            }
            Self::Reach { runs: 0, .. } => DASH.to_string(),
            Self::Reach { reached: None, runs } => format!("not reached (0/{runs})"),
            Self::Reach { reached: Some(s), runs } => {
                format!("{:.0} ± {:.0} ({}/{runs})", s.mean, s.std, s.n)
            }
            Self::Runs { counted, diverged: 0 } => counted.to_string(),
            Self::Runs { counted, diverged } => format!("{counted} (+{diverged} diverged)"),
            Self::Span(None) => DASH.to_string(),
            Self::Span(Some((low, high))) if low == high => low.to_string(),
            Self::Span(Some((low, high))) => format!("{low} to {high}"),
        }
    }

    /// Its machine columns: (suffix to the column's name, type) in order.
    fn parts(&self) -> &'static [(&'static str, Kind)] {
        match self {
            Self::Text(_) => &[("", Kind::Text)],
            Self::Count(_) => &[("", Kind::Integer)],
            Self::Number { .. } | Self::Percent { .. } => &[("", Kind::Real)],
            Self::MeanStd(_) => &[("_mean", Kind::Real), ("_std", Kind::Real)],
            Self::Reach { .. } => &[("_mean", Kind::Real), ("_std", Kind::Real), ("_reached", Kind::Integer)],
            Self::Runs { .. } => &[("", Kind::Integer), ("_diverged", Kind::Integer)],
            Self::Span(_) => &[("_min", Kind::Integer), ("_max", Kind::Integer)],
        }
    }

    /// Its machine values, one per part.
    fn values(&self) -> Vec<Value> {
        let real = |v: Option<f64>| v.map_or(Value::Null, Value::Real);
        match self {
            Self::Text(text) => vec![text.clone().map_or(Value::Null, Value::Text)],
            Self::Count(n) => vec![n.map_or(Value::Null, Value::Integer)],
            Self::Number { value, .. } | Self::Percent { value, .. } => vec![real(*value)],
            Self::MeanStd(s) => vec![real(s.map(|s| s.mean)), real(s.map(|s| s.std))],
            // No runs: nothing was tried, so no count of runs that reached either.
            Self::Reach { runs: 0, .. } => vec![Value::Null; 3],
            Self::Reach { reached, .. } => vec![
                real(reached.map(|s| s.mean)),
                real(reached.map(|s| s.std)),
                Value::Integer(reached.map_or(0, |s| s.n as u64)),
            ],
            Self::Runs { counted, diverged } => {
                vec![Value::Integer(*counted as u64), Value::Integer(*diverged as u64)]
            }
            Self::Span(span) => vec![
                span.map_or(Value::Null, |s| Value::Integer(s.0)),
                span.map_or(Value::Null, |s| Value::Integer(s.1)),
            ],
        }
    }
}

/// A machine column's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Text,
    Integer,
    Real,
}

/// A machine value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Null,
    Text(String),
    Integer(u64),
    Real(f64),
}

/// One machine column: its name, type and a value per row.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineColumn {
    pub name: String,
    pub kind: Kind,
    pub values: Vec<Value>,
}

/// A table: a title, its columns (a heading for people, a snake_case name for machines) and
/// rows of typed cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub names: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// `columns`: (heading, machine name) pairs.
    pub fn new(title: impl Into<String>, columns: &[(&str, &str)]) -> Self {
        Self {
            title: title.into(),
            header: columns.iter().map(|c| c.0.to_string()).collect(),
            names: columns.iter().map(|c| c.1.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Adds a row. A row of the wrong width, or a cell of another variant than its column's
    /// first, is a bug in the table's code.
    pub fn push(&mut self, row: Vec<Cell>) {
        assert_eq!(row.len(), self.header.len(), "a row of table {:?} has the wrong width", self.title);
        if let Some(first) = self.rows.first() {
            for (k, (a, b)) in first.iter().zip(&row).enumerate() {
                assert_eq!(
                    std::mem::discriminant(a),
                    std::mem::discriminant(b),
                    "column {} of table {:?} mixes kinds of cell",
                    self.names[k],
                    self.title
                );
            }
        }
        self.rows.push(row);
    }

    /// Row `i` as it reads.
    pub(crate) fn display_row(&self, i: usize) -> Vec<String> {
        self.rows[i].iter().map(Cell::display).collect()
    }

    pub(crate) fn markdown(&self) -> String {
        let mut out = format!(
            "### {}\n\n| {} |\n|{}\n",
            self.title,
            self.header.join(" | "),
            "---|".repeat(self.header.len())
        );
        for i in 0..self.rows.len() {
            out.push_str(&format!("| {} |\n", self.display_row(i).join(" | ")));
        }
        out
    }

    /// The machine columns. A table without rows has none to type its columns by: each
    /// column is then one text column of its name.
    pub fn machine(&self) -> Vec<MachineColumn> {
        let Some(first) = self.rows.first() else {
            return self
                .names
                .iter()
                .map(|name| MachineColumn { name: name.clone(), kind: Kind::Text, values: Vec::new() })
                .collect();
        };
        let mut columns = Vec::new();
        for (k, cell) in first.iter().enumerate() {
            for (part, (suffix, kind)) in cell.parts().iter().enumerate() {
                let values = self.rows.iter().map(|row| row[k].values().swap_remove(part)).collect();
                columns.push(MachineColumn {
                    name: format!("{}{suffix}", self.names[k]),
                    kind: *kind,
                    values,
                });
            }
        }
        columns
    }

    /// The machine columns as CSV: nulls empty, reals in full (the shortest form that reads
    /// back to the same f64).
    pub fn csv(&self) -> String {
        let quote = |cell: &str| {
            if cell.contains([',', '"', '\n']) {
                format!("\"{}\"", cell.replace('"', "\"\""))
            } else {
                cell.to_string()
            }
        };
        let columns = self.machine();
        let mut out = columns.iter().map(|c| quote(&c.name)).collect::<Vec<_>>().join(",") + "\n";
        for i in 0..self.rows.len() {
            let cells: Vec<String> = columns
                .iter()
                .map(|c| match &c.values[i] {
                    Value::Null => String::new(),
                    Value::Text(t) => quote(t),
                    Value::Integer(n) => n.to_string(),
                    Value::Real(v) => v.to_string(),
                })
                .collect();
            out.push_str(&(cells.join(",") + "\n"));
        }
        out
    }

    pub(crate) fn latex(&self) -> String {
        let escape = |s: &String| s.replace('_', "\\_").replace('%', "\\%").replace('±', "$\\pm$");
        let mut out = format!(
            "% {}\n\\begin{{tabular}}{{l{}}}\n\\hline\n{} \\\\\n\\hline\n",
            self.title,
            "r".repeat(self.header.len().saturating_sub(1)),
            self.header.iter().map(escape).collect::<Vec<_>>().join(" & ")
        );
        for i in 0..self.rows.len() {
            out.push_str(&format!(
                "{} \\\\\n",
                self.display_row(i).iter().map(escape).collect::<Vec<_>>().join(" & ")
            ));
        }
        out.push_str("\\hline\n\\end{tabular}\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rank_sum_test_averages_tied_ranks_and_corrects_the_variance_for_them() {
        // scipy.stats.mannwhitneyu(a, b, method="asymptotic", use_continuity=False).pvalue
        let p = rank_sum_p(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).unwrap();
        assert!((p - 0.049_534_613_435_626_74).abs() < 1e-12, "{p}");
        assert_eq!(rank_sum_p(&[6.0, 5.0, 4.0], &[3.0, 2.0, 1.0]), Some(p));
        let tied = rank_sum_p(&[1.0, 1.0, 2.0], &[1.0, 3.0, 3.0]).unwrap();
        assert!((tied - 0.238_592_829_316_435_5).abs() < 1e-12, "{tied}");
        assert_eq!(rank_sum_p(&[2.0, 2.0], &[2.0]), Some(1.0));
        assert_eq!(rank_sum_p(&[], &[1.0]), None);
        assert_eq!(median(&sorted(&[3.0, 1.0, 2.0, 10.0])), Some(2.5));
    }

    #[test]
    fn stats_are_the_pooled_mean_and_population_std() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((s.n, s.mean), (4, 2.5));
        assert!((s.std - 1.118_033_988_749_895).abs() < 1e-15);
        assert!(Stats::of(&[]).is_none());
    }

    #[test]
    fn people_read_formatted_cells_and_machines_read_one_number_per_column() {
        let mut t = Table::new(
            "Returns",
            &[
                ("task", "task"),
                ("test return", "test_return"),
                ("to 90 %", "to_90_percent"),
                ("runs", "runs"),
            ],
        );
        let stats = Stats { n: 4, mean: 1.0, std: 0.5 };
        t.push(vec![
            Cell::text("cartpole:A"),
            Cell::MeanStd(Some(stats)),
            Cell::reach(&[840.0], 2),
            Cell::Runs { counted: 2, diverged: 1 },
        ]);
        t.push(vec![
            Cell::text("a,b"),
            Cell::MeanStd(None),
            Cell::reach(&[], 2),
            Cell::Runs { counted: 3, diverged: 0 },
        ]);
        assert!(t.markdown().contains("| cartpole:A | 1.00 ± 0.50 | 840 ± 0 (1/2) | 2 (+1 diverged) |"));
        assert!(t.markdown().contains("| a,b | – | not reached (0/2) | 3 |"));
        assert_eq!(
            t.csv(),
            "task,test_return_mean,test_return_std,to_90_percent_mean,to_90_percent_std,to_90_percent_reached,runs,runs_diverged\n\
             cartpole:A,1,0.5,840,0,1,2,1\n\"a,b\",,,,,0,3,0\n"
        );
        assert!(t.latex().contains("cartpole:A & 1.00 $\\pm$ 0.50 & 840 $\\pm$ 0 (1/2)"));
    }

    #[test]
    fn percentages_and_spans_read_with_their_units_and_give_plain_numbers() {
        let mut t = Table::new(
            "t",
            &[("recovered", "recovered_percent"), ("change", "change_percent"), ("steps", "steps")],
        );
        t.push(vec![
            Cell::percent(Some(24.4), 0, false),
            Cell::percent(Some(11.44), 1, true),
            Cell::Span(Some((100, 200))),
        ]);
        t.push(vec![
            Cell::percent(Some(f64::NAN), 0, false),
            Cell::percent(Some(-3.0), 1, true),
            Cell::Span(Some((200, 200))),
        ]);
        assert_eq!(t.display_row(0), ["24 %", "+11.4 %", "100 to 200"]);
        assert_eq!(t.display_row(1), ["–", "-3.0 %", "200"]);
        assert_eq!(
            t.csv(),
            "recovered_percent,change_percent,steps_min,steps_max\n24.4,11.44,100,200\n,-3,200,200\n"
        );
    }

    #[test]
    #[should_panic(expected = "mixes kinds of cell")]
    fn a_column_holds_one_kind_of_cell() {
        let mut t = Table::new("t", &[("a", "a")]);
        t.push(vec![Cell::count(1u64)]);
        t.push(vec![Cell::text("x")]);
    }
}
