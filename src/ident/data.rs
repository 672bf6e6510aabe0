//! Measured FRFs as identification reads them: from the JSON `gimbal-bench sim --json` prints
//! (the whole object, or just its `frf` array) or from a CSV `f_hz,mag_db,phase_deg[,coherence]`
//! (what `gimbal-bench frf --csv` writes), checked point by point, and cut to a band.

use std::path::Path;

use crate::analysis::frf::{FrfPoint, unwrap_phase_deg};
use crate::error::{Error, Result};

/// Fewest points an identification takes: J and the delay need a handful, and each bi-quad
/// four more parameters.
pub const MIN_POINTS: usize = 8;

/// Reads an FRF file: JSON (an object with an `frf` array, or the array itself) or CSV.
pub fn load_frf(path: &Path) -> Result<Vec<FrfPoint>> {
    let text = crate::input::read_text_capped(path, &crate::input::FRF_FILE)
        .map_err(|e| Error::Other(format!("FRF file {}: {e}", path.display())))?;
    parse_frf(&text).map_err(|e| match e {
        Error::Other(s) => Error::Other(format!("FRF file {}: {s}", path.display())),
        other => other,
    })
}

/// Parses FRF text, JSON or CSV (told apart by the first non-blank character).
pub fn parse_frf(text: &str) -> Result<Vec<FrfPoint>> {
    let points = match text.trim_start().chars().next() {
        Some('{') | Some('[') => parse_json(text)?,
        Some(_) => parse_csv(text)?,
        None => return Err(Error::Other("empty: no FRF points".into())),
    };
    check_points(&points)?;
    Ok(points)
}

fn parse_json(text: &str) -> Result<Vec<FrfPoint>> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        let hint = match crate::input::non_json_number_at(text, &e) {
            Some(t) => format!(" ({t}: JSON has no NaN or infinity; a number is required)"),
            None => String::new(),
        };
        Error::Other(format!("not valid JSON: {e}{hint}"))
    })?;
    let array = match &v {
        serde_json::Value::Array(_) => v.clone(),
        serde_json::Value::Object(o) => o.get("frf").cloned().ok_or_else(|| {
            Error::Other(
                "a JSON object without an \"frf\" array (expected what `sim --json` prints \
                 for a sweep, or the array itself)"
                    .into(),
            )
        })?,
        _ => {
            return Err(Error::Other(
                "JSON that is neither an object nor an array".into(),
            ));
        }
    };
    serde_json::from_value::<Vec<JsonPoint>>(array)
        .map(|v| v.into_iter().map(JsonPoint::into_point).collect())
        .map_err(|e| {
            Error::Other(format!(
                "frf entries must be {{\"f_hz\", \"mag_db\", \"phase_deg\"[, \"coherence\"]}}: {e}"
            ))
        })
}

/// A JSON point; coherence optional (1 when absent: no information, full weight).
#[derive(serde::Deserialize)]
struct JsonPoint {
    f_hz: f64,
    mag_db: f64,
    phase_deg: f64,
    coherence: Option<f64>,
}

impl JsonPoint {
    fn into_point(self) -> FrfPoint {
        FrfPoint {
            f_hz: self.f_hz,
            mag_db: self.mag_db,
            phase_deg: self.phase_deg,
            coherence: self.coherence.unwrap_or(1.0),
        }
    }
}

fn parse_csv(text: &str) -> Result<Vec<FrfPoint>> {
    // As `Other`, so that `load_frf` names the file before the line and column.
    let other = |e: Error| Error::Other(e.to_string());
    let table = crate::table::read("CSV", text).map_err(other)?;
    table
        .check(
            "CSV",
            3..=4,
            "3 or 4 columns (f_hz,mag_db,phase_deg[,coherence])",
        )
        .map_err(other)?;
    Ok(table
        .rows
        .iter()
        .map(|r| FrfPoint {
            f_hz: r.values[0],
            mag_db: r.values[1],
            phase_deg: r.values[2],
            coherence: r.values.get(3).copied().unwrap_or(1.0),
        })
        .collect())
}

/// Every point finite, frequencies positive and increasing, coherence in [0, 1].
fn check_points(points: &[FrfPoint]) -> Result<()> {
    for (i, p) in points.iter().enumerate() {
        if !(p.f_hz.is_finite() && p.f_hz > 0.0) {
            return Err(Error::param(
                format!("frf[{i}].f_hz"),
                p.f_hz,
                "a finite frequency > 0 Hz",
            ));
        }
        if !(p.mag_db.is_finite() && p.phase_deg.is_finite()) {
            return Err(Error::param(
                format!("frf[{i}] at {} Hz", p.f_hz),
                format!("{} dB, {}°", p.mag_db, p.phase_deg),
                "a finite magnitude and phase",
            ));
        }
        if !(0.0..=1.0).contains(&p.coherence) {
            return Err(Error::param(
                format!("frf[{i}].coherence"),
                p.coherence,
                "a number in [0, 1]",
            ));
        }
        if i > 0 && p.f_hz <= points[i - 1].f_hz {
            return Err(Error::param(
                format!("frf[{i}].f_hz"),
                p.f_hz,
                format!(
                    "frequencies increasing (the one before is {} Hz)",
                    points[i - 1].f_hz
                ),
            ));
        }
    }
    Ok(())
}

/// The points inside `band` (Hz, inclusive), their phase unwrapped along frequency; an error
/// when the band lies outside the data or leaves fewer than [`MIN_POINTS`].
pub fn select_band(points: &[FrfPoint], band: Option<(f64, f64)>) -> Result<Vec<FrfPoint>> {
    let (lo, hi) = match band {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
                return Err(Error::param(
                    "band",
                    format!("{lo}:{hi}"),
                    "LO_HZ:HI_HZ with 0 < LO < HI",
                ));
            }
            (lo, hi)
        }
        None => (0.0, f64::INFINITY),
    };
    let first = points.first().map_or(0.0, |p| p.f_hz);
    let last = points.last().map_or(0.0, |p| p.f_hz);
    let mut kept: Vec<FrfPoint> = points
        .iter()
        .filter(|p| p.f_hz >= lo && p.f_hz <= hi)
        .copied()
        .collect();
    if kept.len() < MIN_POINTS {
        return Err(Error::param(
            if band.is_some() { "band" } else { "FRF" },
            match band {
                Some(_) => format!(
                    "{lo}:{hi} Hz ({} points of data over {first}–{last} Hz)",
                    kept.len()
                ),
                None => format!("{} points", kept.len()),
            },
            format!("at least {MIN_POINTS} FRF points inside the band"),
        ));
    }
    let mut phases: Vec<f64> = kept.iter().map(|p| p.phase_deg).collect();
    unwrap_phase_deg(&mut phases);
    for (p, ph) in kept.iter_mut().zip(phases) {
        p.phase_deg = ph;
    }
    if kept.iter().all(|p| p.coherence == 0.0) {
        return Err(Error::param(
            "coherence",
            "0 at every point",
            "some points with coherence > 0 (a sweep that reached the output)",
        ));
    }
    let spread = kept
        .iter()
        .map(|p| p.mag_db)
        .fold(f64::NEG_INFINITY, f64::max)
        - kept.iter().map(|p| p.mag_db).fold(f64::INFINITY, f64::min);
    if spread < 1e-6 {
        return Err(Error::param(
            "FRF magnitude",
            format!("flat at {} dB", kept[0].mag_db),
            "a measured response (an axis falls as 1/(Jω): a flat FRF is no measurement of one)",
        ));
    }
    Ok(kept)
}

/// The FRF as CSV `f_hz,mag_db,phase_deg,coherence` with a header, which [`parse_frf`] reads.
pub fn write_csv(points: &[FrfPoint], w: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut t = crate::table::Writer::new(w, "", &["f_hz", "mag_db", "phase_deg", "coherence"])?;
    for p in points {
        t.numbers(&[p.f_hz, p.mag_db, p.phase_deg, p.coherence])?;
    }
    t.finish().map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(f: f64) -> FrfPoint {
        FrfPoint {
            f_hz: f,
            mag_db: -20.0 * f.log10(),
            phase_deg: -90.0 - 2.0 * f,
            coherence: 0.99,
        }
    }

    #[test]
    fn json_csv_and_back() {
        let pts: Vec<FrfPoint> = (1..=20).map(|k| point(5.0 * k as f64)).collect();
        let whole = serde_json::json!({ "simulated_s": 1.0, "frf": pts }).to_string();
        assert_eq!(parse_frf(&whole).unwrap(), pts);
        assert_eq!(
            parse_frf(&serde_json::to_string(&pts).unwrap()).unwrap(),
            pts
        );
        let mut csv = Vec::new();
        write_csv(&pts, &mut csv).unwrap();
        assert_eq!(parse_frf(std::str::from_utf8(&csv).unwrap()).unwrap(), pts);
        // Three columns: coherence 1.
        let three = parse_frf("f_hz,mag_db,phase_deg\n5,-14,-100\n6,-15.6,-102\n").unwrap();
        assert_eq!(three[1].coherence, 1.0);
    }

    #[test]
    fn bad_input_is_named() {
        let err = |t: &str| parse_frf(t).unwrap_err().to_string();
        assert!(err("").contains("empty"));
        assert!(err("{\"step\": {}}").contains("without an \"frf\" array"));
        assert!(err("5,1\n").contains("2 columns"));
        // The one CSV reader names the line and the column of the bad number.
        assert!(err("5,1,x\n").contains("line 1, column 3 = x: allowed a number"));
        assert!(err("5,1,2\n4,1,2\n").contains("increasing"));
        assert!(err("5,1,2,1.5\n").contains("coherence"));
        assert!(err("[{\"f_hz\": 5, \"mag_db\": null, \"phase_deg\": 1}]").contains("frf entries"));
        let pts: Vec<FrfPoint> = (1..=20).map(|k| point(5.0 * k as f64)).collect();
        let e = select_band(&pts, Some((300.0, 400.0)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("band") && e.contains("5–100 Hz"), "{e}");
        assert!(
            select_band(&pts[..5], None)
                .unwrap_err()
                .to_string()
                .contains("at least 8")
        );
        let flat: Vec<FrfPoint> = pts.iter().map(|p| FrfPoint { mag_db: 3.0, ..*p }).collect();
        assert!(
            select_band(&flat, None)
                .unwrap_err()
                .to_string()
                .contains("flat")
        );
        let deaf: Vec<FrfPoint> = pts
            .iter()
            .map(|p| FrfPoint {
                coherence: 0.0,
                ..*p
            })
            .collect();
        assert!(
            select_band(&deaf, None)
                .unwrap_err()
                .to_string()
                .contains("coherence")
        );
        assert_eq!(select_band(&pts, Some((10.0, 60.0))).unwrap().len(), 11);
    }
}
