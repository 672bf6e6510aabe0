//! One identification running off the UI thread: `ident::identify` on a worker thread, then,
//! on the same thread, what the workspace draws of the fit (its curve over the FRF's band and
//! its residual at each point), as a [`Job`]: the result arrives with a repaint and the app
//! polls it (in `logic`), with the time taken so far for the spinner. Dropping the job abandons
//! the result (the thread finishes alone).

use crate::analysis::FrfPoint;
use crate::ident::{Fit, FitOptions, identify};
use crate::plant::AxisModel;
use std::time::Duration;

use super::job::{Job, Repaint};

use super::frf_curves::{Curve, Residual, curve, residuals};

/// A finished identification and what is drawn of it.
#[derive(Debug, Clone)]
pub struct Identified {
    pub fit: Fit,
    /// Fit minus measurement at each FRF point.
    pub residuals: Vec<Residual>,
    /// The fit's response over the FRF's band.
    pub curve: Curve,
}

/// An identification in flight.
#[derive(Debug)]
pub struct IdentJob {
    job: Job<Result<Identified, String>>,
}

impl IdentJob {
    /// Starts identifying `frf` on `base` with `options` in the background.
    pub fn start(
        frf: Vec<FrfPoint>,
        base: AxisModel,
        options: FitOptions,
        repaint: &Repaint,
    ) -> Self {
        let job = Job::spawn("identify", repaint, move |_| {
            identify(&frf, &base, &options)
                .map(|fit| Identified {
                    residuals: residuals(&fit.model, &frf),
                    curve: curve(&fit.model, &frf),
                    fit,
                })
                .map_err(|e| e.to_string())
        });
        IdentJob { job }
    }

    /// How long it has run.
    pub fn elapsed(&self) -> Duration {
        self.job.elapsed()
    }

    /// The result, once there is one.
    pub fn poll(&mut self) -> Option<Result<Identified, String>> {
        self.job.poll().map(|r| r.and_then(|r| r))
    }
}
