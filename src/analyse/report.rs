//! `report.html`: one self-contained page of an analysis (no network, every figure inline SVG,
//! a little CSS, no script), with a table of contents. The analysis adds sections, tables and
//! figures as it writes the files they come from; the page says which file each figure is.
//!
//! Not here: computing anything (the analysis does) or writing the file.

use std::fmt::Write;

use super::Table;
use crate::render::escape;

/// The page being built.
pub(crate) struct Report {
    title: String,
    /// (level, anchor, heading) for the table of contents.
    contents: Vec<(u8, String, String)>,
    body: String,
}

const STYLE: &str = "
body { font-family: system-ui, sans-serif; margin: 0; color: #222; line-height: 1.45; }
nav { position: fixed; top: 0; bottom: 0; left: 0; width: 16rem; overflow-y: auto; padding: 1rem;
      background: #f6f6f6; border-right: 1px solid #ddd; font-size: 0.85rem; box-sizing: border-box; }
nav a { color: #333; text-decoration: none; display: block; padding: 0.1rem 0; }
nav a:hover { text-decoration: underline; }
nav .l3 { padding-left: 1rem; }
main { margin-left: 17rem; padding: 1rem 2rem 4rem; max-width: 75rem; min-width: 0; box-sizing: border-box; }
h1 { font-size: 1.6rem; } h2 { margin-top: 2.5rem; border-bottom: 1px solid #ddd; } h3 { margin-top: 1.8rem; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0 1rem; }
th, td { border: 1px solid #ddd; padding: 0.2rem 0.5rem; text-align: left; white-space: nowrap; }
th { background: #f0f0f0; }
/* A table wider or longer than the page scrolls in its own box, at most a screen tall, so its
   scroll bars are in view; its caption stays outside the box, wrapped to the page. */
.wide { overflow: auto; max-width: 100%; max-height: 85vh; margin: 0 0 1rem; }
.wide table { margin: 0; }
.wide thead th { position: sticky; top: 0; }
.caption { font-weight: 600; padding: 0.3rem 0; margin: 0.5rem 0 0; }
figure { margin: 1rem 0 2rem; }
figure svg { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.8rem; color: #666; }
.row { display: flex; flex-wrap: wrap; gap: 1.5rem; align-items: flex-start; }
.row figure { flex: 1 1 28rem; max-width: 36rem; }
@media (max-width: 900px) { nav { display: none; } main { margin-left: 0; } }
";

impl Report {
    pub fn new(title: impl Into<String>) -> Self {
        Self { title: title.into(), contents: Vec::new(), body: String::new() }
    }

    /// A section (level 2) or subsection (level 3) heading, listed in the contents.
    pub fn heading(&mut self, level: u8, text: &str) {
        let anchor = format!("s{}", self.contents.len());
        let _ = writeln!(self.body, r#"<h{level} id="{anchor}">{}</h{level}>"#, escape(text));
        self.contents.push((level, anchor, text.to_string()));
    }

    pub(crate) fn paragraph(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
    }

    pub fn list(&mut self, items: &[String]) {
        self.body.push_str("<ul>\n");
        for item in items {
            let _ = writeln!(self.body, "<li>{}</li>", escape(item));
        }
        self.body.push_str("</ul>\n");
    }

    pub fn table(&mut self, table: &Table) {
        let _ = writeln!(
            self.body,
            r#"<p class="caption">{}</p><div class="wide"><table><thead><tr>"#,
            escape(&table.title)
        );
        for cell in &table.header {
            let _ = write!(self.body, "<th>{}</th>", escape(cell));
        }
        self.body.push_str("</tr></thead><tbody>\n");
        for i in 0..table.rows.len() {
            self.body.push_str("<tr>");
            for cell in table.display_row(i) {
                let _ = write!(self.body, "<td>{}</td>", escape(&cell));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody></table></div>\n");
    }

    /// An SVG figure inline, captioned with where it comes from.
    pub fn figure(&mut self, svg: &str, caption: &str) {
        let _ = writeln!(
            self.body,
            "<figure>{}<figcaption>{}</figcaption></figure>",
            strip_prolog(svg),
            escape(caption)
        );
    }

    /// Figures side by side (wrapping on a narrow screen).
    pub fn row(&mut self, figures: &[(String, String)]) {
        self.body.push_str(r#"<div class="row">"#);
        for (svg, caption) in figures {
            self.figure(svg, caption);
        }
        self.body.push_str("</div>\n");
    }

    pub fn html(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{}</title><style>{STYLE}</style></head><body>",
            escape(&self.title)
        );
        s.push_str("<nav><strong>Contents</strong>\n");
        for (level, anchor, text) in &self.contents {
            let _ = writeln!(s, r##"<a class="l{level}" href="#{anchor}">{}</a>"##, escape(text));
        }
        s.push_str("</nav>\n<main>\n");
        let _ = writeln!(s, "<h1>{}</h1>", escape(&self.title));
        s.push_str(&self.body);
        s.push_str("</main></body></html>\n");
        s
    }
}

/// An SVG document's markup without an XML prolog, to sit inside HTML.
fn strip_prolog(svg: &str) -> &str {
    svg.find("<svg").map_or(svg, |at| &svg[at..]).trim_end()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_lists_every_heading_and_escapes_text() {
        let mut report = Report::new("a <study>");
        report.heading(2, "Tables");
        let mut table = Table::new("t", &[("a", "a"), ("b", "b")]);
        table.push(vec![super::super::Cell::text("1 & 2"), super::super::Cell::text("x")]);
        report.table(&table);
        report.heading(3, "Figures");
        report.figure("<?xml version=\"1.0\"?>\n<svg></svg>\n", "convergence-x.svg");
        let html = report.html();
        assert!(html.contains(r##"href="#s0">Tables</a>"##) && html.contains(r##"href="#s1">Figures</a>"##));
        assert!(html.contains("<td>1 &amp; 2</td>") && html.contains("<title>a &lt;study&gt;</title>"));
        assert!(html.contains("<figure><svg></svg><figcaption>") && !html.contains("<?xml"));
    }
}
