//! An axis model's response drawn against a measured FRF: the model's curve over the FRF's
//! band (its phase put on the measured one), the residual of model against measurement at each
//! point, and the measured level at a frequency (where a bi-quad's marker sits). Computed on
//! the sampled response the fit uses (`ident::model_response`), so a residual shown is a
//! residual fitted.

use crate::analysis::FrfPoint;
use crate::ident::model_response;
use crate::plant::AxisModel;

use super::freq_axis::log_space;

/// The servo period the FRF was measured at.
const TS: f64 = crate::sim::axis::TS;
/// Points of a model's curve drawn over the FRF's band.
pub const CURVE_POINTS: usize = 400;

/// A model's response over a band, for drawing.
#[derive(Debug, Clone, Default)]
pub struct Curve {
    pub f_hz: Vec<f64>,
    pub mag_db: Vec<f64>,
    /// Unwrapped along the curve and shifted by whole turns to sit on the measured phase.
    pub phase_deg: Vec<f64>,
}

/// Model minus measurement at one FRF point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residual {
    pub f_hz: f64,
    pub db: f64,
    /// Wrapped to (−180°, 180°].
    pub deg: f64,
}

/// Model minus measurement at each FRF point, on the model's sampled response as fitted.
pub fn residuals(model: &AxisModel, points: &[FrfPoint]) -> Vec<Residual> {
    points
        .iter()
        .map(|p| {
            let q = model_response(model, p.f_hz, TS) / p.response();
            Residual {
                f_hz: p.f_hz,
                db: 20.0 * q.norm().log10(),
                deg: q.arg().to_degrees(),
            }
        })
        .collect()
}

/// `model`'s sampled response over the band of `points`, its phase on the measured one.
pub fn curve(model: &AxisModel, points: &[FrfPoint]) -> Curve {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Curve::default();
    };
    let f_hz = log_space(first.f_hz, last.f_hz, CURVE_POINTS);
    let g: Vec<_> = f_hz.iter().map(|&f| model_response(model, f, TS)).collect();
    let mag_db = g.iter().map(|z| 20.0 * z.norm().log10()).collect();
    let mut phase_deg: Vec<f64> = g.iter().map(|z| z.arg().to_degrees()).collect();
    crate::analysis::frf::unwrap_phase_deg(&mut phase_deg);
    // Whole turns so that the curve starts on the measured phase.
    let shift = 360.0 * ((first.phase_deg - phase_deg[0]) / 360.0).round();
    phase_deg.iter_mut().for_each(|p| *p += shift);
    Curve {
        f_hz,
        mag_db,
        phase_deg,
    }
}

/// The measured magnitude at `f_hz`, linear in log frequency between points (clamped at the
/// ends): where a bi-quad's marker sits on the plot.
pub fn measured_db_at(points: &[FrfPoint], f_hz: f64) -> f64 {
    let k = points.partition_point(|p| p.f_hz < f_hz);
    match (k.checked_sub(1).and_then(|i| points.get(i)), points.get(k)) {
        (Some(a), Some(b)) if b.f_hz > a.f_hz => {
            let t = (f_hz.ln() - a.f_hz.ln()) / (b.f_hz.ln() - a.f_hz.ln());
            a.mag_db + t * (b.mag_db - a.mag_db)
        }
        (Some(a), _) => a.mag_db,
        (None, Some(b)) => b.mag_db,
        (None, None) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Axis as PlantAxis;

    /// The model's own sampled response at 5, 7, … 203 Hz.
    pub fn frf_of(model: &AxisModel) -> Vec<FrfPoint> {
        (0..100)
            .map(|k| {
                let f = 5.0 + 2.0 * k as f64;
                let g = model_response(model, f, TS);
                FrfPoint {
                    f_hz: f,
                    mag_db: 20.0 * g.norm().log10(),
                    phase_deg: g.arg().to_degrees(),
                    coherence: 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn a_model_has_no_residual_against_its_own_response() {
        let m = AxisModel::default_for(PlantAxis::Traverse);
        let pts = frf_of(&m);
        let r = residuals(&m, &pts);
        assert!(r.iter().all(|r| r.db.abs() < 1e-9 && r.deg.abs() < 1e-7));
        let c = curve(&m, &pts);
        assert_eq!(c.f_hz.len(), CURVE_POINTS);
        assert!((c.mag_db[0] - pts[0].mag_db).abs() < 1e-9);
        assert!((c.phase_deg[0] - pts[0].phase_deg).abs() < 1e-7);
        // Linear in log frequency between the points at 5 and 7 Hz.
        let t = (6.0f64 / 5.0).ln() / (7.0f64 / 5.0).ln();
        let want = pts[0].mag_db + t * (pts[1].mag_db - pts[0].mag_db);
        assert!((measured_db_at(&pts, 6.0) - want).abs() < 1e-12);
        assert_eq!(measured_db_at(&pts, 1.0), pts[0].mag_db);
    }
}
