//! Numeric tables as CSV, the one reader and writer of them: the FRF files (`ident::data`,
//! `frf --csv`), trajectories (`sim::trajectory`), a scenario's record (`sim --csv`), a
//! session's export (`session::export`) and a study's responses (`study --csv`).
//!
//! The form: `#` comment lines, one header line of column names, then rows of numbers
//! separated by `,` (an empty cell is a value not there). The [`Writer`] writes it, checking
//! that every row has the header's width; [`read`] reads it back, a bad number named by its
//! file, line and column.

use std::fmt::Display;
use std::io::Write;

use crate::error::{Error, Result};

/// A table read by [`read`].
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The header's column names, if the table has one (a first line that is not numbers).
    pub header: Option<Vec<String>>,
    pub rows: Vec<Row>,
}

/// One row of numbers, with its line in the file (from 1) for messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub line: usize,
    pub values: Vec<f64>,
}

/// Reads the CSV `text` of the file called `file` (for messages): blank and `#` lines
/// skipped, a first line whose first cell is no number taken as the header, every other cell
/// a number — else the error names the file, the line, the column and the cell.
pub fn read(file: &str, text: &str) -> Result<Table> {
    let mut table = Table {
        header: None,
        rows: Vec::new(),
    };
    let mut first = true;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if std::mem::take(&mut first) && cells[0].parse::<f64>().is_err() {
            table.header = Some(cells.iter().map(|c| c.to_string()).collect());
            continue;
        }
        let mut values = Vec::with_capacity(cells.len());
        for (c, cell) in cells.iter().enumerate() {
            let v = cell.parse::<f64>().map_err(|_| {
                Error::param(
                    format!("{file} line {}, column {}", i + 1, c + 1),
                    cell,
                    "a number",
                )
            })?;
            values.push(v);
        }
        table.rows.push(Row {
            line: i + 1,
            values,
        });
    }
    Ok(table)
}

impl Table {
    /// Checks that every row has a width in `widths` (`what` names the columns in the
    /// message); the error names the file and the line.
    pub fn check(
        &self,
        file: &str,
        widths: std::ops::RangeInclusive<usize>,
        what: &str,
    ) -> Result<()> {
        for r in &self.rows {
            if !widths.contains(&r.values.len()) {
                return Err(Error::param(
                    format!("{file} line {}", r.line),
                    format!("{} columns", r.values.len()),
                    what,
                ));
            }
        }
        Ok(())
    }

    /// Checks that every value is finite; the error names the file, the line and the column.
    pub fn check_finite(&self, file: &str) -> Result<()> {
        for r in &self.rows {
            if let Some(c) = r.values.iter().position(|v| !v.is_finite()) {
                return Err(Error::param(
                    format!("{file} line {}, column {}", r.line, c + 1),
                    r.values[c],
                    "a finite number",
                ));
            }
        }
        Ok(())
    }
}

/// A number in fixed notation with this many decimals, as a cell.
#[derive(Debug, Clone, Copy)]
pub struct Fixed(pub f64, pub usize);

impl Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.*}", self.1, self.0)
    }
}

/// A number in exponent notation with this many decimals, as a cell.
#[derive(Debug, Clone, Copy)]
pub struct Sci(pub f64, pub usize);

impl Display for Sci {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.*e}", self.1, self.0)
    }
}

/// Writes a table: comment lines and the header first, then rows of its width.
pub struct Writer<W: Write> {
    out: W,
    width: usize,
    line: String,
}

impl<W: Write> Writer<W> {
    /// Starts a table on `out` with `comment` (each line as a `#` line; none if empty) and
    /// the header `columns`.
    pub fn new<S: AsRef<str>>(mut out: W, comment: &str, columns: &[S]) -> std::io::Result<Self> {
        for line in comment.lines() {
            writeln!(out, "# {line}")?;
        }
        let header: Vec<&str> = columns.iter().map(|c| c.as_ref()).collect();
        writeln!(out, "{}", header.join(","))?;
        Ok(Self {
            out,
            width: header.len(),
            line: String::new(),
        })
    }

    /// One row of cells, each as its `Display` writes it (choose the precision with the
    /// cell: [`Fixed`], [`Sci`]); `None` is an empty cell. The row must have the
    /// header's width.
    pub fn row<T: Display>(
        &mut self,
        cells: impl IntoIterator<Item = Option<T>>,
    ) -> std::io::Result<()> {
        use std::fmt::Write as _;
        self.line.clear();
        let mut n = 0;
        for c in cells {
            if n > 0 {
                self.line.push(',');
            }
            if let Some(c) = c {
                let _ = write!(self.line, "{c}");
            }
            n += 1;
        }
        if n != self.width {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("a CSV row of {n} cells under a header of {}", self.width),
            ));
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// A row of numbers in their shortest round-trip form.
    pub fn numbers(&mut self, values: &[f64]) -> std::io::Result<()> {
        self.row(values.iter().map(Some))
    }

    /// The output, flushed.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_tables_read_back() {
        let mut w = Writer::new(Vec::new(), "made by a test\nsecond", &["a", "b"]).unwrap();
        w.numbers(&[1.0, 0.1]).unwrap();
        w.row([Some(Fixed(2.0, 3)), None]).unwrap();
        assert_eq!(Sci(1234.5, 2).to_string(), "1.23e3");
        assert!(w.numbers(&[1.0]).is_err(), "a short row is refused");
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert_eq!(text, "# made by a test\n# second\na,b\n1,0.1\n2.000,\n");
        let t = read("x.csv", "# c\na,b\n1,0.1\n\n3,4\n").unwrap();
        assert_eq!(t.header, Some(vec!["a".to_string(), "b".to_string()]));
        assert_eq!(
            t.rows[1],
            Row {
                line: 5,
                values: vec![3.0, 4.0]
            }
        );
        t.check("x.csv", 2..=2, "two columns").unwrap();
    }

    #[test]
    fn a_bad_number_is_named_by_file_line_and_column() {
        let e = read("frf.csv", "f,m\n1,2\n3,x\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid frf.csv line 3, column 2 = x: allowed a number"
        );
        let t = read("t.csv", "1,2,3\n").unwrap();
        assert_eq!(
            t.check("t.csv", 2..=2, "two columns")
                .unwrap_err()
                .to_string(),
            "invalid t.csv line 1 = 3 columns: allowed two columns"
        );
        let t = read("t.csv", "1,inf\n").unwrap();
        t.check("t.csv", 2..=2, "two").unwrap();
        assert_eq!(
            t.check_finite("t.csv").unwrap_err().to_string(),
            "invalid t.csv line 1, column 2 = inf: allowed a finite number"
        );
    }
}
