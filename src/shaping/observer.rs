//! The disturbance observer (DOB) of one axis: the nominal inverse model 1/(J_n s) estimates
//! the torque that acts besides the command, `d̂ = Q·(J_n s ω) − Q·(u delayed)`, and the
//! estimate is subtracted from the torque command. Q is a low-pass `1/(τ s + 1)^n` (order n
//! and cutoff settable) that makes `J_n s Q` proper and sets how fast the estimate follows.
//! The command enters delayed by the plant's delay (whole ticks), so that the two paths see the
//! same instants: without it the observer would read the delay as a disturbance and, past a
//! low cutoff, go unstable.
//!
//! Discretized like the filters: Tustin prewarped at the cutoff. The loop check uses the
//! closed form of the loop with the observer: the controller sees the plant
//! `P / (1 + Q_s P − Q z^−m)`, with `Q_s = J_n s Q`.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_range};
use crate::lti::{Discretization, Domain, Sos, SosFilter, Zpk, discretize};

/// The observer's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObserverSpec {
    /// Nominal inertia (kg·m²): the model's J.
    pub inertia_kg_m2: f64,
    /// Nominal delay from the torque command to the measured rate (s): the model's `delay_s`.
    pub delay_s: f64,
    /// Order n of Q.
    pub order: u8,
    /// Cutoff of Q (Hz).
    pub cutoff_hz: f64,
}

impl ObserverSpec {
    /// The observer for a model: its J and delay, Q of order 2 at `cutoff_hz`.
    pub fn for_model(model: &crate::plant::AxisModel, cutoff_hz: f64) -> Self {
        Self {
            inertia_kg_m2: model.inertia_kg_m2,
            delay_s: model.delay_s,
            order: 2,
            cutoff_hz,
        }
    }

    /// Checks the fields; the error names the field and the range.
    pub fn validate(&self, ts: f64) -> Result<()> {
        check_range("observer inertia_kg_m2", self.inertia_kg_m2, 1e-6, 1e3)?;
        check_range("observer delay_s", self.delay_s, 0.0, 0.05)?;
        if !(1..=3).contains(&self.order) {
            return Err(Error::param("observer order", self.order, "1, 2 or 3"));
        }
        check_range("observer cutoff_hz", self.cutoff_hz, 0.1, 0.2 / ts)?;
        Ok(())
    }

    /// Whole ticks the command is delayed by before it meets the rate path: the delay plus the
    /// half tick of the hold, and the tick between a command and the rate it moves.
    pub fn delay_ticks(&self, ts: f64) -> usize {
        (self.delay_s / ts + 0.5).ceil() as usize
    }

    /// Q and J_n s Q at `ts` (Tustin prewarped at the cutoff).
    fn filters(&self, ts: f64) -> Result<(Zpk, Zpk)> {
        self.validate(ts)?;
        let wc = 2.0 * PI * self.cutoff_hz;
        let n = self.order as usize;
        let poles = vec![Complex64::new(-wc, 0.0); n];
        let c = Domain::Continuous;
        let q = Zpk::new(Vec::new(), poles.clone(), wc.powi(n as i32), c)?;
        let qs = Zpk::new(
            vec![Complex64::new(0.0, 0.0)],
            poles,
            self.inertia_kg_m2 * wc.powi(n as i32),
            c,
        )?;
        let rule = Discretization::TustinPrewarp { w: wc };
        Ok((discretize(&q, ts, rule)?, discretize(&qs, ts, rule)?))
    }
}

/// The observer as the servo unit runs it.
#[derive(Debug, Clone)]
pub struct Observer {
    spec: ObserverSpec,
    ts: f64,
    q: Sos,
    qs: Sos,
    q_filter: SosFilter,
    qs_filter: SosFilter,
    /// Past applied commands, newest at `(head) & mask`.
    ring: Vec<f64>,
    head: usize,
    m: usize,
    estimate: f64,
}

impl Observer {
    /// The observer at rest.
    pub fn new(spec: ObserverSpec, ts: f64) -> Result<Self> {
        let (q, qs) = spec.filters(ts)?;
        let (q, qs) = (q.to_sos(), qs.to_sos());
        let m = spec.delay_ticks(ts);
        Ok(Self {
            spec,
            ts,
            q_filter: SosFilter::new(&q)?,
            qs_filter: SosFilter::new(&qs)?,
            q,
            qs,
            ring: vec![0.0; (m + 1).next_power_of_two()],
            head: 0,
            m,
            estimate: 0.0,
        })
    }

    /// The observer switched on while the axis turns at `rate`: the rate path starts in its
    /// steady state (J_n s has a zero at DC, so its output is 0) and the command path at rest,
    /// so the estimate starts at 0 and builds up at Q's pace instead of kicking the command.
    pub fn new_running(spec: ObserverSpec, ts: f64, rate: f64) -> Result<Self> {
        let mut o = Self::new(spec, ts)?;
        if o.qs_filter.set_steady_input(rate).is_none() {
            o.qs_filter.reset();
        }
        Ok(o)
    }

    /// Its parameters.
    pub fn spec(&self) -> &ObserverSpec {
        &self.spec
    }

    /// The last estimate of the disturbance torque (Nm).
    pub fn estimate(&self) -> f64 {
        self.estimate
    }

    /// One tick: the measured rate now; returns the estimate to subtract from this tick's
    /// command. Call [`Observer::applied`] with the command that was really applied.
    #[inline]
    pub fn update(&mut self, rate: f64) -> f64 {
        let mask = self.ring.len() - 1;
        // The command of m ticks ago (the newest is at `head`, written last tick).
        let old = self.ring[(self.head + self.ring.len() - self.m.saturating_sub(1)) & mask];
        let old = if self.m == 0 { 0.0 } else { old };
        let a = self.qs_filter.process(rate);
        let b = self.q_filter.process(old);
        self.estimate = a - b;
        self.estimate
    }

    /// Records the command applied this tick (after the saturation).
    #[inline]
    pub fn applied(&mut self, u: f64) {
        let mask = self.ring.len() - 1;
        self.head = (self.head + 1) & mask;
        self.ring[self.head] = u;
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.q_filter.reset();
        self.qs_filter.reset();
        self.ring.iter_mut().for_each(|v| *v = 0.0);
        self.estimate = 0.0;
    }

    /// The plant the controller sees with the observer in the loop, from the plant's sampled
    /// response `p` at `w` rad/s: `P / (1 + Q_s P − Q z^−m)`.
    pub fn effective_plant(&self, p: Complex64, w: f64) -> Complex64 {
        let z = Complex64::from_polar(1.0, w * self.ts);
        let one = Complex64::new(1.0, 0.0);
        let delay = z.powi(-(self.m as i32));
        p / (one + self.qs.freq_response(w) * p - self.q.freq_response(w) * delay)
    }
}
