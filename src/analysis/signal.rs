//! Small building blocks shared by the analyses: input validation of sampled records, linear
//! detrending, cumulative trapezoidal integration and the numerical derivative.
//!
//! Every function here validates its input and returns errors as values; none panics.

use crate::error::{Error, Result, check_positive};

/// Checks that every sample of `data` is finite; the error names `name`, the first bad index and
/// its value.
pub fn check_finite(name: &str, data: &[f64]) -> Result<()> {
    match data.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::param(
            format!("{name}[{i}]"),
            data[i],
            "finite samples only (no NaN or infinity)",
        )),
    }
}

/// Checks that `data` holds at least `min` samples.
pub fn check_len(name: &str, data: &[f64], min: usize) -> Result<()> {
    if data.len() >= min {
        Ok(())
    } else {
        Err(Error::param(
            format!("length of {name}"),
            data.len(),
            format!("at least {min} samples"),
        ))
    }
}

/// Checks that two records have the same number of samples.
pub fn check_same_len(name_a: &str, a: &[f64], name_b: &str, b: &[f64]) -> Result<()> {
    if a.len() == b.len() {
        Ok(())
    } else {
        Err(Error::param(
            format!("length of {name_b}"),
            b.len(),
            format!("the same length as {name_a} ({})", a.len()),
        ))
    }
}

/// Checks that a time vector is finite and strictly increasing.
pub fn check_time(name: &str, t: &[f64]) -> Result<()> {
    check_finite(name, t)?;
    for (i, w) in t.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(Error::param(
                format!("{name}[{}]", i + 1),
                w[1],
                format!("strictly increasing times (previous sample is {})", w[0]),
            ));
        }
    }
    Ok(())
}

/// Checks a sample period: finite and > 0.
pub fn check_sample_period(ts: f64) -> Result<f64> {
    check_positive("sample period ts (s)", ts)
}

/// A straight line `offset + slope · t` fitted by least squares.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearTrend {
    /// Value of the line at `t = 0` (units of the data).
    pub offset: f64,
    /// Slope (units of the data per second).
    pub slope: f64,
}

impl LinearTrend {
    /// Value of the line at time `t`.
    pub fn at(&self, t: f64) -> f64 {
        self.offset + self.slope * t
    }
}

/// Least-squares linear detrend of a uniformly sampled record (sample `k` at `t = k · ts`),
/// the `type='linear'` detrend of SciPy and the default of MATLAB's `detrend`.
///
/// Returns the residual `y - (offset + slope · t)` and the removed line. Needs at least 2 samples.
pub fn detrend_linear(ts: f64, y: &[f64]) -> Result<(Vec<f64>, LinearTrend)> {
    check_sample_period(ts)?;
    check_len("y", y, 2)?;
    check_finite("y", y)?;
    let n = y.len() as f64;
    // Centre the abscissa so the normal equations decouple (no cancellation on long records).
    let k_mean = (n - 1.0) / 2.0;
    let y_mean = y.iter().sum::<f64>() / n;
    let mut sxy = 0.0;
    let mut sxx = 0.0;
    for (k, &v) in y.iter().enumerate() {
        let x = k as f64 - k_mean;
        sxy += x * (v - y_mean);
        sxx += x * x;
    }
    let slope_per_sample = sxy / sxx;
    let slope = slope_per_sample / ts;
    let offset = y_mean - slope_per_sample * k_mean;
    let trend = LinearTrend { offset, slope };
    let residual = y
        .iter()
        .enumerate()
        .map(|(k, &v)| v - (offset + slope_per_sample * k as f64))
        .collect();
    finite_or_err("linear detrend", trend.offset)?;
    finite_or_err("linear detrend", trend.slope)?;
    Ok((residual, trend))
}

/// Cumulative trapezoidal integral of a uniformly sampled record, starting at 0:
/// `out[0] = 0`, `out[k] = out[k-1] + ts · (y[k-1] + y[k]) / 2`.
pub fn cumulative_trapezoid(ts: f64, y: &[f64]) -> Result<Vec<f64>> {
    check_sample_period(ts)?;
    check_len("y", y, 1)?;
    check_finite("y", y)?;
    let mut out = Vec::with_capacity(y.len());
    let mut acc = 0.0;
    out.push(acc);
    for w in y.windows(2) {
        acc += 0.5 * ts * (w[0] + w[1]);
        out.push(acc);
    }
    finite_or_err("cumulative trapezoid", acc)?;
    Ok(out)
}

/// Sample standard deviation (normalised by `N - 1`, as MATLAB's `std`). Needs 2 samples.
pub fn std_dev(y: &[f64]) -> Result<f64> {
    check_len("y", y, 2)?;
    check_finite("y", y)?;
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    finite_or_err("standard deviation", var.sqrt())
}

/// Numerical derivative of `y` over the (possibly non-uniform) times `t`: second-order central
/// differences inside, first-order one-sided differences at both ends (NumPy's `gradient`).
/// Needs at least 2 samples.
pub fn derivative(t: &[f64], y: &[f64]) -> Result<Vec<f64>> {
    check_len("t", t, 2)?;
    check_same_len("t", t, "y", y)?;
    check_time("t", t)?;
    check_finite("y", y)?;
    let n = y.len();
    let mut d = Vec::with_capacity(n);
    d.push((y[1] - y[0]) / (t[1] - t[0]));
    for i in 1..n - 1 {
        let h0 = t[i] - t[i - 1];
        let h1 = t[i + 1] - t[i];
        // Exact for quadratics on non-uniform grids.
        let v = (h0 * h0 * y[i + 1] - h1 * h1 * y[i - 1] + (h1 * h1 - h0 * h0) * y[i])
            / (h0 * h1 * (h0 + h1));
        d.push(v);
    }
    d.push((y[n - 1] - y[n - 2]) / (t[n - 1] - t[n - 2]));
    if let Some(i) = d.iter().position(|v| !v.is_finite()) {
        return Err(Error::numerical(
            "derivative",
            format!("non-finite derivative at sample {i} (samples too close or too large)"),
        ));
    }
    Ok(d)
}

/// Times `k · ts` for `k = 0 .. n`.
pub fn uniform_times(ts: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| k as f64 * ts).collect()
}

/// Turns a non-finite intermediate result into a numerical error (overflow on huge inputs).
pub(crate) fn finite_or_err(context: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::numerical(
            context,
            format!("result is {v} (input values too large)"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detrend_removes_line_exactly() {
        let ts = 0.01;
        let y: Vec<f64> = (0..200)
            .map(|k| 3.0 - 0.5 * k as f64 * ts + (k as f64 * 0.3).sin())
            .collect();
        let (_, trend) = detrend_linear(ts, &y).unwrap();
        // The sine leaks a little into the fit; the line itself must be near (3, -0.5).
        assert!((trend.offset - 3.0).abs() < 0.05, "{trend:?}");
        assert!((trend.slope + 0.5).abs() < 0.05, "{trend:?}");
        let line: Vec<f64> = (0..50).map(|k| 1.5 + 2.0 * k as f64 * ts).collect();
        let (r, trend) = detrend_linear(ts, &line).unwrap();
        assert!((trend.offset - 1.5).abs() < 1e-12 && (trend.slope - 2.0).abs() < 1e-10);
        assert!(r.iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn cumulative_trapezoid_of_a_ramp_is_exact() {
        let ts = 0.1;
        let y: Vec<f64> = (0..11).map(|k| k as f64 * ts).collect();
        let c = cumulative_trapezoid(ts, &y).unwrap();
        assert!((c[10] - 0.5).abs() < 1e-12); // ∫0^1 t dt
    }

    #[test]
    fn derivative_exact_for_quadratic_on_nonuniform_grid() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.7, 1.0];
        let y: Vec<f64> = t.iter().map(|x| x * x).collect();
        let d = derivative(&t, &y).unwrap();
        for i in 1..t.len() - 1 {
            assert!((d[i] - 2.0 * t[i]).abs() < 1e-12, "{i}: {}", d[i]);
        }
    }

    #[test]
    fn std_dev_matches_matlab_convention() {
        assert!((std_dev(&[1.0, 2.0, 3.0, 4.0]).unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!(std_dev(&[1.0]).is_err());
    }

    #[test]
    fn validation_names_the_bad_sample() {
        let e = check_finite("y", &[0.0, f64::NAN]).unwrap_err().to_string();
        assert!(e.contains("y[1]"), "{e}");
        let e = check_time("t", &[0.0, 1.0, 1.0]).unwrap_err().to_string();
        assert!(e.contains("t[2]"), "{e}");
    }
}
