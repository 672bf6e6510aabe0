//! The simulated servo unit: both axes, the video tracker, the safety functions (limits,
//! e-stop, the safe stop the link's heartbeat watchdog calls) and the simulator-only disturbances, stepped at 1 kHz.
//!
//! It is a plain deterministic state machine: the same seed and the same calls give
//! bit-identical signals. Pacing (as fast as possible, or real time) is the caller's
//! ([`crate::sim::clock`]); the link's device server drives it for the protocol.

use std::sync::Arc;

use serde::Serialize;

use crate::analysis::multisine::MultisinePlan;
use crate::analysis::sweep::SweepPlan;
use crate::control::FopidParams;
use crate::error::{Error, Result};
use crate::plant::{Axis, AxisModel, BaseMotion, Sine};
use crate::sim::axis::{AxisServo, LoopSettings, Mode, TS, TrackInput};
use crate::sim::generator::{
    Generator, MultisineProgress, MultisineRun, SweepLoop, SweepProgress, SweepRun,
};
use crate::sim::tracker::{TrackerParams, VideoTracker};
use crate::sim::trajectory::LosTrajectory;

/// Everything a servo unit is built from.
#[derive(Debug, Clone)]
pub struct UnitConfig {
    pub traverse: AxisModel,
    pub elevation: AxisModel,
    pub traverse_controller: FopidParams,
    pub elevation_controller: FopidParams,
    pub traverse_loops: LoopSettings,
    pub elevation_loops: LoopSettings,
    pub tracker: TrackerParams,
    pub seed: u64,
}

impl UnitConfig {
    /// The default models with the thesis's simulation-optimal speed controllers (tables 6.1,
    /// 6.2: PI^λ by Muir N = 5).
    pub fn thesis_defaults(seed: u64) -> Result<Self> {
        let elevation_controller = FopidParams {
            kp: 0.4141,
            ki: 14.5674,
            lambda: -0.9481,
            ..FopidParams::default()
        };
        Ok(Self {
            traverse: AxisModel::default_for(Axis::Traverse),
            elevation: AxisModel::default_for(Axis::Elevation),
            traverse_controller: FopidParams::default(),
            elevation_controller,
            traverse_loops: LoopSettings::default(),
            elevation_loops: LoopSettings::default(),
            tracker: TrackerParams::default(),
            seed,
        })
    }
}

/// Device status flags.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct UnitStatus {
    pub estop: bool,
    pub stabilization: bool,
    pub saturated: [bool; 2],
    pub sweep_active: [bool; 2],
    pub modes: [Mode; 2],
}

/// Things that happened, for the host.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum UnitEvent {
    SweepProgress {
        axis: Axis,
        progress: SweepProgress,
    },
    /// A multisine period started (sent once per period, not every 100 ms).
    MultisineProgress {
        axis: Axis,
        progress: MultisineProgress,
    },
    /// A sweep or a multisine completed.
    SweepDone {
        axis: Axis,
    },
    SweepAborted {
        axis: Axis,
    },
}

/// The simulated servo unit.
#[derive(Debug)]
pub struct ServoUnit {
    axes: [AxisServo; 2],
    tracker: VideoTracker,
    /// The trajectory, its start time and the LOS offset (az, el) that puts its start on the
    /// bore-sight (the tracker has acquired the target when tracking starts).
    trajectory: Option<(Arc<LosTrajectory>, f64, (f64, f64))>,
    t: f64,
    ticks: u64,
    estop: bool,
    stabilization: bool,
    events: Vec<UnitEvent>,
}

/// Index of an axis in the unit.
fn idx(axis: Axis) -> usize {
    match axis {
        Axis::Traverse => 0,
        Axis::Elevation => 1,
    }
}

impl ServoUnit {
    /// Builds the unit; each axis's noise has its own stream derived from the seed.
    pub fn new(config: UnitConfig) -> Result<Self> {
        if config.traverse.axis != Axis::Traverse || config.elevation.axis != Axis::Elevation {
            return Err(Error::param(
                "model.axis",
                format!("{} / {}", config.traverse.axis, config.elevation.axis),
                "a traverse model and an elevation model",
            ));
        }
        let t = AxisServo::new(
            &config.traverse,
            config.traverse_controller,
            config.traverse_loops,
            config.seed.wrapping_mul(2),
        )?;
        let e = AxisServo::new(
            &config.elevation,
            config.elevation_controller,
            config.elevation_loops,
            config.seed.wrapping_mul(2).wrapping_add(1),
        )?;
        Ok(Self {
            axes: [t, e],
            tracker: VideoTracker::new(config.tracker, config.seed ^ 0x7472_6163)?,
            trajectory: None,
            t: 0.0,
            ticks: 0,
            estop: false,
            stabilization: true,
            events: Vec::with_capacity(64),
        })
    }

    /// One axis.
    pub fn axis(&self, axis: Axis) -> &AxisServo {
        &self.axes[idx(axis)]
    }

    /// One axis, mutable (disturbance injection, direct tests).
    pub fn axis_mut(&mut self, axis: Axis) -> &mut AxisServo {
        &mut self.axes[idx(axis)]
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// Ticks so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Status flags.
    pub fn status(&self) -> UnitStatus {
        UnitStatus {
            estop: self.estop,
            stabilization: self.stabilization,
            saturated: [
                self.axes[0].signals().saturated,
                self.axes[1].signals().saturated,
            ],
            sweep_active: [self.axes[0].sweep_active(), self.axes[1].sweep_active()],
            modes: [self.axes[0].mode(), self.axes[1].mode()],
        }
    }

    /// Events since the last call.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, UnitEvent> {
        self.events.drain(..)
    }

    /// Safe stop (the host watchdog tripped, see [`crate::link::server`]): torque zero and
    /// every axis off at once, sweeps aborted; unlike the e-stop nothing is latched.
    pub fn safe_stop(&mut self) {
        for a in &mut self.axes {
            if a.abort_sweep() {
                self.events.push(UnitEvent::SweepAborted { axis: a.axis() });
            }
            a.set_mode(Mode::Off);
        }
    }

    /// Emergency stop: torque zero, every axis off, sweeps aborted. Holds until cleared.
    pub fn estop(&mut self) {
        self.estop = true;
        for a in &mut self.axes {
            if a.abort_sweep() {
                self.events.push(UnitEvent::SweepAborted { axis: a.axis() });
            }
            a.set_mode(Mode::Off);
        }
    }

    /// Clears the e-stop (axes stay off until a mode is set).
    pub fn clear_estop(&mut self) {
        self.estop = false;
    }

    /// Sets an axis's mode; refused during an e-stop except `off`.
    pub fn set_mode(&mut self, axis: Axis, mode: Mode) -> Result<()> {
        if self.estop && mode != Mode::Off {
            return Err(Error::param(
                "mode",
                mode.name(),
                "off only while the e-stop is active (clear it first)",
            ));
        }
        if mode == Mode::Track && self.trajectory.is_none() {
            return Err(Error::param(
                "mode",
                "track",
                "a target trajectory loaded first (start tracking)",
            ));
        }
        self.axes[idx(axis)].set_mode(mode);
        Ok(())
    }

    /// Sets an axis's demand in its mode's unit.
    pub fn set_demand(&mut self, axis: Axis, value: f64) -> Result<()> {
        self.axes[idx(axis)].set_demand(value)
    }

    /// Starts or stops a generator on an axis.
    pub fn set_generator(&mut self, axis: Axis, generator: Option<Generator>) -> Result<()> {
        self.axes[idx(axis)].set_generator(generator)
    }

    /// Replaces an axis's speed controller (bumpless).
    pub fn set_controller(&mut self, axis: Axis, params: FopidParams) -> Result<()> {
        self.axes[idx(axis)].set_controller(params)
    }

    /// Starts a sweep on an axis; returns its duration (s).
    pub fn start_sweep(
        &mut self,
        axis: Axis,
        plan: &SweepPlan,
        sweep_loop: SweepLoop,
    ) -> Result<f64> {
        if self.estop {
            return Err(Error::param(
                "sweep",
                "start",
                "no sweep while the e-stop is active",
            ));
        }
        let run = SweepRun::new(plan, sweep_loop, TS)?;
        self.axes[idx(axis)].check_excitation_amplitude(plan.amplitude, sweep_loop)?;
        let d = run.schedule().duration_s();
        self.axes[idx(axis)].start_sweep(run);
        Ok(d)
    }

    /// Starts a multisine on an axis; returns its duration (s). Refused, with the reason, for
    /// an invalid plan and while the e-stop is active.
    pub fn start_multisine(
        &mut self,
        axis: Axis,
        plan: &MultisinePlan,
        sweep_loop: SweepLoop,
    ) -> Result<f64> {
        if self.estop {
            return Err(Error::param(
                "multisine",
                "start",
                "no excitation while the e-stop is active",
            ));
        }
        let run = MultisineRun::new(plan, sweep_loop, TS)?;
        self.axes[idx(axis)].check_excitation_amplitude(plan.amplitude, sweep_loop)?;
        let d = run.schedule().duration_s();
        self.axes[idx(axis)].start_multisine(run);
        Ok(d)
    }

    /// Aborts an axis's sweep or multisine; whether one was running.
    pub fn abort_sweep(&mut self, axis: Axis) -> bool {
        let was = self.axes[idx(axis)].abort_sweep();
        if was {
            self.events.push(UnitEvent::SweepAborted { axis });
        }
        was
    }

    /// Stabilized (gyro) or non-stabilized (encoder) feedback on both axes.
    pub fn set_stabilization(&mut self, on: bool) {
        self.stabilization = on;
        for a in &mut self.axes {
            a.set_stabilized(on);
        }
    }

    /// Simulator only: torque-disturbance sines on an axis.
    pub fn set_torque_disturbance(&mut self, axis: Axis, sines: &[Sine]) -> Result<()> {
        self.axes[idx(axis)]
            .plant_mut()
            .set_torque_disturbance(sines)
    }

    /// The loop-shaping filters and observer of `axis` (bumpless; on error nothing changes).
    pub fn set_shaping(&mut self, axis: Axis, shaping: &crate::shaping::Shaping) -> Result<()> {
        self.axes[idx(axis)].set_shaping(shaping)
    }

    /// Simulator only: base motion of the Stewart platform (both axes).
    pub fn set_base_motion(&mut self, motion: &BaseMotion) -> Result<()> {
        for a in &mut self.axes {
            a.plant_mut().set_base_motion(motion)?;
        }
        Ok(())
    }

    /// Loads a target trajectory for tracking; it starts now, with its first LOS on the
    /// gimbal's present bore-sight (the target has just been acquired).
    pub fn start_tracking(&mut self, trajectory: Arc<LosTrajectory>) {
        let first = trajectory.sample(0.0);
        let off = (
            self.axes[0].signals().true_angle - first.azimuth,
            self.axes[1].signals().true_angle - first.elevation,
        );
        self.trajectory = Some((trajectory, self.t, off));
    }

    /// One 1 kHz tick of both axes.
    pub fn tick(&mut self) {
        let mut inputs = [TrackInput::default(); 2];
        if let Some((traj, t0, (off_az, off_el))) = &self.trajectory {
            let mut target = traj.sample(self.t - t0);
            target.azimuth += off_az;
            target.elevation += off_el;
            let (az, el) = (
                self.axes[0].signals().true_angle,
                self.axes[1].signals().true_angle,
            );
            let out = self.tracker.update(self.t, &target, az, el);
            inputs[0] = TrackInput {
                error: out.error_az,
                target_velocity: out.velocity_az,
                locked: out.locked,
            };
            inputs[1] = TrackInput {
                error: out.error_el,
                target_velocity: out.velocity_el,
                locked: out.locked,
            };
        }
        for (k, a) in self.axes.iter_mut().enumerate() {
            let was_sweeping = a.sweep_active();
            let period_before = a.multisine_progress().map(|p| p.period);
            let done = a.tick(inputs[k], self.estop);
            if done.is_some() {
                self.events.push(UnitEvent::SweepDone { axis: a.axis() });
            } else if let Some(progress) = a.multisine_progress() {
                if Some(progress.period) != period_before {
                    self.events.push(UnitEvent::MultisineProgress {
                        axis: a.axis(),
                        progress,
                    });
                }
            } else if was_sweeping
                && self.ticks.is_multiple_of(100)
                && let Some(progress) = a.sweep_progress()
            {
                self.events.push(UnitEvent::SweepProgress {
                    axis: a.axis(),
                    progress,
                });
            }
        }
        // Bounded: a host that never drains loses the oldest events, never memory.
        if self.events.len() > 1024 {
            self.events.drain(..512);
        }
        self.t += TS;
        self.ticks += 1;
    }
}
