//! The files a user names, read with a bound for their kind: a model file is kilobytes, so
//! `--model /dev/zero` (or a multi-gigabyte file given by mistake) is refused after its bound,
//! naming the bound, instead of being read until memory runs out. Every reader of a user's
//! file goes through [`read_capped`] / [`read_text_capped`] with its [`FileKind`]; the caller
//! prefixes the file's name and the option that gave it (`invalid --model: model file
//! /dev/zero: larger than 1 MiB, …`).
//!
//! A session's telemetry is not read here: it is large by nature and read chunk by chunk.

use std::io::Read;
use std::path::Path;

/// What a file is, and the most bytes such a file may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FileKind {
    /// How messages name it ("model file").
    pub what: &'static str,
    /// The bound, in bytes.
    pub max_bytes: u64,
    /// What such a file usually is, for the message ("a model file is a few kilobytes of JSON").
    pub typical: &'static str,
}

/// An axis model (`docs/model-schema.md`): the shipped ones are 3–4 kB.
pub const MODEL_FILE: FileKind = FileKind {
    what: "model file",
    max_bytes: 1 << 20,
    typical: "a model file is a few kilobytes of JSON",
};

/// A measured FRF (`sim --json`, `frf --csv`): the thesis's 781 frequencies are about 60 kB.
pub const FRF_FILE: FileKind = FileKind {
    what: "FRF file",
    max_bytes: 16 << 20,
    typical: "an FRF of 781 frequencies is about 60 kB",
};

/// A line-of-sight trajectory CSV: the shipped 40 s pass is 0.6 MB; an hour at 1 ms is 60 MB.
pub const TRAJECTORY_FILE: FileKind = FileKind {
    what: "trajectory file",
    max_bytes: 128 << 20,
    typical: "an hour at 1 ms is about 60 MB",
};

/// A controller preset of the console (a JSON map of parameter names to values).
pub const PRESET_FILE: FileKind = FileKind {
    what: "preset file",
    max_bytes: 64 << 10,
    typical: "a preset is a few hundred bytes of JSON",
};

/// A session's JSON parts: `manifest.json`, `annotations.json` (notes and tags).
pub const SESSION_JSON: FileKind = FileKind {
    what: "session file",
    max_bytes: 16 << 20,
    typical: "a manifest or an annotations file is a few kilobytes of JSON",
};

/// A bound written for people: `1 MiB`, `64 KiB`, `16 MiB`.
pub fn size_text(bytes: u64) -> String {
    const UNITS: [(u64, &str); 3] = [(1 << 30, "GiB"), (1 << 20, "MiB"), (1 << 10, "KiB")];
    for (unit, name) in UNITS {
        if bytes >= unit && bytes.is_multiple_of(unit) {
            return format!("{} {name}", bytes / unit);
        }
    }
    format!("{bytes} bytes")
}

/// Why a bounded read failed: the operating system's error, or a file over its bound.
#[derive(Debug)]
pub enum ReadError {
    Io(std::io::Error),
    TooLarge(FileKind),
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::Io(e) => write!(f, "{e}"),
            ReadError::TooLarge(k) => write!(
                f,
                "larger than {}, the most a {} may be ({}): not read further",
                size_text(k.max_bytes),
                k.what,
                k.typical
            ),
        }
    }
}

impl std::error::Error for ReadError {}

/// The bytes of `path`, at most `kind.max_bytes` of them: a longer file (or an endless one
/// such as /dev/zero) is an error as soon as the bound is passed.
pub fn read_capped(path: &Path, kind: &FileKind) -> Result<Vec<u8>, ReadError> {
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    if let Ok(meta) = file.metadata()
        && meta.is_file()
        && meta.len() > kind.max_bytes
    {
        return Err(ReadError::TooLarge(*kind));
    }
    let mut out = Vec::new();
    file.take(kind.max_bytes + 1)
        .read_to_end(&mut out)
        .map_err(ReadError::Io)?;
    if out.len() as u64 > kind.max_bytes {
        return Err(ReadError::TooLarge(*kind));
    }
    Ok(out)
}

/// [`read_capped`] as UTF-8 text; invalid UTF-8 is an I/O error of kind `InvalidData`
/// (as `std::fs::read_to_string` reports it).
pub fn read_text_capped(path: &Path, kind: &FileKind) -> Result<String, ReadError> {
    let bytes = read_capped(path, kind)?;
    String::from_utf8(bytes).map_err(|e| {
        ReadError::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (byte {} is not part of a UTF-8 character)",
                e.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// The token at a JSON parse error's position when it is one people write for a number JSON
/// does not have (`NaN`, `Infinity`, `-inf`, …), so the message can say that JSON has no NaN.
pub fn non_json_number_at<'t>(text: &'t str, e: &serde_json::Error) -> Option<&'t str> {
    if e.line() == 0 {
        return None;
    }
    let line = text.lines().nth(e.line() - 1)?;
    // The column is 1-based and counts bytes; at "expected value" it points at the token or
    // just after its first character.
    // A column inside a multi-byte character (a fuzzed key) steps back to its start.
    let mut col = e.column().saturating_sub(1).min(line.len());
    while !line.is_char_boundary(col) {
        col -= 1;
    }
    let start = line[..col]
        .char_indices()
        .rfind(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '+' || c == '-' || c == '.'))
        .map_or(0, |(i, c)| i + c.len_utf8());
    let end = line[start..]
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '+' || c == '-' || c == '.'))
        .map_or(line.len(), |i| start + i);
    let token = &line[start..end];
    let bare = token.trim_start_matches(['+', '-']).to_ascii_lowercase();
    (bare == "nan" || bare == "inf" || bare == "infinity").then_some(token)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parse_error_inside_a_multibyte_character_is_no_panic() {
        // Found by the model_file fuzz target: the error's column fell inside 'ޙ' of a key.
        let text = include_str!("../fuzz/seeds/model_file/multibyte-at-error-column.json");
        let e = crate::plant::AxisModel::from_json_str(text).unwrap_err();
        assert!(e.to_string().starts_with("model file: "), "{e}");
        // Every column of a line with multi-byte characters: the token found, no panic.
        let text = "{\"ޙé\": NaN}";
        let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
        assert_eq!(non_json_number_at(text, &e), Some("NaN"));
        let text = "{\"a\": ޙ-inf}";
        let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
        assert_eq!(non_json_number_at(text, &e), None);
    }

    #[test]
    fn endless_and_large_files_are_refused_at_their_bound() {
        let e = read_capped(Path::new("/dev/zero"), &MODEL_FILE).unwrap_err();
        assert_eq!(
            e.to_string(),
            "larger than 1 MiB, the most a model file may be (a model file is a few kilobytes of \
             JSON): not read further"
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.json");
        std::fs::write(&p, vec![b' '; (64 << 10) + 1]).unwrap();
        assert!(matches!(
            read_capped(&p, &PRESET_FILE),
            Err(ReadError::TooLarge(_))
        ));
        std::fs::write(&p, b"{}").unwrap();
        assert_eq!(read_text_capped(&p, &PRESET_FILE).unwrap(), "{}");
        std::fs::write(&p, [b'{', 0xff, b'}']).unwrap();
        let e = read_text_capped(&p, &PRESET_FILE).unwrap_err().to_string();
        assert!(e.contains("not UTF-8 text (byte 1"), "{e}");
        assert_eq!(size_text(16 << 20), "16 MiB");
        assert_eq!(size_text(1000), "1000 bytes");
    }

    #[test]
    fn nan_tokens_are_recognised() {
        for (text, token) in [
            ("{\"a\": NaN}", Some("NaN")),
            ("{\n  \"a\": 1,\n  \"b\": -Infinity\n}", Some("-Infinity")),
            ("[1, inf]", Some("inf")),
            ("{\"a\": nope}", None),
        ] {
            let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
            assert_eq!(non_json_number_at(text, &e), token, "{text}: {e}");
        }
    }
}
