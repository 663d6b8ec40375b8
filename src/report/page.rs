//! A Markdown page as the reports build it: headings, paragraphs, tables,
//! figures and fenced commands, appended in order. Writing into memory
//! cannot fail, so a report's text is built without a `Result` per line.

use std::fmt;

use super::code_block;

/// A page under construction.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Page {
    text: String,
}

impl Page {
    /// An empty page.
    pub fn new() -> Self {
        Self::default()
    }

    /// Append formatted text (`format_args!`) as it is.
    pub fn put(&mut self, args: fmt::Arguments) -> &mut Self {
        match args.as_str() {
            Some(s) => self.text.push_str(s),
            None => self.text.push_str(&fmt::format(args)),
        }
        self
    }

    /// Append formatted text and end the line.
    pub fn line(&mut self, args: fmt::Arguments) -> &mut Self {
        self.put(args);
        self.text.push('\n');
        self
    }

    /// Append an empty line.
    pub fn blank(&mut self) -> &mut Self {
        self.text.push('\n');
        self
    }

    /// A `#` heading of `level` (1: the page's title), then an empty line.
    pub fn heading(&mut self, level: usize, title: &str) -> &mut Self {
        self.text.push_str(&"#".repeat(level.clamp(1, 6)));
        self.text.push(' ');
        self.text.push_str(title);
        self.text.push_str("\n\n");
        self
    }

    /// A second-level heading: a section.
    pub fn section(&mut self, title: &str) -> &mut Self {
        self.heading(2, title)
    }

    /// A paragraph: `text`, then an empty line.
    pub fn para(&mut self, text: &str) -> &mut Self {
        self.text.push_str(text);
        self.text.push_str("\n\n");
        self
    }

    /// A table: the header row, the alignment row and one row per entry
    /// (cells as given, `|` inside a cell escaped), then an empty line.
    pub fn table<R, C>(&mut self, header: &[&str], rows: R) -> &mut Self
    where
        R: IntoIterator<Item = C>,
        C: IntoIterator,
        C::Item: AsRef<str>,
    {
        let row = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
        self.text.push_str(&row(header.iter().map(|h| h.replace('|', "\\|")).collect()));
        self.text.push_str(&format!("|{}\n", "---|".repeat(header.len())));
        for r in rows {
            self.text.push_str(&row(r.into_iter().map(|c| c.as_ref().replace('|', "\\|")).collect()));
        }
        self.text.push('\n');
        self
    }

    /// A figure: `![alt](file)`, then an empty line.
    pub fn figure(&mut self, alt: &str, file: &str) -> &mut Self {
        self.text.push_str(&format!("![{alt}]({file})\n\n"));
        self
    }

    /// A fenced command block that nothing inside can close ([`code_block`]), then an empty line.
    pub fn command(&mut self, lang: &str, text: &str) -> &mut Self {
        self.text.push_str(&code_block(lang, text));
        self.text.push_str("\n\n");
        self
    }

    /// The text so far.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The finished page.
    pub fn finish(self) -> String {
        self.text
    }
}

impl From<Page> for String {
    fn from(p: Page) -> Self {
        p.text
    }
}

/// `write!` into a page: appends, and never fails.
impl fmt::Write for Page {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.text.push_str(s);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_page_reads_as_markdown() {
        let mut p = Page::new();
        p.heading(1, "Title").para("Some text.").section("Numbers");
        p.table(&["a", "b|c"], [vec!["1".to_string(), "x|y".into()]]).figure("plot", "fig.svg");
        p.line(format_args!("{} and {}", 1, 2)).put(format_args!("end")).blank().command("sh", "quadstep a");
        assert_eq!(
            p.finish(),
            "# Title\n\nSome text.\n\n## Numbers\n\n| a | b\\|c |\n|---|---|\n| 1 | x\\|y |\n\n![plot](fig.svg)\n\n1 and 2\nend\n```sh\nquadstep a\n```\n\n"
        );
    }
}
