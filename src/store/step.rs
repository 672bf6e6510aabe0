//! Step-response capture: after the user commands a step, find where the demand actually
//! steps in the telemetry (the command's device time gives where to start looking), keep the
//! window after it, and compute the step metrics (`analysis::step`) and the ITSE
//! (`analysis::indexes`, eq 5.7) of the error from the step time.

use super::{SignalKey, TelemetryStore};
use crate::analysis::{PerformanceIndexes, StepMetrics, performance_indexes, step_metrics};

/// Share of the commanded change the demand must move by to count as the step's start
/// (a ramp-limited demand starts moving at once but reaches the target later).
const DEPARTURE: f64 = 0.02;

/// What to capture.
#[derive(Debug, Clone, PartialEq)]
pub struct StepCaptureSpec {
    /// Label shown with the capture, e.g. "traverse speed step 0.1 rad/s".
    pub label: String,
    /// The demand signal (e.g. `traverse.speed_demand`).
    pub demand: SignalKey,
    /// The response signal (e.g. `traverse.gyro_rate`).
    pub response: SignalKey,
    /// The level commanded after the step (SI units of the demand).
    pub reference: f64,
    /// Device time (s) at which the command was sent: the newest telemetry time then.
    pub commanded_at_s: f64,
    /// Seconds kept before the step (shown, and used for the initial value).
    pub pre_s: f64,
    /// Seconds kept after the step.
    pub duration_s: f64,
    /// Give up when no step is seen this long after the command, s.
    pub timeout_s: f64,
}

/// A finished capture: samples relative to the step time, and its metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    pub label: String,
    /// Device time of the step (first departure of the demand), s.
    pub step_time_s: f64,
    /// Time relative to the step, s (negative before it).
    pub t: Vec<f64>,
    pub demand: Vec<f64>,
    pub response: Vec<f64>,
    pub reference: f64,
    /// Step metrics of the response, or why they could not be computed.
    pub metrics: Result<StepMetrics, String>,
    /// Performance indexes of e = reference − response from the step (t = 0 at the step).
    pub indexes: Result<PerformanceIndexes, String>,
}

/// State of a capture.
#[derive(Debug, Clone, PartialEq)]
pub enum CaptureState {
    /// Waiting for the demand to step.
    Waiting,
    /// Step seen at this device time; waiting for the window to fill.
    Recording { step_time_s: f64 },
    /// Done.
    Done(Box<StepRecord>),
    /// No step seen within the timeout, or the data are gone.
    Failed(String),
}

/// One armed capture, polled as telemetry arrives.
#[derive(Debug, Clone, PartialEq)]
pub struct StepCapture {
    pub spec: StepCaptureSpec,
    /// Demand level before the command (the newest demand sample when armed).
    initial_demand: f64,
    state: CaptureState,
}

impl StepCapture {
    /// Arms a capture; the demand's level before the step is read from the store now.
    pub fn arm(spec: StepCaptureSpec, store: &TelemetryStore) -> StepCapture {
        Self::arm_before(spec, store, store.end_index())
    }

    /// Arms a capture on a store that already holds what followed the command (a recorded
    /// session): the demand's level before the step is read from the frames up to
    /// `spec.commanded_at_s`, which are the newest ones when [`arm`](Self::arm) runs live.
    pub fn arm_at(spec: StepCaptureSpec, store: &TelemetryStore) -> StepCapture {
        let t = spec.commanded_at_s;
        let end = store.index_at_or_after(t + 1e-9 * t.abs().max(1.0));
        Self::arm_before(spec, store, end)
    }

    fn arm_before(spec: StepCaptureSpec, store: &TelemetryStore, end: u64) -> StepCapture {
        let initial_demand = (store.first_index()..end)
            .rev()
            .take(50)
            .map(|n| store.value_at(spec.demand, n))
            .find(|v| !v.is_nan())
            .unwrap_or(0.0);
        StepCapture {
            spec,
            initial_demand,
            state: CaptureState::Waiting,
        }
    }

    /// Current state.
    pub fn state(&self) -> &CaptureState {
        &self.state
    }

    /// Advances the capture with the data now in `store`; returns the state.
    pub fn poll(&mut self, store: &TelemetryStore) -> &CaptureState {
        let Some(newest) = store.newest_time() else {
            return &self.state;
        };
        if let CaptureState::Waiting = self.state {
            let change = self.spec.reference - self.initial_demand;
            if change.abs() < 1e-12 {
                self.state = CaptureState::Failed(format!(
                    "the commanded level {} equals the demand before the command; nothing to capture",
                    self.spec.reference
                ));
                return &self.state;
            }
            // Commands reach the device after the newest telemetry time seen at sending, so
            // search from a little before it (the host's view of device time lags by a frame).
            let mut n = store.index_at_or_after(self.spec.commanded_at_s - 0.005);
            // Only within the timeout: in a recording the data run on to later steps.
            let latest = self.spec.commanded_at_s + self.spec.timeout_s;
            while n < store.end_index() && store.time_at(n) <= latest {
                let d = store.value_at(self.spec.demand, n);
                if !d.is_nan() && ((d - self.initial_demand) / change) >= DEPARTURE {
                    self.state = CaptureState::Recording {
                        step_time_s: store.time_at(n),
                    };
                    break;
                }
                n += 1;
            }
            if let CaptureState::Waiting = self.state
                && newest > self.spec.commanded_at_s + self.spec.timeout_s
            {
                self.state = CaptureState::Failed(format!(
                    "no step of the demand seen within {} s of the command",
                    self.spec.timeout_s
                ));
            }
        }
        if let CaptureState::Recording { step_time_s } = self.state
            && newest >= step_time_s + self.spec.duration_s
        {
            self.state = match self.finish(store, step_time_s) {
                Ok(r) => CaptureState::Done(Box::new(r)),
                Err(e) => CaptureState::Failed(e),
            };
        }
        &self.state
    }

    fn finish(&self, store: &TelemetryStore, step: f64) -> Result<StepRecord, String> {
        // The pre-step part is shortened when the store starts later (a step right after
        // connecting); the step itself must still be held.
        let oldest = store.oldest_time().unwrap_or(f64::INFINITY);
        if oldest > step {
            return Err("the captured step is no longer in the store".into());
        }
        let (t0, t1) = (
            (step - self.spec.pre_s).max(oldest),
            step + self.spec.duration_s,
        );
        let (tt, d) = store.window(self.spec.demand, t0, t1);
        let (tr, y) = store.window(self.spec.response, t0, t1);
        if tt != tr {
            return Err("demand and response windows differ".into());
        }
        // Keep frames where both signals are present.
        let mut t = Vec::with_capacity(tt.len());
        let (mut dd, mut yy) = (Vec::with_capacity(tt.len()), Vec::with_capacity(tt.len()));
        for ((&ti, &di), &yi) in tt.iter().zip(&d).zip(&y) {
            if !di.is_nan() && !yi.is_nan() {
                t.push(ti - step);
                dd.push(di);
                yy.push(yi);
            }
        }
        let metrics = step_metrics(&t, &yy, self.spec.reference, 0.0).map_err(|e| e.to_string());
        let first = t.partition_point(|&x| x < 0.0);
        let (tp, ep): (Vec<f64>, Vec<f64>) = t[first..]
            .iter()
            .zip(&yy[first..])
            .map(|(&ti, &yi)| (ti, self.spec.reference - yi))
            .unzip();
        let indexes = performance_indexes(&tp, &ep).map_err(|e| e.to_string());
        Ok(StepRecord {
            label: self.spec.label.clone(),
            step_time_s: step,
            t,
            demand: dd,
            response: yy,
            reference: self.spec.reference,
            metrics,
            indexes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order response y = r (1 − e^(−(t−ts)/τ)) to a demand step at `ts`.
    fn feed(store: &mut TelemetryStore, from_ms: u64, to_ms: u64, ts: f64, tau: f64, r: f64) {
        for k in from_ms..to_ms {
            let t = k as f64 * 1e-3;
            let (d, y) = if t >= ts {
                (r, r * (1.0 - (-(t - ts) / tau).exp()))
            } else {
                (0.0, 0.0)
            };
            store.push_frame(t, [(0u8, d), (1u8, y)]).unwrap();
        }
    }

    #[test]
    fn captures_first_order_step_with_analytic_metrics() {
        let mut store = TelemetryStore::new(20_000);
        let (ts, tau, r) = (1.0, 0.05, 0.2);
        feed(&mut store, 0, 999, ts, tau, r);
        let spec = StepCaptureSpec {
            label: "test".into(),
            demand: 0,
            response: 1,
            reference: r,
            commanded_at_s: 0.998,
            pre_s: 0.1,
            duration_s: 1.0,
            timeout_s: 2.0,
        };
        let mut cap = StepCapture::arm(spec, &store);
        assert_eq!(cap.poll(&store), &CaptureState::Waiting);
        feed(&mut store, 999, 1500, ts, tau, r);
        assert_eq!(
            cap.poll(&store),
            &CaptureState::Recording { step_time_s: 1.0 }
        );
        feed(&mut store, 1500, 2100, ts, tau, r);
        let CaptureState::Done(rec) = cap.poll(&store).clone() else {
            panic!("not done")
        };
        assert!((rec.step_time_s - 1.0).abs() < 1e-9);
        assert_eq!(rec.t.len(), 1101);
        let m = rec.metrics.as_ref().unwrap();
        // 10–90 % rise time of a first-order lag: τ ln 9.
        let rise = m.rise_time_s.unwrap();
        assert!((rise - tau * 9f64.ln()).abs() < 2e-3, "rise {rise}");
        // No overshoot beyond f32 storage rounding (0.2 as f32 is 0.2 + 3e-9, i.e. 1.5e-6 %).
        assert!(m.overshoot_pct < 1e-5, "overshoot {}", m.overshoot_pct);
        // 2 % settling: τ ln 50 (within a sample).
        assert!((m.settling_time_s.unwrap() - tau * 50f64.ln()).abs() < 2e-3);
        // ITSE of e = r e^(−t/τ): r² τ² / 4 over an infinite record.
        let itse = rec.indexes.as_ref().unwrap().itse;
        assert!(
            (itse - r * r * tau * tau / 4.0).abs() / (r * r * tau * tau / 4.0) < 0.01,
            "itse {itse}"
        );
    }

    #[test]
    fn no_step_times_out_with_a_reason() {
        let mut store = TelemetryStore::new(8192);
        feed(&mut store, 0, 100, 10.0, 0.05, 0.2);
        let spec = StepCaptureSpec {
            label: "x".into(),
            demand: 0,
            response: 1,
            reference: 0.2,
            commanded_at_s: 0.05,
            pre_s: 0.01,
            duration_s: 0.5,
            timeout_s: 1.0,
        };
        let mut cap = StepCapture::arm(spec, &store);
        feed(&mut store, 100, 1200, 10.0, 0.05, 0.2);
        match cap.poll(&store) {
            CaptureState::Failed(why) => assert!(why.contains("no step"), "{why}"),
            s => panic!("{s:?}"),
        }
    }
}
