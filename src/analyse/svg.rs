//! Two plots, written as plain SVG: a heat map of a matrix with its values printed in the cells,
//! and line charts with a shaded band (mean ± std). Self-contained files, readable at a glance
//! in any browser; no fonts or rendering libraries needed.

use std::fmt::Write;

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// White to dark blue.
fn shade(t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let channel = |from: f64, to: f64| (from + (to - from) * t).round() as u8;
    format!("#{:02x}{:02x}{:02x}", channel(255.0, 8.0), channel(255.0, 48.0), channel(255.0, 107.0))
}

/// A heat map of percentages `values[row][column]` (NaN for no data, grey, which `missing`
/// explains), with labels; the colour runs from white at 0 to dark blue at the largest value,
/// printed in the legend.
pub fn heat_map(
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
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" font-family="sans-serif" font-size="12">"#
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

const COLOURS: [&str; 12] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
    "#17becf", "#393b79", "#637939",
];

/// Small multiples: one panel per series (tasks have different return scales), each a line of
/// the mean with a band of ± std.
pub fn line_panels(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    let panels: Vec<Panel> =
        series.iter().map(|s| Panel { label: s.label.clone(), lines: std::slice::from_ref(s) }).collect();
    panels_svg(title, x_label, y_label, &panels, None)
}

/// One panel of several lines.
pub struct Panel<'a> {
    pub label: String,
    pub lines: &'a [Series],
}

/// Small multiples with several lines per panel (the same line labels in every panel, e.g.
/// one per algorithm), coloured by line and named in a legend.
pub fn compared_panels(title: &str, x_label: &str, y_label: &str, panels: &[Panel]) -> String {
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
    let (panel_w, panel_h, columns) = (320.0, 200.0, 3usize);
    let rows = panels.len().div_ceil(columns).max(1);
    let width = panel_w * columns as f64 + 20.0;
    // The legend's entries left to right, wrapping to a new line at the right edge.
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
    let height = top + rows as f64 * (panel_h + 40.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(s, r#"<text x="10" y="22" font-size="15" font-weight="bold">{}</text>"#, escape(title));
    let _ = writeln!(
        s,
        r#"<text x="10" y="38" fill="dimgray">x: {}; y: {} (line: mean over runs, band: ± std)</text>"#,
        escape(x_label),
        escape(y_label)
    );
    for (i, (x, y, label)) in entries.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let _ = writeln!(s, r#"<rect x="{x:.1}" y="{y:.1}" width="12" height="4" fill="{colour}"/>"#);
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, x + 16.0, y + 6.0, escape(label));
    }
    for (k, panel) in panels.iter().enumerate() {
        let (ox, oy) = (10.0 + panel_w * (k % columns) as f64, top + (panel_h + 40.0) * (k / columns) as f64);
        let (plot_x, plot_y, plot_w, plot_h) = (ox + 55.0, oy + 20.0, panel_w - 75.0, panel_h - 45.0);
        let bounds = |pick: fn(f64, f64) -> f64| -> Vec<f64> {
            panel
                .lines
                .iter()
                .flat_map(|l| l.mean.iter().zip(&l.std).map(move |(m, d)| pick(*m, *d)))
                .filter(|v| v.is_finite())
                .collect()
        };
        let (mut y_min, mut y_max) = (
            bounds(|m, d| m - d).into_iter().fold(f64::INFINITY, f64::min),
            bounds(|m, d| m + d).into_iter().fold(f64::NEG_INFINITY, f64::max),
        );
        if !(y_min.is_finite() && y_max.is_finite()) {
            continue;
        }
        if y_max - y_min < 1e-9 {
            y_min -= 1.0;
            y_max += 1.0;
        }
        let x_max = panel.lines.iter().flat_map(|l| l.x.iter().cloned()).fold(0.0, f64::max).max(1.0);
        let px = |x: f64| plot_x + plot_w * x / x_max;
        let py = |y: f64| plot_y + plot_h * (1.0 - (y - y_min) / (y_max - y_min));
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-weight="bold">{}</text>"#,
            plot_x,
            oy + 12.0,
            escape(&panel.label)
        );
        let _ = writeln!(
            s,
            r#"<rect x="{plot_x:.1}" y="{plot_y:.1}" width="{plot_w:.1}" height="{plot_h:.1}" fill="none" stroke="darkgray"/>"#
        );
        for (v, anchor_y) in [(y_max, plot_y + 4.0), (y_min, plot_y + plot_h)] {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{anchor_y:.1}" text-anchor="end">{}</text>"#,
                plot_x - 4.0,
                tick(v, y_max - y_min)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{x_max:.0}</text>"#,
            plot_x + plot_w,
            plot_y + plot_h + 14.0
        );
        let _ = writeln!(s, r#"<text x="{plot_x:.1}" y="{:.1}">0</text>"#, plot_y + plot_h + 14.0);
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

/// An axis value: whole numbers for wide ranges, two decimals for narrow ones (rmp in [0, 1]).
fn tick(v: f64, range: f64) -> String {
    if range < 10.0 { format!("{v:.2}") } else { format!("{v:.0}") }
}
