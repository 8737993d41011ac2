//! The report being built: numbered figures and tables in sections, each with the data behind
//! it written beside it, rendered at the end as one self-contained HTML page.

use crate::output;
use maud::{DOCTYPE, Markup, PreEscaped, html};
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

/// Prose in which `backticked` spans (command lines) are set as code.
fn prose(text: &str) -> Markup {
    html! {
        @for (i, part) in text.split('`').enumerate() {
            @if i % 2 == 1 { code { (part) } } @else { (part) }
        }
    }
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

    /// Writes `index.html`: one page, no external scripts, fonts or styles. The page is built
    /// with maud, which checks the markup at compile time and escapes every value it inserts;
    /// the `"\n"` literals keep one element a line, so the page reads as source too.
    pub(crate) fn write(&self) -> anyhow::Result<PathBuf> {
        let page = html! {
            (DOCTYPE) "\n"
            html lang="en" {
                "\n"
                head {
                    "\n" meta charset="utf-8"; "\n"
                    title { (self.title) } "\n"
                    style { (PreEscaped(STYLE)) } "\n"
                }
                "\n"
                body {
                    "\n" h1 { (self.title) } "\n"
                    p.subtitle { (self.subtitle) } "\n"
                    nav { ol {
                        "\n"
                        @for (i, section) in self.sections.iter().enumerate() {
                            li { a href={ "#s" (i + 1) } { (section.title) } } "\n"
                        }
                    } } "\n"
                    @for (i, section) in self.sections.iter().enumerate() {
                        section id={ "s" (i + 1) } {
                            "\n" h2 { (i + 1) ". " (section.title) } "\n"
                            @for item in &section.items { (render_item(item)) }
                        } "\n"
                    }
                }
                "\n"
            }
            "\n"
        };
        let path = self.out.join("index.html");
        output::write_atomic(&path, page.into_string().as_bytes())?;
        Ok(path)
    }
}

/// Links to the data files of a figure or table, comma-separated.
fn data_links(data: &[String]) -> Markup {
    html! {
        @for (i, d) in data.iter().enumerate() {
            @if i > 0 { ", " }
            a href=(d) { (d) }
        }
    }
}

fn render_item(item: &Item) -> Markup {
    match item {
        Item::Text(text) => html! { p { (prose(text)) } "\n" },
        Item::Figure {
            number,
            file,
            caption,
            data,
        } => html! {
            figure id={ "fig" (number) } {
                "\n" img src=(file) alt={ "Figure " (number) }; "\n"
                figcaption {
                    b { "Figure " (number) "." } " " (prose(caption)) " "
                    span.data { "Data: " (data_links(data)) }
                }
                "\n"
            }
            "\n"
        },
        Item::Table {
            number,
            caption,
            header,
            rows,
            data,
        } => html! {
            table id={ "tab" (number) } {
                "\n"
                caption {
                    b { "Table " (number) "." } " " (prose(caption)) " "
                    span.data { "Data: " (data_links(std::slice::from_ref(data))) }
                }
                "\n"
                tr { @for h in header { th { (h) } } } "\n"
                @for row in rows {
                    tr { @for c in row { td { (c) } } } "\n"
                }
            }
            "\n"
        },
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
