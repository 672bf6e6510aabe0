//! Markdown building blocks of the reports: tables, number formats (the ones
//! tests/integration/sim_report.rs reads back), figure links.

use std::fmt::Write as _;

/// A Markdown table: header, separator, rows (cells as given).
pub fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| {} |", header.join(" | "));
    let _ = writeln!(s, "|{}", header.iter().map(|_| "---|").collect::<String>());
    for r in rows {
        let _ = writeln!(s, "| {} |", r.join(" | "));
    }
    s
}

/// `x` with `d` decimals.
pub fn fixed(x: f64, d: usize) -> String {
    format!("{x:.d$}")
}

/// `x` in exponent form with `d` decimals and a two-digit exponent (6.746e-05), as the report
/// has always printed ITSE.
pub fn exp(x: f64, d: usize) -> String {
    let s = format!("{x:.d$e}");
    match s.split_once('e') {
        Some((m, e)) => {
            let (sign, digits) = e.strip_prefix('-').map_or(("+", e), |d| ("-", d));
            format!("{m}e{sign}{digits:0>2}")
        }
        None => s,
    }
}

/// `x` in Rust's short exponent form with `d` decimals (1.9e-4): the accuracy figures.
pub fn short_exp(x: f64, d: usize) -> String {
    format!("{x:.d$e}")
}

/// A figure in the report: the SVG shown, the PNG linked.
pub fn figure(name: &str, caption: &str) -> String {
    format!("![{caption}](fig/{name}.svg)\n\n*{caption}* ([PNG](fig/{name}.png))\n")
}

/// "yes"/"no".
pub fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_as_the_report_reads_them() {
        assert_eq!(exp(6.7456e-5, 3), "6.746e-05");
        assert_eq!(exp(1.2e3, 2), "1.20e+03");
        assert_eq!(fixed(25.06, 1), "25.1");
        assert_eq!(short_exp(1.93e-4, 1), "1.9e-4");
        let t = table(&["a", "b"], &[vec!["1".into(), "2".into()]]);
        assert_eq!(t, "| a | b |\n|---|---|\n| 1 | 2 |\n");
    }
}
