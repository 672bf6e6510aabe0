//! The scenario options `tune` and `study` share with `sim` (`--scenario step|disturbance|
//! stewart` and each one's options), parsed once: into `sim`'s scenario for `study`, into the
//! tuner's for `tune`.

use anyhow::{Result, bail};
use clap::Args as ClapArgs;

use crate::sim::scenario::Scenario;
use crate::tune::TuneScenario;

/// `--scenario` and its options.
#[derive(Debug, Clone, ClapArgs)]
pub struct ScenarioArgs {
    /// step, disturbance or stewart (as `sim`).
    #[arg(long, default_value = "step")]
    pub scenario: String,
    /// Speed-step size for --scenario step, deg/s (default 10).
    #[arg(long, allow_hyphen_values = true)]
    pub step: Option<f64>,
    /// Torque disturbance for --scenario disturbance: freq=HZ,amplitude=NM (default 10 Hz, 1 Nm).
    #[arg(long)]
    pub disturbance: Option<String>,
    /// Base-motion preset of table 7.6 for --scenario stewart: all, yaw, pitch or roll.
    #[arg(long)]
    pub stewart: Option<String>,
    /// Simulated seconds (default: step 1.6, disturbance 5, stewart 20, as `sim`).
    #[arg(long)]
    pub duration: Option<f64>,
}

impl ScenarioArgs {
    /// The scenario as `sim` runs it; an option of another scenario is refused.
    pub fn to_sim(&self) -> Result<Scenario> {
        for (option, given, scenario) in [
            ("step", self.step.is_some(), "step"),
            ("disturbance", self.disturbance.is_some(), "disturbance"),
            ("stewart", self.stewart.is_some(), "stewart"),
        ] {
            if given && self.scenario != scenario {
                bail!(
                    "invalid --{option} with --scenario {}: allowed only with --scenario {scenario}",
                    self.scenario
                );
            }
        }
        Ok(match self.scenario.as_str() {
            "step" => {
                let a = self.step.unwrap_or(10.0);
                if !(a.is_finite() && a != 0.0 && a.abs() <= 100.0) {
                    return Err(super::invalid(
                        "step",
                        crate::error::Num(a),
                        "a non-zero speed step in deg/s, |step| ≤ 100",
                    ));
                }
                Scenario::Step {
                    amplitude: a.to_radians(),
                    at_s: 0.1,
                }
            }
            "disturbance" => Scenario::Disturbance {
                sines: super::sim::disturbance_sines(self.disturbance.as_deref())?,
            },
            "stewart" => Scenario::Stewart {
                motion: super::sim::base_motion(self.stewart.as_deref().unwrap_or("all"))?,
            },
            other => {
                return Err(super::invalid(
                    "scenario",
                    other,
                    "step, disturbance or stewart",
                ));
            }
        })
    }

    /// The scenario as the tuner scores it, with `sim`'s default durations.
    pub fn to_tune(&self) -> Result<TuneScenario> {
        if let Some(d) = self.duration
            && !(d.is_finite() && (0.2..=60.0).contains(&d))
        {
            return Err(super::invalid(
                "duration",
                crate::error::Num(d),
                "[0.2, 60] s",
            ));
        }
        Ok(match self.to_sim()? {
            Scenario::Step { amplitude, at_s } => TuneScenario::Step {
                amplitude_rad_s: amplitude,
                at_s,
                duration_s: self.duration.unwrap_or(1.6),
            },
            Scenario::Disturbance { sines } => TuneScenario::Disturbance {
                sines,
                duration_s: self.duration.unwrap_or(5.0),
            },
            Scenario::Stewart { motion } => TuneScenario::Stewart {
                motion,
                duration_s: self.duration.unwrap_or(20.0),
            },
            _ => bail!(
                "invalid --scenario {}: allowed step, disturbance or stewart",
                self.scenario
            ),
        })
    }
}
