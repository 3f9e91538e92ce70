//! Two plots, written as plain SVG: a heat map of a matrix with its values printed in the cells,
//! and line charts with a shaded band (mean ± std). Self-contained files, readable at a glance
//! in any browser; no fonts or rendering libraries needed.

use std::fmt::Write;

pub(super) use crate::render::escape;

/// White to dark blue.
fn shade(t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let channel = |from: f64, to: f64| (from + (to - from) * t).round() as u8;
    format!("#{:02x}{:02x}{:02x}", channel(255.0, 8.0), channel(255.0, 48.0), channel(255.0, 107.0))
}

/// A heat map of percentages `values[row][column]` (NaN for no data, grey, which `missing`
/// explains), with labels; the colour runs from white at 0 to dark blue at the largest value,
/// printed in the legend.
pub(crate) fn heat_map(
    title: &str,
    labels: &[String],
    values: &[Vec<f64>],
    (row_axis, column_axis): (&str, &str),
    missing: &str,
) -> String {
    let n = labels.len();
    let cell = 56.0;
    let longest = labels.iter().map(|l| l.len()).max().unwrap_or(0) as f64;
    let left = 20.0 + 7.5 * longest;
    let top = 70.0 + 5.5 * longest;
    // Wide enough for the grid, the title and the legend line.
    let width = (left + cell * n as f64 + 20.0 + 5.5 * longest)
        .max(20.0 + 8.5 * title.len() as f64)
        .max(20.0 + 6.0 * (row_axis.len() + column_axis.len() + missing.len() + 50) as f64);
    let height = top + cell * n as f64 + 40.0;
    let darkest = values.iter().flatten().copied().filter(|v| v.is_finite()).fold(1.0, f64::max);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{:.0}" y="24" font-size="15" font-weight="bold">{}</text>"#,
        10.0,
        escape(title)
    );
    let _ = writeln!(
        s,
        r#"<text x="10" y="42" fill="dimgray">rows: {}; columns: {}; darkest = {darkest:.1} %, grey = {}</text>"#,
        escape(row_axis),
        escape(column_axis),
        escape(missing)
    );
    for (i, label) in labels.iter().enumerate() {
        let y = top + cell * (i as f64 + 0.5) + 4.0;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{y:.1}" text-anchor="end">{}</text>"#,
            left - 6.0,
            escape(label)
        );
        let x = left + cell * (i as f64 + 0.5);
        let _ = writeln!(
            s,
            r#"<text transform="translate({x:.1},{:.1}) rotate(-45)">{}</text>"#,
            top - 6.0,
            escape(label)
        );
    }
    for (r, row) in values.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            let (x, y) = (left + cell * c as f64, top + cell * r as f64);
            let fill = if v.is_nan() { "#eeeeee".to_string() } else { shade(v / darkest) };
            let _ = writeln!(
                s,
                r#"<rect x="{x:.1}" y="{y:.1}" width="{cell}" height="{cell}" fill="{fill}" stroke="white"/>"#
            );
            let text = if v.is_nan() { "–".to_string() } else { format!("{v:.1}") };
            let ink = if v / darkest > 0.55 { "white" } else { "black" };
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="{ink}">{text}</text>"#,
                x + cell / 2.0,
                y + cell / 2.0 + 4.0
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// One line of a chart: x values, mean and std per point.
#[derive(Clone)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

pub(super) const COLOURS: [&str; 12] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
    "#17becf", "#393b79", "#637939",
];

/// Small multiples: one panel per series (tasks have different return scales), each a line of
/// the mean with a band of ± std.
pub(crate) fn line_panels(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    let panels: Vec<Panel> =
        series.iter().map(|s| Panel { label: s.label.clone(), lines: std::slice::from_ref(s) }).collect();
    panels_svg(title, x_label, y_label, &panels, None)
}

/// One panel of several lines.
pub(crate) struct Panel<'a> {
    pub label: String,
    pub lines: &'a [Series],
}

/// Small multiples with several lines per panel (the same line labels in every panel, e.g.
/// one per algorithm), coloured by line and named in a legend.
pub(crate) fn compared_panels(title: &str, x_label: &str, y_label: &str, panels: &[Panel]) -> String {
    let legend: Vec<String> =
        panels.first().map_or(Vec::new(), |p| p.lines.iter().map(|l| l.label.clone()).collect());
    panels_svg(title, x_label, y_label, panels, Some(&legend))
}

fn panels_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[Panel],
    legend: Option<&[String]>,
) -> String {
    let (panel_w, panel_h, columns) = (330.0, 220.0, 3usize);
    let rows = panels.len().div_ceil(columns).max(1);
    let width = panel_w * columns as f64 + 20.0;
    // The legend's entries left to right above the panels (never over data), wrapping at the
    // right edge.
    let mut entries = Vec::new();
    let (mut entry_x, mut entry_y) = (10.0, 47.0);
    for label in legend.unwrap_or(&[]) {
        let entry_w = 30.0 + 6.5 * label.len() as f64;
        if entry_x + entry_w > width && entry_x > 10.0 {
            (entry_x, entry_y) = (10.0, entry_y + 16.0);
        }
        entries.push((entry_x, entry_y, label));
        entry_x += entry_w;
    }
    let top = entries.last().map_or(50.0, |e| e.1 + 19.0);
    let height = top + rows as f64 * (panel_h + 30.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(s, r#"<text x="10" y="22" font-size="15" font-weight="bold">{}</text>"#, escape(title));
    let _ = writeln!(s, r#"<text x="10" y="38" fill="dimgray">line: mean over runs; band: ± std</text>"#);
    for (i, (x, y, label)) in entries.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let _ = writeln!(s, r#"<rect x="{x:.1}" y="{y:.1}" width="12" height="4" fill="{colour}"/>"#);
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, x + 16.0, y + 6.0, escape(label));
    }
    for (k, panel) in panels.iter().enumerate() {
        let (ox, oy) = (10.0 + panel_w * (k % columns) as f64, top + (panel_h + 30.0) * (k / columns) as f64);
        let (plot_x, plot_y, plot_w, plot_h) = (ox + 62.0, oy + 20.0, panel_w - 80.0, panel_h - 62.0);
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-weight="bold">{}</text>"#,
            plot_x,
            oy + 12.0,
            escape(&panel.label)
        );
        let finite = |values: Vec<f64>| values.into_iter().filter(|v| v.is_finite()).collect::<Vec<_>>();
        let band = |sign: f64| {
            finite(
                panel
                    .lines
                    .iter()
                    .flat_map(|l| l.mean.iter().zip(&l.std).map(move |(m, d)| m + sign * d))
                    .collect(),
            )
        };
        let (low, high) = (band(-1.0), band(1.0));
        let xs = finite(panel.lines.iter().flat_map(|l| l.x.iter().copied()).collect());
        let (Some(y_axis), Some(x_axis)) =
            (Ticks::covering(low.iter().chain(&high).copied()), Ticks::covering(xs.iter().copied()))
        else {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" fill="dimgray">no data</text>"#,
                plot_x + 10.0,
                plot_y + plot_h / 2.0
            );
            continue;
        };
        let px = |x: f64| plot_x + plot_w * x_axis.fraction(x);
        let py = |y: f64| plot_y + plot_h * (1.0 - y_axis.fraction(y));
        for &v in &y_axis.values {
            let y = py(v);
            let _ = writeln!(
                s,
                r##"<line x1="{plot_x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e6e6e6"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                plot_x + plot_w,
                plot_x - 4.0,
                y + 4.0,
                y_axis.label(v)
            );
        }
        for &v in &x_axis.values {
            let x = px(v);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{plot_y:.1}" x2="{x:.1}" y2="{:.1}" stroke="#e6e6e6"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
                plot_y + plot_h,
                plot_y + plot_h + 14.0,
                x_axis.label(v)
            );
        }
        let _ = writeln!(
            s,
            r#"<rect x="{plot_x:.1}" y="{plot_y:.1}" width="{plot_w:.1}" height="{plot_h:.1}" fill="none" stroke="darkgray"/>"#
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="dimgray">{}</text>"#,
            plot_x + plot_w / 2.0,
            plot_y + plot_h + 30.0,
            escape(x_label)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate({:.1},{:.1}) rotate(-90)" text-anchor="middle" fill="dimgray">{}</text>"#,
            ox + 12.0,
            plot_y + plot_h / 2.0,
            escape(y_label)
        );
        for (i, line) in panel.lines.iter().enumerate() {
            let colour = COLOURS[if legend.is_some() { i } else { k } % COLOURS.len()];
            let upper: Vec<String> = line
                .x
                .iter()
                .zip(line.mean.iter().zip(&line.std))
                .map(|(&x, (m, d))| format!("{:.1},{:.1}", px(x), py(m + d)))
                .collect();
            let lower: Vec<String> = line
                .x
                .iter()
                .zip(line.mean.iter().zip(&line.std))
                .rev()
                .map(|(&x, (m, d))| format!("{:.1},{:.1}", px(x), py(m - d)))
                .collect();
            let _ = writeln!(
                s,
                r#"<polygon points="{} {}" fill="{colour}" fill-opacity="0.15" stroke="none"/>"#,
                upper.join(" "),
                lower.join(" ")
            );
            let points: Vec<String> =
                line.x.iter().zip(&line.mean).map(|(&x, &m)| format!("{:.1},{:.1}", px(x), py(m))).collect();
            let _ = writeln!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="2"/>"#,
                points.join(" ")
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// An axis: ticks at round numbers (1, 2 or 5 times a power of ten) that span the data.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Ticks {
    pub values: Vec<f64>,
    step: f64,
}

impl Ticks {
    /// About five round ticks from at or below the smallest value to at or above the largest;
    /// `None` without a finite value.
    pub(crate) fn covering(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.into_iter().filter(|v| v.is_finite()) {
            (low, high) = (low.min(v), high.max(v));
        }
        if !(low.is_finite() && high.is_finite()) {
            return None;
        }
        if high - low < 1e-9 * low.abs().max(1.0) {
            (low, high) = (low - 1.0, high + 1.0);
        }
        let raw = (high - low) / 5.0;
        let power = 10f64.powf(raw.log10().floor());
        let step =
            [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * power).find(|s| *s >= raw).unwrap_or(10.0 * power);
        let first = (low / step).floor() as i64;
        let last = (high / step).ceil() as i64;
        let values = (first..=last).map(|i| i as f64 * step).collect();
        Some(Self { values, step })
    }

    /// Where `v` falls between the first and the last tick, from 0 to 1.
    pub fn fraction(&self, v: f64) -> f64 {
        let (first, last) = (self.values[0], self.values[self.values.len() - 1]);
        (v - first) / (last - first)
    }

    /// A tick's label: as many decimals as the step needs, thousands as k and millions as M.
    pub fn label(&self, v: f64) -> String {
        if v.abs() < self.step * 1e-6 {
            return "0".to_string();
        }
        let (scaled, suffix, step) = if self.step >= 1e6 {
            (v / 1e6, "M", self.step / 1e6)
        } else if self.step >= 1e3 {
            (v / 1e3, "k", self.step / 1e3)
        } else {
            (v, "", self.step)
        };
        let decimals = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
        format!("{scaled:.decimals$}{suffix}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers_that_span_the_data() {
        let ticks = Ticks::covering([-3.2, 187.0]).unwrap();
        assert_eq!(ticks.values, vec![-50.0, 0.0, 50.0, 100.0, 150.0, 200.0]);
        assert_eq!(ticks.label(150.0), "150");
        let ticks = Ticks::covering([0.12, 0.93]).unwrap();
        assert_eq!(ticks.values.first(), Some(&0.0));
        assert_eq!(ticks.label(ticks.values[1]), "0.2");
        let ticks = Ticks::covering([60.0, 9000.0]).unwrap();
        assert_eq!(ticks.label(ticks.values[1]), "2k");
        assert_eq!(ticks.label(0.0), "0");
    }

    #[test]
    fn a_flat_series_still_gets_an_axis_and_no_values_get_none() {
        let ticks = Ticks::covering([500.0, 500.0]).unwrap();
        assert!(ticks.values[0] < 500.0 && *ticks.values.last().unwrap() > 500.0);
        assert!(Ticks::covering([f64::NAN]).is_none());
    }

    #[test]
    fn panels_have_axis_titles_grid_lines_and_tick_labels() {
        let series = Series {
            label: "cartpole:A".into(),
            x: vec![60.0, 120.0, 180.0],
            mean: vec![10.0, 90.0, 200.0],
            std: vec![1.0; 3],
        };
        let svg = line_panels("t", "evaluations", "best fitness (mean return)", &[series]);
        assert!(svg.contains(">evaluations<") && svg.contains(">best fitness (mean return)<"));
        assert!(svg.contains(r##"stroke="#e6e6e6""##));
        assert!(svg.contains(">200<") && svg.contains(">100<"));
    }
}
