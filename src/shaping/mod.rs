//! Loop shaping in the servo unit beyond the thesis (its 8.2): a chain of up to four filters
//! (notch, low-pass, lead-lag) between the speed controller and the torque saturation, and a
//! disturbance observer, each designed here, run by the simulated firmware (`sim::axis`),
//! included in the loop check, the loop's Bode and tuning, and placed automatically from a
//! model (`sim::auto_notch`, beside the loop check it uses).
//!
//! The text form (`sim --filters`, `tune --filters`) is a `;`-separated list:
//! `notch:f=HZ,width=HZ,depth=DB` (or `notch:f=HZ,zeta_zero=Z,zeta_pole=Z`),
//! `lowpass1:f=HZ`, `lowpass2:f=HZ[,zeta=Z]`, `leadlag:zero=HZ,pole=HZ`,
//! `observer:cutoff=HZ[,order=N][,j=KGM2][,delay=S]` (J and delay default to the axis model's).

pub mod filter;
pub mod observer;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::plant::AxisModel;

pub use filter::{FilterChain, FilterSpec, MAX_FILTERS};
pub use observer::{Observer, ObserverSpec};

/// Everything between the speed controller and the torque saturation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Shaping {
    pub filters: Vec<FilterSpec>,
    pub observer: Option<ObserverSpec>,
}

impl Shaping {
    /// No filter, no observer: the thesis's loop.
    pub fn none() -> Self {
        Self::default()
    }

    /// Whether there is nothing to do.
    pub fn is_none(&self) -> bool {
        self.filters.is_empty() && self.observer.is_none()
    }

    /// Checks every part at sample period `ts`.
    pub fn validate(&self, ts: f64) -> Result<()> {
        FilterChain::new(&self.filters, ts)?;
        if let Some(o) = &self.observer {
            o.validate(ts)?;
        }
        Ok(())
    }

    /// Parses the text form (module docs); J and delay of the observer default to `model`'s.
    pub fn parse(text: &str, model: &AxisModel, ts: f64) -> Result<Self> {
        let mut out = Shaping::none();
        const KINDS: &str = "notch, lowpass1, lowpass2, leadlag, observer";
        for item in crate::error::list_items("filters", text, ';', false)? {
            let (kind, rest) = item.split_once(':').unwrap_or((item, ""));
            let mut keys: Vec<(&str, f64)> = Vec::new();
            for (k, v) in crate::error::key_values(kind, rest, ',', "KEY=VALUE", &[])? {
                let v: f64 = v
                    .parse()
                    .ok()
                    .filter(|x: &f64| x.is_finite())
                    .ok_or_else(|| Error::param(format!("{kind} {k}"), v, "a finite number"))?;
                keys.push((k, v));
            }
            let get = |k: &str| keys.iter().find(|(n, _)| *n == k).map(|(_, v)| *v);
            let need = |k: &str| {
                get(k).ok_or_else(|| {
                    Error::param(format!("{kind} {k}"), "missing", "a value (e.g. f=40)")
                })
            };
            let allowed: &[&str] = match kind {
                "notch" => &["f", "width", "depth", "zeta_zero", "zeta_pole"],
                "lowpass1" => &["f"],
                "lowpass2" => &["f", "zeta"],
                "leadlag" => &["zero", "pole"],
                "observer" => &["cutoff", "order", "j", "delay"],
                _ => return Err(Error::param("filter kind", kind, format!("one of {KINDS}"))),
            };
            if let Some((k, _)) = keys.iter().find(|(k, _)| !allowed.contains(k)) {
                return Err(Error::param(
                    format!("{kind} key"),
                    k,
                    format!("one of {}", allowed.join(", ")),
                ));
            }
            let spec = match kind {
                "notch" => match (
                    get("width"),
                    get("depth"),
                    get("zeta_zero"),
                    get("zeta_pole"),
                ) {
                    (Some(w), Some(d), None, None) => FilterSpec::notch(need("f")?, w, d)?,
                    (None, None, Some(z), Some(p)) => FilterSpec::Notch {
                        f_hz: need("f")?,
                        zeta_zero: z,
                        zeta_pole: p,
                    },
                    _ => {
                        return Err(Error::param(
                            "notch",
                            item,
                            "f with width and depth, or f with zeta_zero and zeta_pole",
                        ));
                    }
                },
                "lowpass1" => FilterSpec::LowPass1 { f_hz: need("f")? },
                "lowpass2" => FilterSpec::LowPass2 {
                    f_hz: need("f")?,
                    zeta: get("zeta").unwrap_or(std::f64::consts::FRAC_1_SQRT_2),
                },
                "leadlag" => FilterSpec::LeadLag {
                    zero_hz: need("zero")?,
                    pole_hz: need("pole")?,
                },
                _ => {
                    if out.observer.is_some() {
                        return Err(Error::param("observer", item, "one observer"));
                    }
                    let order = get("order").unwrap_or(2.0);
                    if order.fract() != 0.0 || !(1.0..=3.0).contains(&order) {
                        return Err(Error::param("observer order", order, "1, 2 or 3"));
                    }
                    let o = ObserverSpec {
                        inertia_kg_m2: get("j").unwrap_or(model.inertia_kg_m2),
                        delay_s: get("delay").unwrap_or(model.delay_s),
                        order: order as u8,
                        cutoff_hz: need("cutoff")?,
                    };
                    o.validate(ts)?;
                    out.observer = Some(o);
                    continue;
                }
            };
            spec.validate(ts)?;
            out.filters.push(spec);
        }
        out.validate(ts)?;
        Ok(out)
    }

    /// The text form, read back by [`Shaping::parse`] to the same shaping.
    pub fn to_text(&self) -> String {
        let mut parts: Vec<String> = self
            .filters
            .iter()
            .map(|f| match *f {
                FilterSpec::Notch {
                    f_hz,
                    zeta_zero,
                    zeta_pole,
                } => format!("notch:f={f_hz},zeta_zero={zeta_zero},zeta_pole={zeta_pole}"),
                FilterSpec::LowPass1 { f_hz } => format!("lowpass1:f={f_hz}"),
                FilterSpec::LowPass2 { f_hz, zeta } => format!("lowpass2:f={f_hz},zeta={zeta}"),
                FilterSpec::LeadLag { zero_hz, pole_hz } => {
                    format!("leadlag:zero={zero_hz},pole={pole_hz}")
                }
            })
            .collect();
        if let Some(o) = &self.observer {
            parts.push(format!(
                "observer:cutoff={},order={},j={},delay={}",
                o.cutoff_hz, o.order, o.inertia_kg_m2, o.delay_s
            ));
        }
        parts.join(";")
    }
}

/// The shaping as the servo unit runs it, one axis.
#[derive(Debug, Clone)]
pub struct ShapingRuntime {
    chain: FilterChain,
    observer: Option<Observer>,
    ts: f64,
    /// The rate of the last tick (an observer switched on starts from it).
    last_rate: f64,
}

impl ShapingRuntime {
    /// At rest.
    pub fn new(shaping: &Shaping, ts: f64) -> Result<Self> {
        Ok(Self {
            chain: FilterChain::new(&shaping.filters, ts)?,
            observer: shaping.observer.map(|o| Observer::new(o, ts)).transpose()?,
            ts,
            last_rate: 0.0,
        })
    }

    /// The shaping in force.
    pub fn shaping(&self) -> Shaping {
        Shaping {
            filters: self.chain.specs().to_vec(),
            observer: self.observer.as_ref().map(|o| *o.spec()),
        }
    }

    /// Replaces the shaping while running: the filter chain bumplessly; an observer whose
    /// parameters change (or that is switched on) starts at rest, its estimate building up at
    /// its own cutoff, so the command does not jump. On error nothing changes.
    pub fn set(&mut self, shaping: &Shaping) -> Result<()> {
        let observer = match (&self.observer, shaping.observer) {
            (Some(o), Some(s)) if *o.spec() == s => self.observer.clone(),
            (_, Some(s)) => Some(Observer::new_running(s, self.ts, self.last_rate)?),
            (_, None) => None,
        };
        self.chain.set_specs(&shaping.filters)?;
        self.observer = observer;
        Ok(())
    }

    /// Replaces the filter chain by uploaded sections (bumplessly; the observer is kept).
    pub fn set_chain_sections(&mut self, rows: &[[f64; 6]]) -> Result<()> {
        self.chain.set_sections(rows)
    }

    /// The filter chain as it runs.
    pub fn chain(&self) -> &FilterChain {
        &self.chain
    }

    /// One tick: the controller's output and the measured rate → the torque request.
    #[inline]
    pub fn command(&mut self, controller_output: f64, rate: f64) -> f64 {
        self.last_rate = rate;
        let f = self.chain.process(controller_output);
        match self.observer.as_mut() {
            Some(o) => f - o.update(rate),
            None => f,
        }
    }

    /// The torque really applied this tick (after the saturation), for the observer.
    #[inline]
    pub fn applied(&mut self, u: f64) {
        if let Some(o) = self.observer.as_mut() {
            o.applied(u);
        }
    }

    /// The observer's last estimate (0 without one).
    pub fn estimate(&self) -> f64 {
        self.observer.as_ref().map_or(0.0, |o| o.estimate())
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.last_rate = 0.0;
        self.chain.reset();
        if let Some(o) = self.observer.as_mut() {
            o.reset();
        }
    }

    /// What the controller's output sees at `w` rad/s, from the plant's sampled response
    /// `p`: the filters times the plant with the observer closed around it.
    pub fn shaped_plant(&self, p: Complex64, w: f64) -> Complex64 {
        let p = match &self.observer {
            Some(o) => o.effective_plant(p, w),
            None => p,
        };
        self.chain.freq_response(w) * p
    }
}
