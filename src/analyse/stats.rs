//! Summary statistics and the tables they fill, with one writer per format (Markdown, CSV,
//! LaTeX), so every table is produced the same way in each.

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

/// How much of a budget (evaluations, env steps) the runs that reached a level spent:
/// "mean ± std (reached/runs)", or "not reached (0/runs)".
pub fn reach_cell(values: &[f64], runs: usize) -> String {
    match Stats::of(values) {
        None => format!("not reached (0/{runs})"),
        Some(s) => format!("{:.0} ± {:.0} ({}/{runs})", s.mean, s.std, s.n),
    }
}

/// A table: a title, a header row and rows of cells (already formatted).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new(title: impl Into<String>, header: &[&str]) -> Self {
        Self { title: title.into(), header: header.iter().map(|h| h.to_string()).collect(), rows: Vec::new() }
    }

    pub fn push(&mut self, row: Vec<String>) {
        self.rows.push(row);
    }

    pub fn markdown(&self) -> String {
        let mut out = format!(
            "### {}\n\n| {} |\n|{}\n",
            self.title,
            self.header.join(" | "),
            "---|".repeat(self.header.len())
        );
        for row in &self.rows {
            out.push_str(&format!("| {} |\n", row.join(" | ")));
        }
        out
    }

    pub fn csv(&self) -> String {
        let quote = |cell: &String| {
            if cell.contains([',', '"', '\n']) {
                format!("\"{}\"", cell.replace('"', "\"\""))
            } else {
                cell.clone()
            }
        };
        let line = |cells: &[String]| cells.iter().map(quote).collect::<Vec<_>>().join(",") + "\n";
        std::iter::once(line(&self.header)).chain(self.rows.iter().map(|r| line(r))).collect()
    }

    pub fn latex(&self) -> String {
        let escape = |s: &String| s.replace('_', "\\_").replace('%', "\\%").replace('±', "$\\pm$");
        let mut out = format!(
            "% {}\n\\begin{{tabular}}{{l{}}}\n\\hline\n{} \\\\\n\\hline\n",
            self.title,
            "r".repeat(self.header.len().saturating_sub(1)),
            self.header.iter().map(escape).collect::<Vec<_>>().join(" & ")
        );
        for row in &self.rows {
            out.push_str(&format!("{} \\\\\n", row.iter().map(escape).collect::<Vec<_>>().join(" & ")));
        }
        out.push_str("\\hline\n\\end{tabular}\n");
        out
    }
}

/// `mean ± std` with two decimals, or a dash.
pub fn mean_std(stats: Option<Stats>) -> String {
    stats.map_or("–".to_string(), |s| format!("{:.2} ± {:.2}", s.mean, s.std))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_are_the_pooled_mean_and_population_std() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((s.n, s.mean), (4, 2.5));
        assert!((s.std - 1.118_033_988_749_895).abs() < 1e-15);
        assert!(Stats::of(&[]).is_none());
    }

    #[test]
    fn every_format_writes_every_cell() {
        let mut t = Table::new("Returns", &["task", "mean"]);
        t.push(vec!["cartpole:A".into(), "1.00 ± 0.50".into()]);
        t.push(vec!["a,b".into(), "x".into()]);
        assert!(t.markdown().contains("| cartpole:A | 1.00 ± 0.50 |"));
        assert_eq!(t.csv(), "task,mean\ncartpole:A,1.00 ± 0.50\n\"a,b\",x\n");
        assert!(t.latex().contains("cartpole:A & 1.00 $\\pm$ 0.50 \\\\"));
    }
}
