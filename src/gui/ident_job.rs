//! One identification running off the UI thread: `ident::identify` on a worker thread, then,
//! on the same thread, what the workspace draws of the fit (its curve over the FRF's band and
//! its residual at each point); the result arrives on a channel that the app polls each frame
//! (in `logic`), with the time taken so far for the spinner. Dropping the job abandons the
//! result (the thread finishes alone).

use crate::analysis::FrfPoint;
use crate::ident::{Fit, FitOptions, identify};
use crate::plant::AxisModel;
use crossbeam_channel::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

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
    rx: Receiver<Result<Identified, String>>,
    started: Instant,
}

impl IdentJob {
    /// Starts identifying `frf` on `base` with `options` on a worker thread.
    pub fn start(frf: Vec<FrfPoint>, base: AxisModel, options: FitOptions) -> Self {
        let (tx, rx) = crossbeam_channel::bounded(1);
        let spawned = std::thread::Builder::new()
            .name("identify".into())
            .spawn(move || {
                let r = identify(&frf, &base, &options)
                    .map(|fit| Identified {
                        residuals: residuals(&fit.model, &frf),
                        curve: curve(&fit.model, &frf),
                        fit,
                    })
                    .map_err(|e| e.to_string());
                let _ = tx.send(r);
            });
        if let Err(e) = spawned {
            let (tx, rx2) = crossbeam_channel::bounded(1);
            let _ = tx.send(Err(format!("cannot start the identification thread: {e}")));
            return IdentJob {
                rx: rx2,
                started: Instant::now(),
            };
        }
        IdentJob {
            rx,
            started: Instant::now(),
        }
    }

    /// How long it has run.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// The result, once there is one.
    pub fn poll(&self) -> Option<Result<Identified, String>> {
        match self.rx.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(Err(
                "the identification thread ended without a result".into(),
            )),
        }
    }
}
