//! Stabilization and tracking accuracies (thesis 7.2 and 7.3, tables 7.7 and 7.8), in mrad.
//!
//! Stabilization accuracy follows the thesis's procedure (7.2):
//! 1. detrend the measured gyro rate to remove the gyroscope's drift: a least-squares **linear**
//!    detrend (bias and linear drift removed; MATLAB's default `detrend`, SciPy's `'linear'`);
//! 2. integrate the detrended rate to an angle (cumulative trapezoidal rule, starting at 0);
//! 3. take the angle's standard deviation (normalised by N − 1, as MATLAB's `std`);
//! 4. express it in milliradians.
//!
//! The rate is taken in rad/s (SI, as everywhere in gimbal-bench), so step 4 is a factor 1000.
//! Tracking accuracy (7.3) is the 1σ of the tracker's bore-sight error, in mrad.

use crate::analysis::signal::{
    LinearTrend, check_finite, check_len, cumulative_trapezoid, detrend_linear, finite_or_err,
    std_dev,
};
use crate::error::Result;

/// Milliradians per radian.
const MRAD_PER_RAD: f64 = 1000.0;

/// Result of the stabilization-accuracy procedure.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StabilizationAccuracy {
    /// 1σ of the integrated, detrended gyro rate (mrad): the thesis's figure of table 7.7.
    pub sigma_mrad: f64,
    /// Largest absolute deviation of the angle from its mean (mrad).
    pub peak_mrad: f64,
    /// The bias and drift removed from the rate (rad/s and rad/s²).
    pub removed_trend: LinearTrend,
}

/// Stabilization accuracy of a gyro-rate record `rate` (rad/s) sampled at `ts` (s); at least 3
/// samples.
pub fn stabilization_accuracy(ts: f64, rate: &[f64]) -> Result<StabilizationAccuracy> {
    check_len("gyro rate", rate, 3)?;
    check_finite("gyro rate", rate)?;
    let (detrended, trend) = detrend_linear(ts, rate)?;
    let angle = cumulative_trapezoid(ts, &detrended)?;
    let sigma = std_dev(&angle)?;
    let mean = angle.iter().sum::<f64>() / angle.len() as f64;
    let peak = angle.iter().fold(0.0f64, |m, a| m.max((a - mean).abs()));
    Ok(StabilizationAccuracy {
        sigma_mrad: finite_or_err("stabilization accuracy", sigma * MRAD_PER_RAD)?,
        peak_mrad: finite_or_err("stabilization accuracy", peak * MRAD_PER_RAD)?,
        removed_trend: trend,
    })
}

/// Statistics of a bore-sight (tracking) error record.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackingAccuracy {
    /// 1σ of the error (mrad), normalised by N − 1: the thesis's figure of table 7.8.
    pub sigma_mrad: f64,
    /// Mean error (mrad): a bias the 1σ does not show.
    pub mean_mrad: f64,
    /// Root mean square of the error (mrad), bias included.
    pub rms_mrad: f64,
}

/// Tracking accuracy of the bore-sight error `error` (rad); at least 2 samples.
pub fn tracking_accuracy(error: &[f64]) -> Result<TrackingAccuracy> {
    check_len("bore-sight error", error, 2)?;
    check_finite("bore-sight error", error)?;
    let n = error.len() as f64;
    let sigma = std_dev(error)?;
    let mean = error.iter().sum::<f64>() / n;
    let rms = (error.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    Ok(TrackingAccuracy {
        sigma_mrad: finite_or_err("tracking accuracy", sigma * MRAD_PER_RAD)?,
        mean_mrad: finite_or_err("tracking accuracy", mean * MRAD_PER_RAD)?,
        rms_mrad: finite_or_err("tracking accuracy", rms * MRAD_PER_RAD)?,
    })
}
