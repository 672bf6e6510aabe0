//! The scenario runs of the simulated gimbal's report: every experiment's simulations as one
//! list of jobs (so that they run on all cores together), where each experiment finds its
//! runs in the results, and one job's run reduced to the figures and traces the report uses.

use anyhow::Result;

use super::thesis::{self, CONTROLLERS, Controller, Set};
use super::{Models, Run, Sensitivity, StepRow, Variant, controller, find, inputs};
use crate::analysis::accuracy::stabilization_accuracy;
use crate::control::FopidParams;
use crate::plant::{Axis, AxisModel, BaseMotion, Sine};
use crate::sim::axis::TS;
use crate::sim::scenario::{self, Scenario, ScenarioConfig};

/// One simulation to run.
pub(super) struct Job {
    axis: Axis,
    model: AxisModel,
    controller: FopidParams,
    scenario: Scenario,
    duration_s: Option<f64>,
    decimate: usize,
}

/// Every experiment's jobs, and for each experiment the index of its first job.
#[derive(Default)]
pub(super) struct Plan {
    pub jobs: Vec<Job>,
    /// Per axis and controller: the default record's job, the long record's next.
    steps: Vec<(Axis, Controller, usize)>,
    /// The traverse table 6.1 FOC's long step with the cable coupling off.
    nocable_step: usize,
    /// Table 7.7's rows: the FOC's job, the IOC's next.
    stabilization: Vec<(&'static str, Axis, usize)>,
    /// Per change: the four columns' jobs from here.
    sensitivity: Vec<(Variant, usize)>,
    /// Per axis and frequency: the FOC's job, the IOC's next.
    disturbance: Vec<(Axis, f64, usize)>,
}

impl Plan {
    /// The jobs of the steps, stabilization, its sensitivity runs and disturbance rejection.
    pub fn new(models: &Models) -> Result<Self> {
        let mut plan = Self::default();
        plan.add_steps(models)?;
        plan.add_stabilization(models)?;
        plan.add_sensitivity(models)?;
        plan.add_disturbance(models)?;
        Ok(plan)
    }

    fn push(&mut self, job: Job) -> usize {
        self.jobs.push(job);
        self.jobs.len() - 1
    }

    /// Steps: per axis, per controller, default and long record; then the traverse table 6.1
    /// FOC's long record without the cable coupling.
    fn add_steps(&mut self, models: &Models) -> Result<()> {
        let step = Scenario::Step {
            amplitude: inputs::STEP_DEG_S * (std::f64::consts::PI / 180.0),
            at_s: inputs::STEP_AT_S,
        };
        for axis in Axis::ALL {
            for c in CONTROLLERS {
                let first = self.jobs.len();
                for duration_s in [None, Some(inputs::LONG_STEP_S)] {
                    self.push(Job {
                        axis,
                        model: models.of(axis).clone(),
                        controller: controller(&c, axis)?,
                        scenario: step.clone(),
                        duration_s,
                        decimate: if duration_s.is_none() { 1 } else { 5 },
                    });
                }
                self.steps.push((axis, c, first));
            }
        }
        self.nocable_step = self.push(Job {
            axis: Axis::Traverse,
            model: without_cable(models, Axis::Traverse),
            controller: controller(&find(Set::SimOptimal, "FOC"), Axis::Traverse)?,
            scenario: step,
            duration_s: Some(inputs::LONG_STEP_S),
            decimate: 5,
        });
        Ok(())
    }

    /// Stabilization with the hand-tuned gains: the rows of table 7.7.
    fn add_stabilization(&mut self, models: &Models) -> Result<()> {
        for (given, axis, _, _) in thesis::STABILIZATION_MRAD {
            let p = given.split_whitespace().next().unwrap_or("all");
            let first = self.jobs.len();
            for c in [find(Set::HandTuned, "FOC"), find(Set::HandTuned, "IOC")] {
                self.push(stewart_job(axis, models.of(axis).clone(), &c, preset(p))?);
            }
            self.stabilization.push((given, axis, first));
        }
        Ok(())
    }

    /// The stabilization experiment with one thing changed, on both axes with both
    /// hand-tuned controllers.
    fn add_sensitivity(&mut self, models: &Models) -> Result<()> {
        let (foc, ioc) = (find(Set::HandTuned, "FOC"), find(Set::HandTuned, "IOC"));
        let cols = [
            (Axis::Traverse, foc),
            (Axis::Traverse, ioc),
            (Axis::Elevation, foc),
            (Axis::Elevation, ioc),
        ];
        for v in [Variant::RollOnly, Variant::NoCable, Variant::Friction] {
            let first = self.jobs.len();
            for (axis, c) in cols {
                let (model, p) = match v {
                    Variant::RollOnly => (models.of(axis).clone(), "roll"),
                    Variant::NoCable => (without_cable(models, axis), "all"),
                    Variant::Friction => (with_friction(models, axis), "all"),
                };
                self.push(stewart_job(axis, model, &c, preset(p))?);
            }
            self.sensitivity.push((v, first));
        }
        Ok(())
    }

    /// Disturbance rejection with the simulation-optimal gains: per axis and frequency.
    fn add_disturbance(&mut self, models: &Models) -> Result<()> {
        for axis in Axis::ALL {
            for f in inputs::DISTURBANCE_HZ {
                let first = self.jobs.len();
                for c in [find(Set::SimOptimal, "FOC"), find(Set::SimOptimal, "IOC")] {
                    let sine = Sine::new(f, inputs::DISTURBANCE_NM);
                    sine.validate("disturbance")?;
                    self.push(Job {
                        axis,
                        model: models.of(axis).clone(),
                        controller: controller(&c, axis)?,
                        scenario: Scenario::Disturbance { sines: vec![sine] },
                        duration_s: None,
                        decimate: 5,
                    });
                }
                self.disturbance.push((axis, f, first));
            }
        }
        Ok(())
    }

    /// Simulated time of the jobs, s.
    pub fn simulated_s(&self) -> Result<f64> {
        Ok(self
            .jobs
            .iter()
            .map(|j| {
                j.duration_s
                    .map_or_else(|| j.scenario.default_duration(), Ok)
            })
            .sum::<crate::error::Result<f64>>()?)
    }

    /// The runs of every job, in the order of the jobs.
    pub fn run(&self) -> Result<Vec<Run>> {
        use rayon::prelude::*;
        self.jobs.par_iter().map(run_job).collect()
    }

    /// The step rows from the runs of [`Plan::run`].
    pub fn steps(&self, runs: &[Run]) -> Vec<StepRow> {
        self.steps
            .iter()
            .map(|&(axis, controller, i)| StepRow {
                axis,
                controller,
                default_record: runs[i].clone(),
                long_record: runs[i + 1].clone(),
            })
            .collect()
    }

    /// The long step without the cable coupling.
    pub fn nocable_step(&self, runs: &[Run]) -> Run {
        runs[self.nocable_step].clone()
    }

    /// Table 7.7's rows: (given, axis, FOC run, IOC run).
    pub fn stabilization(&self, runs: &[Run]) -> Vec<(&'static str, Axis, Run, Run)> {
        self.stabilization
            .iter()
            .map(|&(g, a, i)| (g, a, runs[i].clone(), runs[i + 1].clone()))
            .collect()
    }

    /// The sensitivity runs, four columns each.
    pub fn sensitivity(&self, runs: &[Run]) -> Vec<Sensitivity> {
        self.sensitivity
            .iter()
            .map(|&(what, i)| Sensitivity {
                what,
                runs: [
                    runs[i].clone(),
                    runs[i + 1].clone(),
                    runs[i + 2].clone(),
                    runs[i + 3].clone(),
                ],
            })
            .collect()
    }

    /// The disturbance rows: (axis, Hz, FOC run, IOC run).
    pub fn disturbance(&self, runs: &[Run]) -> Vec<(Axis, f64, Run, Run)> {
        self.disturbance
            .iter()
            .map(|&(a, f, i)| (a, f, runs[i].clone(), runs[i + 1].clone()))
            .collect()
    }
}

/// The stabilization scenario (`--scenario stewart`, its default duration) of a controller.
fn stewart_job(axis: Axis, model: AxisModel, c: &Controller, motion: BaseMotion) -> Result<Job> {
    Ok(Job {
        axis,
        model,
        controller: controller(c, axis)?,
        scenario: Scenario::Stewart { motion },
        duration_s: None,
        decimate: 10,
    })
}

/// An axis's model with the cable coupling to the base off.
fn without_cable(models: &Models, axis: Axis) -> AxisModel {
    let mut m = models.of(axis).clone();
    m.base_coupling.enabled = false;
    m
}

/// An axis's model with friction on.
fn with_friction(models: &Models, axis: Axis) -> AxisModel {
    let mut m = models.of(axis).clone();
    m.friction.enabled = true;
    m
}

/// One job's run, reduced to the figures and the (decimated) trace the report uses.
fn run_job(job: &Job) -> Result<Run> {
    let result = scenario::run(&ScenarioConfig {
        axis: job.axis,
        model: job.model.clone(),
        controller: job.controller.clone(),
        scenario: job.scenario.clone(),
        duration_s: job.duration_s,
        seed: inputs::SEED,
    })?;
    let rad = std::f64::consts::PI / 180.0;
    let max = |c: usize| result.rows.iter().fold(0.0f64, |m, r| m.max(r[c].abs()));
    let skip = (inputs::DISTURBANCE_SKIP_S / TS).round() as usize;
    let after_skip_mrad = match job.scenario {
        Scenario::Disturbance { .. } if result.rows.len() > skip + 2 => {
            let g: Vec<f64> = result.rows[skip..].iter().map(|r| r[2] * rad).collect();
            Some(stabilization_accuracy(TS, &g)?.sigma_mrad)
        }
        _ => None,
    };
    Ok(Run {
        step: result.step.clone(),
        stabilization_mrad: result.stabilization_mrad,
        after_skip_mrad,
        max_abs_torque_nm: max(4),
        any_saturated: result.rows.iter().any(|r| r[12] != 0.0),
        max_abs_gyro_deg_s: max(2),
        max_abs_base_deg_s: max(14),
        trace: result
            .rows
            .iter()
            .step_by(job.decimate.max(1))
            .map(|r| [r[0], r[1], r[2], r[14]])
            .collect(),
    })
}

/// The base motion of a `--stewart` preset (as `sim` reads it; an unknown name is the whole
/// table 7.6, the report only names known ones).
fn preset(name: &str) -> BaseMotion {
    BaseMotion::preset(name).unwrap_or_else(BaseMotion::table_7_6)
}
