//! The report being built: numbered figures and tables in sections, each with the data behind
//! it written beside it, rendered at the end as one self-contained HTML page.

use crate::output;
use crate::plot::escape;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

enum Item {
    Figure {
        number: usize,
        file: String,
        caption: String,
        data: Vec<String>,
    },
    Table {
        number: usize,
        caption: String,
        header: Vec<String>,
        rows: Vec<Vec<String>>,
        data: String,
    },
    Text(String),
}

struct Section {
    title: String,
    items: Vec<Item>,
}

/// A report under construction in directory `out`.
pub(crate) struct Report {
    out: PathBuf,
    title: String,
    subtitle: String,
    sections: Vec<Section>,
    figures: usize,
    tables: usize,
}

/// Escaped prose in which `backticked` spans (command lines) are set as code.
fn prose(text: &str) -> String {
    escape(text)
        .split('`')
        .enumerate()
        .map(|(i, part)| {
            if i % 2 == 1 {
                format!("<code>{part}</code>")
            } else {
                part.to_string()
            }
        })
        .collect()
}

impl Report {
    /// An empty report written under `out`.
    pub(crate) fn new(out: &Path, title: &str, subtitle: &str) -> Report {
        Report {
            out: out.to_path_buf(),
            title: title.into(),
            subtitle: subtitle.into(),
            sections: Vec::new(),
            figures: 0,
            tables: 0,
        }
    }

    /// Starts a section; the items that follow belong to it.
    pub(crate) fn section(&mut self, title: &str) {
        self.sections.push(Section {
            title: title.into(),
            items: Vec::new(),
        });
    }

    fn push(&mut self, item: Item) {
        if self.sections.is_empty() {
            self.section("Results");
        }
        if let Some(section) = self.sections.last_mut() {
            section.items.push(item);
        }
    }

    /// A paragraph of text in the current section.
    pub(crate) fn text(&mut self, text: &str) {
        self.push(Item::Text(text.into()));
    }

    /// Figure `svg` as `figures/<stem>.svg`, with the data behind it as `data/<name>` files.
    /// Returns the figure's number.
    pub(crate) fn figure(
        &mut self,
        stem: &str,
        svg: &str,
        caption: &str,
        data: &[(String, Vec<u8>)],
    ) -> anyhow::Result<usize> {
        self.figures += 1;
        let file = format!("figures/{stem}.svg");
        output::write_atomic(&self.out.join(&file), svg.as_bytes())?;
        let mut names = Vec::new();
        for (name, bytes) in data {
            let path = format!("data/{name}");
            output::write_atomic(&self.out.join(&path), bytes)?;
            names.push(path);
        }
        let number = self.figures;
        let caption = format!("{caption} (tinyrl {})", env!("CARGO_PKG_VERSION"));
        self.push(Item::Figure {
            number,
            file,
            caption,
            data: names,
        });
        Ok(number)
    }

    /// A table, also written as `data/<stem>.csv`. Returns the table's number.
    pub(crate) fn table(
        &mut self,
        stem: &str,
        caption: &str,
        header: &[&str],
        rows: Vec<Vec<String>>,
    ) -> anyhow::Result<usize> {
        self.tables += 1;
        let data = format!("data/{stem}.csv");
        output::write_atomic(&self.out.join(&data), &output::csv_bytes(header, &rows)?)?;
        let number = self.tables;
        let header = header.iter().map(|h| h.to_string()).collect();
        self.push(Item::Table {
            number,
            caption: caption.into(),
            header,
            rows,
            data,
        });
        Ok(number)
    }

    /// Writes `index.html`: one page, no external scripts, fonts or styles.
    pub(crate) fn write(&self) -> anyhow::Result<PathBuf> {
        let mut html = String::new();
        let _ = write!(
            html,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{}</style>\n</head>\n<body>\n<h1>{}</h1>\n<p class=\"subtitle\">{}</p>\n",
            escape(&self.title),
            STYLE,
            escape(&self.title),
            escape(&self.subtitle)
        );
        html.push_str("<nav><ol>\n");
        for (i, section) in self.sections.iter().enumerate() {
            let _ = writeln!(
                html,
                "<li><a href=\"#s{}\">{}</a></li>",
                i + 1,
                escape(&section.title)
            );
        }
        html.push_str("</ol></nav>\n");
        for (i, section) in self.sections.iter().enumerate() {
            let _ = writeln!(
                html,
                "<section id=\"s{}\">\n<h2>{}. {}</h2>",
                i + 1,
                i + 1,
                escape(&section.title)
            );
            for item in &section.items {
                render_item(&mut html, item);
            }
            html.push_str("</section>\n");
        }
        html.push_str("</body>\n</html>\n");
        let path = self.out.join("index.html");
        output::write_atomic(&path, html.as_bytes())?;
        Ok(path)
    }
}

fn data_links(data: &[String]) -> String {
    data.iter()
        .map(|d| format!("<a href=\"{0}\">{0}</a>", escape(d)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn render_item(html: &mut String, item: &Item) {
    match item {
        Item::Text(text) => {
            let _ = writeln!(html, "<p>{}</p>", prose(text));
        }
        Item::Figure {
            number,
            file,
            caption,
            data,
        } => {
            let _ = writeln!(
                html,
                "<figure id=\"fig{number}\">\n<img src=\"{}\" alt=\"Figure {number}\">\n<figcaption><b>Figure {number}.</b> {} <span class=\"data\">Data: {}</span></figcaption>\n</figure>",
                escape(file),
                prose(caption),
                data_links(data)
            );
        }
        Item::Table {
            number,
            caption,
            header,
            rows,
            data,
        } => {
            let _ = writeln!(
                html,
                "<table id=\"tab{number}\">\n<caption><b>Table {number}.</b> {} <span class=\"data\">Data: {}</span></caption>",
                prose(caption),
                data_links(std::slice::from_ref(data))
            );
            let cells = |row: &[String], tag: &str| {
                row.iter()
                    .map(|c| format!("<{tag}>{}</{tag}>", escape(c)))
                    .collect::<String>()
            };
            let _ = writeln!(html, "<tr>{}</tr>", cells(header, "th"));
            for row in rows {
                let _ = writeln!(html, "<tr>{}</tr>", cells(row, "td"));
            }
            html.push_str("</table>\n");
        }
    }
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:980px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{margin-bottom:.2em}.subtitle{color:#555;margin-top:0}\
figure{margin:1.5em 0;border:1px solid #ddd;padding:.6em;border-radius:4px}\
figure img{max-width:100%;height:auto}figcaption{font-size:.92em;color:#333}\
.data{color:#666;font-size:.9em;display:block;margin-top:.3em}\
table{border-collapse:collapse;margin:1.5em 0;font-size:.9em;width:100%}\
caption{text-align:left;margin-bottom:.4em;font-size:.95em}\
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}th{background:#f3f3f3}\
td:first-child,th:first-child{text-align:left}nav ol{columns:2}\
code{background:#f3f3f3;padding:0 .2em;border-radius:3px;font-size:.92em}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_and_tables_are_numbered_and_written_beside_the_page() {
        let dir = std::env::temp_dir().join(format!("tinyrl-report-{}", std::process::id()));
        let mut report = Report::new(&dir, "T", "sub");
        report.section("A & B");
        let svg = "<svg xmlns=\"http://www.w3.org/2000/svg\"/>";
        assert_eq!(
            report
                .figure("f", svg, "cap <1>", &[("f.csv".into(), b"x\n1\n".to_vec())])
                .unwrap(),
            1
        );
        assert_eq!(
            report
                .table("t", "tab", &["a", "b"], vec![vec!["1".into(), "2".into()]])
                .unwrap(),
            1
        );
        assert_eq!(report.figure("g", svg, "second", &[]).unwrap(), 2);
        let page = std::fs::read_to_string(report.write().unwrap()).unwrap();
        assert!(
            page.contains("Figure 2.")
                && page.contains("A &amp; B")
                && page.contains("cap &lt;1&gt;")
        );
        assert!(dir.join("figures/f.svg").exists() && dir.join("data/t.csv").exists());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
