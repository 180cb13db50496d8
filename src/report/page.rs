//! The one page of a report, built once as blocks and written as Markdown
//! (`report.md`, readable on any git host) and HTML (`report.html`, SVGs inline).

/// A piece of the page.
pub enum Block {
    Heading(u8, String),
    Para(String),
    List(Vec<String>),
    /// Header and rows; cells are plain text.
    Table(Vec<String>, Vec<Vec<String>>),
    /// A figure: file stem (PNG and SVG beside it in `figures/`) and title.
    Figure(String, String),
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

pub fn markdown(blocks: &[Block]) -> String {
    let mut out = String::new();
    for b in blocks {
        match b {
            Block::Heading(level, t) => out += &format!("{} {t}\n\n", "#".repeat(*level as usize)),
            Block::Para(t) => out += &format!("{t}\n\n"),
            Block::List(items) => {
                for i in items {
                    out += &format!("- {i}\n");
                }
                out += "\n";
            }
            Block::Table(head, rows) => {
                out += &format!("| {} |\n", head.iter().map(|h| md_cell(h)).collect::<Vec<_>>().join(" | "));
                out += &format!("|{}\n", "---|".repeat(head.len()));
                for r in rows {
                    out += &format!("| {} |\n", r.iter().map(|c| md_cell(c)).collect::<Vec<_>>().join(" | "));
                }
                out += "\n";
            }
            Block::Figure(stem, title) => {
                out += &format!(
                    "![{title}](figures/{stem}.svg)\n\n[PNG](figures/{stem}.png) · [SVG](figures/{stem}.svg)\n\n"
                )
            }
        }
    }
    out
}

pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The largest SVG inlined into a page (bytes); a larger one is linked as its PNG.
pub const MAX_INLINE_SVG: usize = 2_000_000;

/// `svg_of(stem)` gives a figure's SVG text, inlined into the page.
pub fn html(title: &str, blocks: &[Block], svg_of: &dyn Fn(&str) -> Option<String>) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }}\n\
         th:first-child, td:first-child {{ text-align: left; }}\n\
         figure {{ margin: 1.5em 0; }} figure svg {{ max-width: 100%; height: auto; }}\n\
         li.warn {{ color: #a00; }}\n</style>\n</head>\n<body>\n",
        escape(title)
    );
    for b in blocks {
        match b {
            Block::Heading(level, t) => out += &format!("<h{level}>{}</h{level}>\n", escape(t)),
            Block::Para(t) => out += &format!("<p>{}</p>\n", escape(t)),
            Block::List(items) => {
                out += "<ul>\n";
                for i in items {
                    out += &format!("<li>{}</li>\n", escape(i));
                }
                out += "</ul>\n";
            }
            Block::Table(head, rows) => {
                out += "<table>\n<tr>";
                for h in head {
                    out += &format!("<th>{}</th>", escape(h));
                }
                out += "</tr>\n";
                for r in rows {
                    out += "<tr>";
                    for c in r {
                        out += &format!("<td>{}</td>", escape(c));
                    }
                    out += "</tr>\n";
                }
                out += "</table>\n";
            }
            Block::Figure(stem, t) => {
                out += "<figure>\n";
                match svg_of(stem) {
                    // a figure too large to inline is linked as its PNG
                    Some(svg) if svg.len() > MAX_INLINE_SVG => {
                        out += &format!("<img src=\"figures/{stem}.png\" alt=\"{}\">\n", escape(t));
                    }
                    // the SVG's own XML declaration is not allowed inside HTML
                    Some(svg) => {
                        out += svg
                            .trim_start_matches(|c| c != '<')
                            .split_once("<svg")
                            .map(|(_, rest)| format!("<svg{rest}"))
                            .as_deref()
                            .unwrap_or("")
                    }
                    None => out += &format!("<img src=\"figures/{stem}.png\" alt=\"{}\">", escape(t)),
                }
                out += &format!("\n<figcaption>{}</figcaption>\n</figure>\n", escape(t));
            }
        }
    }
    out += "</body>\n</html>\n";
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_escape_pipes_and_html_escapes_markup() {
        let b = vec![Block::Table(vec!["a".into()], vec![vec!["x|y <z>".into()]])];
        assert!(markdown(&b).contains("x\\|y <z>"));
        assert!(html("t", &b, &|_| None).contains("x|y &lt;z&gt;"));
    }

    #[test]
    fn figures_are_inlined_without_the_xml_declaration() {
        let b = vec![Block::Figure("f".into(), "F".into())];
        let h = html("t", &b, &|_| Some("<?xml version=\"1.0\"?>\n<svg width=\"1\"><text>hi</text></svg>".into()));
        assert!(h.contains("<svg width=\"1\"><text>hi</text></svg>"));
        assert!(!h.contains("<?xml"));
        assert!(markdown(&b).contains("![F](figures/f.svg)"));
    }

    #[test]
    fn a_figure_too_large_to_inline_is_linked_as_its_png() {
        let b = vec![Block::Figure("f".into(), "F".into())];
        let big = format!("<svg>{}</svg>", "<circle/>".repeat(MAX_INLINE_SVG / 9 + 1));
        let h = html("t", &b, &|_| Some(big.clone()));
        assert!(h.contains("<img src=\"figures/f.png\"") && !h.contains("<circle/>"));
        assert!(h.len() < 10_000);
    }
}
