//! Errors as values, shared by every module.
//!
//! Every rejection of user input names the parameter, the value that was given and what is
//! allowed, so the CLI and the GUI can show it as one clear line without further context.

use std::fmt;

/// Result alias used across the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, as a value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter outside its allowed range or of the wrong form.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A numerical procedure failed (e.g. did not converge, or produced a non-finite value).
    #[error("numerical failure in {context}: {reason}")]
    Numerical { context: String, reason: String },
    /// Anything else that is not the user's fault, with its context.
    #[error("{0}")]
    Other(String),
}

/// A rejected parameter: its name, the value given and the allowed range or set.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    pub name: String,
    pub value: String,
    pub allowed: String,
}

impl ParamError {
    /// A rejected parameter. The value is shown as [`shown_value`] renders it: a number in
    /// its shortest round-trip form (`1e308`, not 309 digits), control characters escaped, a
    /// long text cut — so every message echoes what was given in one readable line.
    pub fn new(
        name: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Self {
            name: name.into(),
            value: shown_value(&value.to_string()),
            allowed: allowed.into(),
        }
    }
}

/// A number as messages and outputs show it: the shortest decimal that reads back to the same
/// f64 (round-trip exact), in plain notation for magnitudes in [1e-4, 1e15) and in exponent
/// notation otherwise (`1e308`, `2.5e-7`), so that no value is echoed as hundreds of digits.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A number in a message, in `format!` arguments: `format!("[{}, {}]", Num(lo), Num(hi))`.
/// Round-trip exact like [`fmt_num`], and the shorter of the plain and the exponent form
/// where the plain one is long: `0.001`, `99.999`, `1e12` (not `1000000000000`), `1e-300`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let plain = fmt_num(self.0);
        let exp = format!("{:e}", self.0);
        if plain.len() <= 6 || plain.len() <= exp.len() || !self.0.is_finite() {
            f.write_str(&plain)
        } else {
            f.write_str(&exp)
        }
    }
}

/// Longest value text a message echoes (in characters); longer ones are cut with "…".
pub const SHOWN_VALUE_MAX_CHARS: usize = 80;

/// The text of a value as a message shows it (what [`ParamError::new`] does to every value):
/// - a number printed by f64's `Display` (which never uses an exponent: 1e308 is 309 digits)
///   in the form of [`fmt_num`], the same number;
/// - control characters (a NUL byte, a newline, an escape) escaped as `\0`, `\n`, `\u{1b}`,
///   so a message stays one line and shows what was there;
/// - cut to [`SHOWN_VALUE_MAX_CHARS`] characters with "…" (the value is there to be recognised).
pub fn shown_value(text: &str) -> String {
    let renumbered = renumber(text);
    let text = renumbered.as_deref().unwrap_or(text);
    let mut out = String::with_capacity(text.len().min(4 * SHOWN_VALUE_MAX_CHARS));
    for (i, c) in text.chars().enumerate() {
        if i == SHOWN_VALUE_MAX_CHARS {
            out.push('…');
            break;
        }
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

/// `Some(fmt_num(x))` when `text` is exactly f64's `Display` of some x and `fmt_num` writes it
/// shorter; `None` otherwise (integers, words, a number written by hand are left alone).
fn renumber(text: &str) -> Option<String> {
    if !text
        .bytes()
        .all(|b| b.is_ascii_digit() || b == b'.' || b == b'-')
    {
        return None;
    }
    let x: f64 = text.parse().ok()?;
    let short = fmt_num(x);
    (format!("{x}") == text && short.len() < text.len()).then_some(short)
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid {} = {}: allowed {}",
            self.name, self.value, self.allowed
        )
    }
}

impl std::error::Error for ParamError {}

impl Error {
    /// Shorthand for a rejected parameter.
    pub fn param(
        name: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Error::Param(ParamError::new(name, value, allowed))
    }

    /// Shorthand for a numerical failure.
    pub fn numerical(context: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Numerical {
            context: context.into(),
            reason: reason.into(),
        }
    }
}

/// The items of a list such as `KEY=VALUE,KEY=VALUE` (the options `--sweep`, `--bounds`,
/// `--constraints`, …): split at `sep` and trimmed. An empty item (`kp=1,,ki=1`, or a `sep` at
/// an end) is an error naming `field`, and with `unique_keys` so is a key given twice (the key
/// is what precedes `=`): before, the last one silently won. An empty `text` has no items.
pub fn list_items<'a>(
    field: &str,
    text: &'a str,
    sep: char,
    unique_keys: bool,
) -> Result<Vec<&'a str>> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    let items: Vec<&str> = text.split(sep).map(str::trim).collect();
    if items.iter().any(|i| i.is_empty()) {
        return Err(Error::param(
            field,
            text.trim(),
            format!(
                "items separated by single '{sep}' (there is an empty one: '{sep}{sep}' or a \
                 '{sep}' at an end)"
            ),
        ));
    }
    if unique_keys {
        let key = |i: &str| i.split_once('=').map_or(i, |(k, _)| k).trim().to_string();
        for (n, item) in items.iter().enumerate() {
            if let Some(first) = items[..n].iter().find(|f| key(f) == key(item)) {
                let k = key(item);
                let value = item.split_once('=').map_or("", |(_, v)| v.trim());
                return Err(Error::param(
                    format!("{field} {k}"),
                    value,
                    format!("each key once ({first} came first)"),
                ));
            }
        }
    }
    Ok(items)
}

/// The `KEY=VALUE` pairs of a spec string (`--sweep`, `--disturbance`, `--specs`, a filter's
/// parameters, …) — the one tokenizer of them all: the items of [`list_items`] (none empty,
/// each key once), each split at its first `=` and trimmed. An item without `=` is refused
/// naming `field` and the item, and, where `keys` lists the keys allowed, so is any other key;
/// both in the one style of [`ParamError`]: what, the value as given, what is allowed.
/// `pair` says what a pair looks like in the message (`KEY=VALUE`, `KEY=LO:HI`).
pub fn key_values<'a>(
    field: &str,
    text: &'a str,
    sep: char,
    pair: &str,
    keys: &[&str],
) -> Result<Vec<(&'a str, &'a str)>> {
    let with_keys = if keys.is_empty() {
        String::new()
    } else {
        format!(" with keys {}", keys.join(", "))
    };
    let mut out = Vec::new();
    for item in list_items(field, text, sep, true)? {
        let Some((k, v)) = item.split_once('=') else {
            return Err(Error::param(
                field,
                item,
                format!("{pair} pairs separated by '{sep}'{with_keys}"),
            ));
        };
        let k = k.trim();
        if !keys.is_empty() && !keys.contains(&k) {
            return Err(Error::param(format!("{field} key"), k, keys.join(", ")));
        }
        out.push((k, v.trim()));
    }
    Ok(out)
}

/// Checks that `value` is finite and within `[lo, hi]`; the error names `name` and the range.
pub fn check_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::param(
            name,
            value,
            format!("a finite number in [{}, {}]", Num(lo), Num(hi)),
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn check_positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::param(name, value, "a finite number > 0"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn param_error_names_value_and_range() {
        let e = check_range("alpha", 2.5, -2.0, 2.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid alpha = 2.5: allowed a finite number in [-2, 2]"
        );
        assert!(check_range("alpha", f64::NAN, -2.0, 2.0).is_err());
        assert!(check_positive("ts", 0.0).is_err());
        assert_eq!(check_positive("ts", 1e-3).unwrap(), 1e-3);
    }

    #[test]
    fn values_are_shown_short_and_on_one_line() {
        // f64's Display writes 1e308 as 309 digits and 1e-300 as 302 characters.
        assert_eq!(
            Error::param("x", 1e308, "y").to_string(),
            "invalid x = 1e308: allowed y"
        );
        assert_eq!(
            Error::param("x", 1e-300, "y").to_string(),
            "invalid x = 1e-300: allowed y"
        );
        assert_eq!(
            Error::param("x", -2.5e-7, "y").to_string(),
            "invalid x = -2.5e-7: allowed y"
        );
        assert_eq!(
            Error::param("x", -1e-9, "y").to_string(),
            "invalid x = -1e-9: allowed y"
        );
        assert_eq!(
            Error::param("x", 0.001, "y").to_string(),
            "invalid x = 0.001: allowed y"
        );
        // Ordinary numbers, integers and words are as given.
        assert_eq!(shown_value("0.30000000000000004"), "0.30000000000000004");
        assert_eq!(shown_value("18446744073709551615"), "18446744073709551615");
        assert_eq!(shown_value("12.5"), "12.5");
        assert_eq!(shown_value("NaN"), "NaN");
        // Control characters escaped, long text cut.
        assert_eq!(shown_value("a\0b\nc"), "a\\0b\\nc");
        let long = "x".repeat(500);
        assert_eq!(
            shown_value(&long).chars().count(),
            SHOWN_VALUE_MAX_CHARS + 1
        );
        assert_eq!(
            check_range("a", 1e300, -1e-300, 1e20)
                .unwrap_err()
                .to_string(),
            "invalid a = 1e300: allowed a finite number in [-1e-300, 1e20]"
        );
        assert_eq!(fmt_num(1e15), "1e15");
        assert_eq!(
            list_items("--sweep", "amplitude=1, amplitude=2", ',', true)
                .unwrap_err()
                .to_string(),
            "invalid --sweep amplitude = 2: allowed each key once (amplitude=1 came first)"
        );
        assert_eq!(
            list_items("--bounds", "kp=0:1,,ki=0:2", ',', true)
                .unwrap_err()
                .to_string(),
            "invalid --bounds = kp=0:1,,ki=0:2: allowed items separated by single ',' (there is \
             an empty one: ',,' or a ',' at an end)"
        );
        assert_eq!(
            list_items("x", " a=1 ;a=2", ';', false).unwrap(),
            vec!["a=1", "a=2"]
        );
        assert!(list_items("x", "  ", ',', true).unwrap().is_empty());
        assert_eq!(
            key_values(
                "--sweep",
                " start = 10 ,end=20",
                ',',
                "KEY=VALUE",
                &["start", "end"]
            )
            .unwrap(),
            vec![("start", "10"), ("end", "20")]
        );
        assert_eq!(
            key_values(
                "--sweep",
                "start=10,foo=1",
                ',',
                "KEY=VALUE",
                &["start", "end"]
            )
            .unwrap_err()
            .to_string(),
            "invalid --sweep key = foo: allowed start, end"
        );
        assert_eq!(
            key_values("bounds", "kp", ',', "KEY=LO:HI", &[])
                .unwrap_err()
                .to_string(),
            "invalid bounds = kp: allowed KEY=LO:HI pairs separated by ','"
        );
        assert!(key_values("x", "a=1,a=2", ',', "KEY=VALUE", &[]).is_err());
        assert_eq!(fmt_num(123.25), "123.25");
        assert_eq!(Num(1e12).to_string(), "1e12");
        assert_eq!(Num(0.001).to_string(), "0.001");
        assert_eq!(Num(99.999).to_string(), "99.999");
        assert_eq!(Num(123456.789).to_string(), "123456.789");
        assert_eq!(Num(159154943091.89536).to_string(), "159154943091.89536");
        assert_eq!(fmt_num(f64::NAN), "NaN");
    }
}
