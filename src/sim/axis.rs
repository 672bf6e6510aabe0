//! One axis of the servo unit's firmware at 1 kHz: the torque, speed and position loops over the
//! axis's plant, its modes, limiters, generators and sweep (thesis 5.1, figures 5.1–5.4).
//!
//! Order of one tick, as on the DSP: read the sensors (the latest gyro sample, the encoder),
//! form the speed demand for the mode (position loop, tracker, demand, generator, sweep), run
//! the speed controller with the previous tick's torque-saturation flag for anti-windup,
//! saturate the torque command at the motor limit, and hand it to the torque loop (the plant).
//! All controllers work in SI (rad/s error in, Nm out), so the thesis's gains apply unchanged.

use serde::{Deserialize, Serialize};

use crate::control::{Fopid, FopidParams, OutputLimits, PositionP, Saturation, SpeedLimiter};
use crate::error::{Error, Result, check_range};
use crate::plant::{Axis, AxisModel, AxisPlant, PlantConfig};
use crate::shaping::{Shaping, ShapingRuntime};
use crate::sim::generator::{
    Excitation, Generator, MultisineProgress, MultisineRun, SweepLoop, SweepProgress, SweepRun,
};
use crate::sim::tracker::wrap_pi;

/// Servo-unit period (s): the 1 kHz of the loops, the sweep plans and the test channel
/// (defined in [`crate::unit`]).
pub use crate::unit::TS;

/// Operating mode of an axis.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Torque zero, controllers at rest.
    #[default]
    Off,
    /// The demand is a torque command (Nm), speed loop open.
    Torque,
    /// The demand is a speed (rad/s), speed loop closed.
    Speed,
    /// The demand is an angle (rad), position loop closed around the speed loop.
    Position,
    /// The video tracker's bore-sight error drives the position loop, with target-velocity
    /// feed-forward.
    Track,
}

impl Mode {
    /// All modes, in protocol order.
    pub const ALL: [Mode; 5] = [
        Mode::Off,
        Mode::Torque,
        Mode::Speed,
        Mode::Position,
        Mode::Track,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Off => "off",
            Mode::Torque => "torque",
            Mode::Speed => "speed",
            Mode::Position => "position",
            Mode::Track => "track",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Mode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| Error::param("mode", s, "one of off, torque, speed, position, track"))
    }
}

/// Settings of an axis's firmware loops besides the speed controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopSettings {
    /// Position-loop proportional gain (1/s: rad/s of speed demand per rad of error).
    pub position_kp: f64,
    /// Speed limiter (rad/s) and acceleration limiter (rad/s²); `None` = the model's actuator
    /// limits.
    pub speed_limit: Option<f64>,
    pub accel_limit: Option<f64>,
    /// Torque limit (Nm); `None` = the model's.
    pub torque_limit: Option<f64>,
    /// Travel limits of the position demand (rad).
    pub position_min: f64,
    pub position_max: f64,
    /// Gain on the tracker's target velocity fed forward in track mode.
    pub feedforward_gain: f64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        // Assumed (the thesis gives no position gain): Kp = 5 1/s, a position bandwidth of
        // 0.8 Hz. The thesis's speed loops are slow (the traverse FOC of table 6.1 crosses
        // over at about 3 Hz, its realized controller has a DC gain of only 2.75 Nm/(rad/s)),
        // and in track mode the loop also closes through the tracker's 40 ms delay and a
        // 20 ms video field: about 85 ms in all on the traverse, so kp·τ ≈ 0.43, just above
        // the 1/e below which a P loop through a delay does not oscillate. The simulated track
        // loop goes unstable between 10 and 12 1/s (a gain margin of about 2 at 5); the
        // former 20 1/s made track mode diverge and position steps ring (15 % overshoot on
        // 20°, over 50 % on 1°), tests/integration/sim_modes.rs.
        Self {
            position_kp: 5.0,
            speed_limit: None,
            accel_limit: None,
            torque_limit: None,
            position_min: -std::f64::consts::PI,
            position_max: std::f64::consts::PI,
            feedforward_gain: 1.0,
        }
    }
}

/// The axis's signals after the last tick, in SI units (what the test channel carries).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct AxisSignals {
    pub speed_demand: f64,
    pub gyro_rate: f64,
    pub speed_error: f64,
    pub torque_command: f64,
    pub torque_feedback: f64,
    pub encoder_position: f64,
    pub position_demand: f64,
    pub position_error: f64,
    pub boresight_error: f64,
    pub p_term: f64,
    pub i_term: f64,
    pub d_term: f64,
    pub saturated: bool,
    pub true_rate: f64,
    pub true_angle: f64,
    pub base_rate: f64,
    pub sweep_freq_hz: f64,
    pub sweep_value: f64,
    /// The disturbance observer's estimate (Nm; 0 without one).
    pub disturbance_estimate: f64,
}

/// What the tracker tells one axis.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackInput {
    pub error: f64,
    pub target_velocity: f64,
    pub locked: bool,
}

/// One axis of the servo unit.
#[derive(Debug)]
pub struct AxisServo {
    axis: Axis,
    plant: AxisPlant,
    controller: Fopid,
    settings: LoopSettings,
    torque_limit: Saturation,
    speed_limiter: SpeedLimiter,
    position: PositionP,
    mode: Mode,
    demand: f64,
    generator: Option<(Generator, f64)>,
    sweep: Option<Excitation>,
    stabilized: bool,
    gyro_angle: f64,
    prev_encoder: f64,
    saturated_prev: bool,
    t: f64,
    signals: AxisSignals,
    /// Filters and disturbance observer between the speed controller and the saturation.
    shaping: ShapingRuntime,
}

impl AxisServo {
    /// An axis with its model, speed controller and loop settings, at rest in mode off.
    pub fn new(
        model: &AxisModel,
        controller: FopidParams,
        settings: LoopSettings,
        seed: u64,
    ) -> Result<Self> {
        let plant = AxisPlant::new(
            model,
            PlantConfig {
                dt_s: TS,
                substeps: PlantConfig::default().substeps,
                seed,
            },
        )?;
        let (torque_limit, speed_limiter, position) = limiters(model, &settings)?;
        let controller = Fopid::new(with_limits(controller, torque_limit.max()), TS)?;
        Ok(Self {
            axis: model.axis,
            plant,
            controller,
            torque_limit,
            speed_limiter,
            position,
            settings,
            mode: Mode::Off,
            demand: 0.0,
            generator: None,
            sweep: None,
            stabilized: true,
            gyro_angle: 0.0,
            prev_encoder: 0.0,
            saturated_prev: false,
            t: 0.0,
            signals: AxisSignals::default(),
            shaping: ShapingRuntime::new(&Shaping::none(), TS)?,
        })
    }

    /// Which axis.
    pub fn axis(&self) -> Axis {
        self.axis
    }

    /// The plant (for base motion, disturbances and the model).
    pub fn plant(&self) -> &AxisPlant {
        &self.plant
    }

    /// The plant, mutable (disturbance and fault injection).
    pub fn plant_mut(&mut self) -> &mut AxisPlant {
        &mut self.plant
    }

    /// The speed controller.
    pub fn controller(&self) -> &Fopid {
        &self.controller
    }

    /// The loop settings.
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    /// Replaces the loop settings (limits, position gain, travel, feed-forward); on error
    /// nothing changes.
    pub fn set_loop_settings(&mut self, settings: LoopSettings) -> Result<()> {
        let (torque_limit, mut speed_limiter, position) = limiters(self.plant.model(), &settings)?;
        let mut controller_params = self.controller.params().clone();
        controller_params.limits = Some(OutputLimits::symmetric(torque_limit.max()));
        self.controller.set_params(controller_params)?;
        speed_limiter.reset(self.signals.speed_demand);
        self.torque_limit = torque_limit;
        self.speed_limiter = speed_limiter;
        self.position = position;
        self.settings = settings;
        Ok(())
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Current demand (unit of the mode).
    pub fn demand(&self) -> f64 {
        self.demand
    }

    /// Signals after the last tick.
    pub fn signals(&self) -> &AxisSignals {
        &self.signals
    }

    /// Whether feedback is inertial (gyro, stabilized) or relative (encoder).
    pub fn stabilized(&self) -> bool {
        self.stabilized
    }

    /// Switches the mode. The controllers restart from the present state (bumpless): the
    /// speed limiter from the measured rate, the controller from rest, the demand kept only
    /// if the mode keeps its unit.
    pub fn set_mode(&mut self, mode: Mode) {
        if mode == self.mode {
            return;
        }
        self.mode = mode;
        self.controller.reset();
        self.shaping.reset();
        self.speed_limiter.reset(self.signals.gyro_rate);
        self.generator = None;
        self.demand = match mode {
            Mode::Position => self.measured_position(),
            _ => 0.0,
        };
    }

    /// Sets the demand of the current mode, checked against the axis's limits.
    pub fn set_demand(&mut self, value: f64) -> Result<()> {
        let lim = match self.mode {
            Mode::Off | Mode::Track => {
                return Err(Error::param(
                    "demand",
                    value,
                    format!(
                        "no demand in mode {} (choose torque, speed or position)",
                        self.mode.name()
                    ),
                ));
            }
            Mode::Torque => self.torque_limit.max(),
            Mode::Speed => self
                .settings
                .speed_limit
                .unwrap_or(self.plant.model().actuator.speed_limit_rad_s),
            Mode::Position => {
                let (lo, hi) = (self.settings.position_min, self.settings.position_max);
                if !(value.is_finite() && value >= lo && value <= hi) {
                    return Err(Error::param(
                        "demand",
                        value,
                        format!("a finite rad value within the travel limits [{lo}, {hi}]"),
                    ));
                }
                return {
                    self.demand = value;
                    Ok(())
                };
            }
        };
        let unit = match self.mode {
            Mode::Torque => "Nm",
            Mode::Speed => "rad/s",
            _ => "rad",
        };
        if !(value.is_finite() && value.abs() <= lim) {
            return Err(Error::param(
                "demand",
                value,
                format!(
                    "a finite {unit} value in [-{lim}, {lim}] in mode {}",
                    self.mode.name()
                ),
            ));
        }
        self.demand = value;
        Ok(())
    }

    /// Starts (or with `None` stops) a generator on top of the demand.
    pub fn set_generator(&mut self, generator: Option<Generator>) -> Result<()> {
        if let Some(g) = &generator {
            g.validate()?;
        }
        self.generator = generator.map(|g| (g, self.t));
        Ok(())
    }

    /// Replaces the loop-shaping filters and observer while running (the filters bumplessly;
    /// see `shaping::ShapingRuntime::set`). On error nothing changes.
    pub fn set_shaping(&mut self, shaping: &Shaping) -> Result<()> {
        self.shaping.set(shaping)
    }

    /// The loop shaping in force.
    pub fn shaping(&self) -> Shaping {
        self.shaping.shaping()
    }

    /// Runs uploaded realizations of s^λ and s^μ (a `SetControllerSos`), bumplessly; the
    /// gains stay those of the parameters in force.
    pub fn set_controller_sections(
        &mut self,
        integral: crate::lti::Sos,
        derivative: Option<crate::lti::Sos>,
    ) -> Result<()> {
        self.controller.set_sections(integral, derivative)
    }

    /// Replaces the filter chain by uploaded sections (a `SetChainSos`), bumplessly; the
    /// observer stays.
    pub fn set_chain_sections(&mut self, rows: &[[f64; 6]]) -> Result<()> {
        self.shaping.set_chain_sections(rows)
    }

    /// The filter chain as it runs (its sections, and whether they were uploaded).
    pub fn chain(&self) -> &crate::shaping::FilterChain {
        self.shaping.chain()
    }

    /// Replaces the speed controller's parameters while running (bumpless).
    pub fn set_controller(&mut self, params: FopidParams) -> Result<()> {
        self.controller
            .set_params(with_limits(params, self.torque_limit.max()))
    }

    /// Starts a sweep; switches to torque mode (open loop) or speed mode (closed loop).
    pub fn start_sweep(&mut self, run: SweepRun) {
        self.start_excitation(Excitation::Stepped(run));
    }

    /// Starts a multisine; switches modes as [`AxisServo::start_sweep`].
    pub fn start_multisine(&mut self, run: MultisineRun) {
        self.start_excitation(Excitation::Multisine(run));
    }

    /// Refuses an excitation whose peak `amplitude` the axis would clip at once: above the
    /// torque limit in open loop (Nm), above the speed limit in closed loop (rad/s). Its FRF
    /// would be that of a clipped sine (a sweep of 1e308 Nm gave a plausible-looking one).
    pub fn check_excitation_amplitude(&self, amplitude: f64, sweep_loop: SweepLoop) -> Result<()> {
        let (limit, unit, what) = match sweep_loop {
            SweepLoop::OpenTorque => (self.torque_limit.max(), "Nm", "torque"),
            SweepLoop::ClosedSpeed => (
                self.settings
                    .speed_limit
                    .unwrap_or(self.plant.model().actuator.speed_limit_rad_s),
                "rad/s",
                "speed",
            ),
        };
        if amplitude.is_finite() && amplitude > 0.0 && amplitude <= limit {
            return Ok(());
        }
        Err(Error::param(
            "amplitude",
            amplitude,
            format!(
                "a peak in (0, {}] {unit}, the axis's {what} limit (a larger sine is clipped \
                 there and its FRF is not the plant's)",
                crate::error::Num(limit)
            ),
        ))
    }

    /// Starts a stepped sine or a multisine (replacing whichever ran).
    pub fn start_excitation(&mut self, run: Excitation) {
        let mode = match run.sweep_loop() {
            SweepLoop::OpenTorque => Mode::Torque,
            SweepLoop::ClosedSpeed => Mode::Speed,
        };
        self.set_mode(mode);
        self.demand = 0.0;
        self.sweep = Some(run);
    }

    /// Aborts a running sweep or multisine (the axis stays in its mode with zero demand).
    pub fn abort_sweep(&mut self) -> bool {
        self.demand = 0.0;
        self.sweep.take().is_some()
    }

    /// The running excitation's progress (a multisine's periods counted as steps).
    pub fn sweep_progress(&self) -> Option<SweepProgress> {
        self.sweep.as_ref().map(|s| s.progress())
    }

    /// The running multisine's progress; `None` when none runs (also during a stepped sine).
    pub fn multisine_progress(&self) -> Option<MultisineProgress> {
        match &self.sweep {
            Some(Excitation::Multisine(r)) => Some(r.progress()),
            _ => None,
        }
    }

    /// Whether a sweep or a multisine runs.
    pub fn sweep_active(&self) -> bool {
        self.sweep.is_some()
    }

    /// Selects inertial (gyro) or relative (encoder) feedback.
    pub fn set_stabilized(&mut self, on: bool) {
        if on != self.stabilized {
            self.stabilized = on;
            if self.mode == Mode::Position {
                self.demand = self.measured_position();
            }
        }
    }

    fn measured_position(&self) -> f64 {
        if self.stabilized {
            wrap_pi(self.gyro_angle)
        } else {
            self.plant.encoder_angle_rad()
        }
    }

    /// One 1 kHz tick. `track` is the tracker's input for this axis (track mode), `estop`
    /// forces the torque command to zero. Returns `Some(progress)` on the tick a sweep or a
    /// multisine ends.
    pub fn tick(&mut self, track: TrackInput, estop: bool) -> Option<SweepProgress> {
        let gyro = self.plant.gyro_rate_rad_s();
        let encoder = self.plant.encoder_angle_rad();
        self.gyro_angle += gyro * TS;
        let encoder_rate = wrap_pi(encoder - self.prev_encoder) / TS;
        self.prev_encoder = encoder;
        let rate = if self.stabilized { gyro } else { encoder_rate };
        let position = self.measured_position();

        let offset = self
            .generator
            .map(|(g, t0)| g.value(self.t - t0))
            .unwrap_or(0.0);
        let (sweep_f, sweep_v) = self
            .sweep
            .as_mut()
            .and_then(|s| s.next_sample())
            .unwrap_or((0.0, 0.0));
        let sweep_loop = self.sweep.as_ref().map(|s| s.sweep_loop());
        let mut finished = None;
        if self.sweep.as_ref().is_some_and(|s| s.is_done()) {
            finished = self.sweep.take().map(|s| s.progress());
        }

        let mut s = AxisSignals {
            gyro_rate: gyro,
            encoder_position: encoder,
            sweep_freq_hz: sweep_f,
            sweep_value: sweep_v,
            ..AxisSignals::default()
        };
        let torque_request = match self.mode {
            Mode::Off => {
                self.controller.reset();
                self.speed_limiter.reset(rate);
                0.0
            }
            Mode::Torque => {
                let sweep = if sweep_loop == Some(SweepLoop::OpenTorque) {
                    sweep_v
                } else {
                    0.0
                };
                self.demand + offset + sweep
            }
            Mode::Speed => {
                let sweep = if sweep_loop == Some(SweepLoop::ClosedSpeed) {
                    sweep_v
                } else {
                    0.0
                };
                self.speed_loop(self.demand + offset + sweep, rate, &mut s)
            }
            Mode::Position => {
                let target = wrap_pi(self.demand + offset);
                s.position_demand = target;
                s.position_error = wrap_pi(target - position);
                let speed = self.position.update(target, position, 0.0);
                self.speed_loop(speed, rate, &mut s)
            }
            Mode::Track => {
                s.boresight_error = track.error;
                s.position_error = track.error;
                let speed = if track.locked {
                    self.position.update_error(
                        track.error,
                        self.settings.feedforward_gain * track.target_velocity,
                    )
                } else {
                    0.0
                };
                self.speed_loop(speed, rate, &mut s)
            }
        };
        let (torque, saturated) = self
            .torque_limit
            .apply(if estop { 0.0 } else { torque_request });
        let torque = if estop { 0.0 } else { torque };
        // The controller's output is already limited to the torque limit, so the torque
        // saturation proper shows as the controller's unsaturated request beyond it (the
        // clamp above alone would never report it in the speed-loop modes).
        // (Not `terms().saturated`: that includes the flag fed in, which would latch.)
        let terms = self.controller.terms();
        let controller_saturated = matches!(self.mode, Mode::Speed | Mode::Position | Mode::Track)
            && terms.output != terms.unsaturated;
        self.saturated_prev = saturated || controller_saturated;
        if matches!(self.mode, Mode::Speed | Mode::Position | Mode::Track) {
            self.shaping.applied(torque);
        }
        self.plant.step(torque);
        self.t += TS;

        s.torque_command = torque;
        s.saturated = self.saturated_prev;
        s.torque_feedback = self.plant.torque_feedback_nm();
        s.true_rate = self.plant.true_rate_rad_s();
        s.true_angle = self.plant.true_angle_rad();
        s.base_rate = self.plant.base_rate_rad_s();
        self.signals = s;
        finished
    }

    fn speed_loop(&mut self, speed_request: f64, rate: f64, s: &mut AxisSignals) -> f64 {
        let demand = self.speed_limiter.update(speed_request);
        let error = demand - rate;
        let u = self
            .controller
            .update_with_saturation(error, self.saturated_prev);
        let u = self.shaping.command(u, rate);
        s.disturbance_estimate = self.shaping.estimate();
        let terms = self.controller.terms();
        s.speed_demand = demand;
        s.speed_error = error;
        s.p_term = terms.p;
        s.i_term = terms.i;
        s.d_term = terms.d;
        u
    }
}

/// The torque saturation, speed/acceleration limiter and position loop of `settings`.
fn limiters(
    model: &AxisModel,
    settings: &LoopSettings,
) -> Result<(Saturation, SpeedLimiter, PositionP)> {
    let torque_max = settings
        .torque_limit
        .unwrap_or(model.actuator.torque_limit_nm);
    check_range(
        "torque_limit",
        torque_max,
        1e-6,
        model.actuator.torque_limit_nm,
    )?;
    let speed_max = settings
        .speed_limit
        .unwrap_or(model.actuator.speed_limit_rad_s);
    let accel_max = settings
        .accel_limit
        .unwrap_or(model.actuator.accel_limit_rad_s2);
    check_range("position_kp", settings.position_kp, 0.0, 1e3)?;
    check_range("feedforward_gain", settings.feedforward_gain, 0.0, 2.0)?;
    if settings.position_min.partial_cmp(&settings.position_max) != Some(std::cmp::Ordering::Less) {
        return Err(Error::param(
            "position_min",
            settings.position_min,
            format!("below position_max = {}", settings.position_max),
        ));
    }
    Ok((
        Saturation::symmetric(torque_max)?,
        SpeedLimiter::new(speed_max, accel_max, TS)?,
        PositionP::new(settings.position_kp, speed_max)?,
    ))
}

/// The controller's output limits are the torque limit.
fn with_limits(mut p: FopidParams, torque_max: f64) -> FopidParams {
    p.limits = Some(OutputLimits::symmetric(torque_max));
    p
}
