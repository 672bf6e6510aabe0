//! The console's state and its frame loop: `logic` drains telemetry, events and command
//! answers, and polls the background work (FRF estimation, identification, file dialogs) also
//! while the window is hidden; `ui` lays out the panels. Every command goes through
//! [`BenchApp::send`], which submits it to the link's client and tracks its answer. The models
//! in use are changed only through [`BenchApp::use_model`], which also rebuilds a connected
//! simulator on them (a reconnect: the device has no command for models).

use eframe::egui;

use super::app_command::AppCommand;
use super::backend::{
    BackendChoice, Connection, LaunchOptions, SimFactory, builtin_simulator, connect_async,
};
use super::bode_tab::BodeView;
use super::channel_panel::ChannelUi;
use super::commands::{AxisCommandUi, CommandsContext, Telemetry};
use super::controller::ControllerUi;
use super::filters_panel::{FiltersRequest, FiltersUi};
use super::ident_workspace::{IdentRequest, IdentWorkspace};
use super::job::{Job, Repaint};
use super::log::{Log, LogKind};
use super::loop_bode::LoopBode;
use super::model_in_use::{ModelInUse, ModelRequest, ModelsInUse};
use super::plots::PlotsUi;
use super::review_view::ReviewRequest;
use super::sessions_view::{LibraryRequest, SessionsView};
use super::source_view::SourceView;
use super::step_view::StepViewUi;
use super::sweep_panel::{FrfResult, SweepUi};
use super::tune_panel::{TuneContext, TuneRequest, TuneUi};
use crate::link::{
    Axis, AxisSignal, ChannelConfig, Command, Event, GlobalSignal, LinkError, Mode, ParamId, Reply,
    SignalId, StatusFlags, Ticket,
};
use crate::store::{CaptureState, StepCapture, TelemetryStore};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Longest time `logic` spends draining telemetry per frame.
const DRAIN_BUDGET: Duration = Duration::from_millis(8);
/// Most telemetry frames drained per frame (the client buffers 8192).
const DRAIN_MAX: usize = 20_000;
/// Key of the persisted settings.
const SETTINGS_KEY: &str = "gimbal-bench-console";

/// Why a command was sent: what to update when its answer arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Purpose {
    Plain,
    Params,
    Param(ParamId),
    Mode(Axis, Mode),
    Demand(Axis),
    Channel,
    Sweep(Axis),
    EStop(bool),
    Stabilization(bool),
    /// `SetShaping` from the Filters tab: the ACK carries the applied shaping.
    Shaping(Axis),
    /// `GetShaping` on connecting: fills the Filters tab's editor.
    ShapingRead(Axis),
}

struct Pending {
    ticket: Ticket,
    what: String,
    purpose: Purpose,
}

/// Connection state.
pub enum Link {
    Disconnected,
    Connecting(Job<Result<Connection, String>>, BackendChoice),
    Connected(Connection),
}

/// Which tab the central area shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CentralTab {
    Plots,
    Steps,
    Bode,
    Filters,
    /// The sessions library.
    Sessions,
    /// A whole recorded session ([`super::review_view`]).
    Review,
}

/// Which tab the side panel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SideTab {
    Commands,
    Controller,
    Sweep,
    Channel,
    Tune,
}

/// Settings kept between runs (eframe storage).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    pub backend: BackendChoice,
    pub side_tab: SideTab,
    pub central_tab: CentralTab,
    pub axis: usize,
    pub plots: super::plots::PlotSettings,
    pub channel_signals: Vec<u8>,
    pub channel_divider: u16,
    /// What the Bode tab shows.
    #[serde(default)]
    pub bode_view: BodeView,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            backend: BackendChoice::Simulator,
            side_tab: SideTab::Commands,
            central_tab: CentralTab::Plots,
            axis: 0,
            plots: Default::default(),
            channel_signals: default_channel().iter().map(|s| s.0).collect(),
            channel_divider: 1,
            bode_view: BodeView::default(),
        }
    }
}

/// The test channel the console asks for on connecting: what the standard plots need.
pub fn default_channel() -> Vec<SignalId> {
    let mut v = Vec::new();
    for axis in Axis::ALL {
        for k in [
            AxisSignal::SpeedDemand,
            AxisSignal::GyroRate,
            AxisSignal::SpeedError,
            AxisSignal::TorqueCommand,
            AxisSignal::TorqueFeedback,
            AxisSignal::EncoderPosition,
            AxisSignal::PositionDemand,
            // One byte that lets the Commands panel show the device's mode at once.
            AxisSignal::Mode,
        ] {
            v.push(SignalId::axis(axis, k));
        }
    }
    v.push(SignalId::global(GlobalSignal::SweepFrequency));
    v
}

/// The live console.
pub struct BenchApp {
    pub settings: Settings,
    pub link: Link,
    simulator: Option<SimFactory>,
    ephemeral: bool,
    pub store: TelemetryStore,
    pub log: Log,
    pending: Vec<Pending>,
    pub status: StatusFlags,
    pub estop_engaged: bool,
    pub stabilization: bool,
    pub lost: bool,
    pub commands: [AxisCommandUi; 2],
    pub controller: [ControllerUi; 2],
    /// The Filters tab of each axis.
    pub filters: [FiltersUi; 2],
    pub sweep: [SweepUi; 2],
    pub channel: ChannelUi,
    pub plots: PlotsUi,
    pub steps: StepViewUi,
    pub capture: Option<StepCapture>,
    frf_job: Option<Job<Result<FrfResult, String>>>,
    /// Where background jobs ask for a frame (the window's context, attached each frame).
    repaint: Repaint,
    /// The model in use of each axis: the one place the loop check, the Bode views, the
    /// identification's base and the simulator take their model from.
    pub models: ModelsInUse,
    /// The identification workspace (the Bode tab).
    pub ident: IdentWorkspace,
    /// The speed loop's Bode plot of each axis (cached figures).
    pub loop_bode: [LoopBode; 2],
    /// The Tune tab of each axis: its fields, the run in flight and the results.
    pub tune: [TuneUi; 2],
    /// Parameters as the device reported them on connecting, and as it holds them now
    /// (acknowledged), by id: what changed since connecting.
    params_at_connect: BTreeMap<u16, f64>,
    params_now: BTreeMap<u16, f64>,
    /// Parameters to send to a simulator rebuilt on new models, once it reports its own.
    restore: Option<Vec<(ParamId, f64)>>,
    /// The names of the models (traverse, elevation) the last connect built a simulator on:
    /// what a simulated connection runs.
    pub sim_names: [String; 2],
    /// Serial ports found at the last refresh.
    pub ports: Vec<String>,
    pub port_text: String,
    pub baud: u32,
    pub session_text: String,
    /// Where in the session a replay starts, seconds.
    pub session_from_s: f64,
    /// Replay speed, times the recorded pace.
    pub session_speed: f64,
    /// Telemetry frames stored since connecting.
    pub frames: u64,
    /// Frame time of the last `logic` pass (for the drain statistics).
    pub last_drain: usize,
    /// The recording in progress (raw bytes of the link, through `session::Recorder`).
    pub recorder: Option<crate::session::Recorder>,
    /// Name of the next session folder under `sessions/`.
    pub record_name: String,
    /// The sessions library (the Sessions tab); its home is where recordings go.
    pub sessions: SessionsView,
    /// The two sessions the library last asked to compare (opened in the review workspace).
    pub compare_request: Option<(std::path::PathBuf, std::path::PathBuf)>,
    /// The review workspace: a whole recorded session at once.
    pub review: super::review_view::ReviewUi,
    /// The shaping last submitted per axis (what a device that runs sections acknowledges).
    shaping_sent: [Option<crate::shaping::Shaping>; 2],
    /// Axes whose controller parameters changed on a device that runs uploaded sections: its
    /// realization is uploaded once their parameter commands are answered.
    sos_due: [bool; 2],
}

impl BenchApp {
    /// A console; connects at once when `options.autoconnect`.
    pub fn new(options: LaunchOptions, storage: Option<&dyn eframe::Storage>) -> Self {
        let settings: Settings = if options.ephemeral {
            Settings::default()
        } else {
            storage
                .and_then(|s| eframe::get_value(s, SETTINGS_KEY))
                .unwrap_or_default()
        };
        let mut app = BenchApp {
            channel: ChannelUi::new(&settings.channel_signals, settings.channel_divider),
            plots: PlotsUi::new(settings.plots.clone()),
            settings,
            link: Link::Disconnected,
            simulator: options.simulator.clone().or_else(builtin_simulator),
            ephemeral: options.ephemeral,
            store: TelemetryStore::default(),
            log: Log::default(),
            pending: Vec::new(),
            status: StatusFlags::default(),
            estop_engaged: false,
            stabilization: false,
            lost: false,
            commands: [
                AxisCommandUi::new(Axis::Traverse),
                AxisCommandUi::new(Axis::Elevation),
            ],
            controller: [
                ControllerUi::new(Axis::Traverse),
                ControllerUi::new(Axis::Elevation),
            ],
            filters: [
                FiltersUi::new(Axis::Traverse),
                FiltersUi::new(Axis::Elevation),
            ],
            sweep: [SweepUi::new(Axis::Traverse), SweepUi::new(Axis::Elevation)],
            steps: StepViewUi::default(),
            capture: None,
            frf_job: None,
            repaint: Repaint::default(),
            models: ModelsInUse::default(),
            ident: IdentWorkspace::default(),
            loop_bode: Default::default(),
            tune: [TuneUi::new(Axis::Traverse), TuneUi::new(Axis::Elevation)],
            params_at_connect: BTreeMap::new(),
            params_now: BTreeMap::new(),
            restore: None,
            sim_names: Default::default(),
            ports: Vec::new(),
            port_text: String::new(),
            baud: crate::link::DEFAULT_BAUD,
            session_text: String::new(),
            session_from_s: 0.0,
            session_speed: 1.0,
            recorder: None,
            record_name: String::new(),
            sessions: SessionsView::new(std::path::PathBuf::from("sessions")),
            compare_request: None,
            review: Default::default(),
            shaping_sent: [None, None],
            sos_due: [false; 2],
            frames: 0,
            last_drain: 0,
        };
        // One repaint handle for every job the console starts, attached to the window's
        // context each frame.
        let repaint = app.repaint.clone();
        app.ident.repaint = repaint.clone();
        app.sessions.repaint = repaint.clone();
        app.review.repaint = repaint.clone();
        for t in &mut app.tune {
            t.repaint = repaint.clone();
        }
        if let Some(b) = options.backend {
            app.settings.backend = b;
        }
        match &app.settings.backend {
            BackendChoice::Serial { port, baud } => {
                app.port_text = port.clone();
                app.baud = *baud;
            }
            BackendChoice::Session {
                path,
                from_s,
                speed,
            } => {
                app.session_text = path.display().to_string();
                app.session_from_s = *from_s;
                app.session_speed = *speed;
            }
            BackendChoice::Simulator => {}
        }
        if options.autoconnect {
            app.connect();
        }
        app
    }

    /// The console with `dir` as its sessions folder (recordings and the library; default
    /// `sessions/`).
    pub fn with_sessions_dir(mut self, dir: impl Into<std::path::PathBuf>) -> Self {
        self.sessions.set_home(dir.into());
        self
    }

    /// Why commands cannot be sent now, when the source is read-only (a replay): what the
    /// panels show beside their disabled controls.
    pub fn read_only(&self) -> Option<&'static str> {
        match &self.link {
            Link::Connected(c) if c.client.is_passive() => {
                Some("a replay is read-only: nothing is sent to a device")
            }
            _ => None,
        }
    }

    /// The connection, when connected.
    pub fn connection(&self) -> Option<&Connection> {
        match &self.link {
            Link::Connected(c) => Some(c),
            _ => None,
        }
    }

    /// True when a device is connected and answering.
    pub fn is_connected(&self) -> bool {
        self.connection().is_some() && !self.lost
    }

    /// Starts connecting to the chosen backend (in the background).
    pub fn connect(&mut self) {
        self.disconnect();
        let choice = self.settings.backend.clone();
        self.log.push(
            LogKind::Info,
            format!("connecting to {}", choice.describe()),
        );
        self.sim_names = self.models.names();
        self.link = Link::Connecting(
            connect_async(
                choice.clone(),
                self.simulator.clone(),
                self.models.models(),
                &self.repaint,
            ),
            choice,
        );
    }

    /// Closes the connection (keeps the data).
    pub fn disconnect(&mut self) {
        self.stop_recording();
        if let Link::Connected(c) = std::mem::replace(&mut self.link, Link::Disconnected) {
            c.close();
            self.log.push(LogKind::Info, "disconnected");
        }
        self.pending.clear();
        self.lost = false;
    }

    /// Submits a command to the device and tracks its answer; refused when not connected.
    pub fn send(&mut self, cmd: Command, purpose: Purpose) -> bool {
        let what = describe(&cmd);
        let Link::Connected(c) = &self.link else {
            self.log
                .push(LogKind::Error, format!("not connected: {what} not sent"));
            return false;
        };
        if c.client.is_passive() {
            self.log.push(
                LogKind::Info,
                format!("replay is read-only: {what} not sent"),
            );
            return false;
        }
        let ticket = c.client.submit(cmd);
        self.log.push(LogKind::Sent, what.clone());
        self.pending.push(Pending {
            ticket,
            what,
            purpose,
        });
        true
    }

    /// On a device that runs uploaded sections (capability bit 9), uploads an axis's
    /// realization once every controller parameter sent to it is answered: the device then
    /// runs exactly what its parameters say, realized here as the loop check realizes it.
    fn upload_sections(&mut self) {
        let Link::Connected(c) = &self.link else {
            return;
        };
        if c.client.is_passive() || c.client.sos_supported().is_err() {
            self.sos_due = [false; 2];
            return;
        }
        for axis in Axis::ALL {
            let i = axis as usize;
            let waiting = self
                .pending
                .iter()
                .any(|p| matches!(p.purpose, Purpose::Param(id) if id.axis_of() == Some(axis)));
            if !self.sos_due[i] || waiting {
                continue;
            }
            self.sos_due[i] = false;
            let held = |id: ParamId| self.params_now.get(&id.0).copied();
            let cmd = crate::link::controller::controller_from_params(axis, held)
                .map_err(|e| e.to_string())
                .and_then(|p| {
                    crate::link::Client::controller_sos_command(axis, &p).map_err(|e| e.to_string())
                });
            match cmd {
                Ok(cmd) => {
                    self.send(cmd, Purpose::Plain);
                }
                Err(e) => self.log.push(
                    LogKind::Error,
                    format!("{axis}: the controller's sections were not uploaded: {e}"),
                ),
            }
        }
    }

    /// Engages the emergency stop: sets every torque to zero on the device.
    pub fn estop(&mut self) {
        self.send(Command::EStop { engage: true }, Purpose::EStop(true));
    }

    /// Per-frame work that must run even while the window is hidden.
    pub fn tick(&mut self) {
        self.poll_connecting();
        self.drain_telemetry();
        self.drain_events();
        self.poll_pending();
        self.upload_sections();
        self.poll_capture();
        self.poll_frf();
        self.ident.poll(&mut self.log);
        self.review.poll(&mut self.log);
        self.ident_requests();
        for t in &mut self.tune {
            t.poll(&mut self.log);
        }
        self.sessions.poll();
        self.library_requests();
        match self.models.poll_dialog() {
            Some((axis, Ok(Some(p)))) => self.load_model_file(axis, &p),
            Some((_, Err(e))) => self.log.push(LogKind::Error, format!("model dialog: {e}")),
            _ => {}
        }
        if let Link::Connected(c) = &self.link {
            let alive = c.client.is_connected();
            if !alive && !self.lost && c.replay().is_some() {
                self.log.push(
                    LogKind::Info,
                    "end of the recording: the replay has finished (connect again to replay it anew)",
                );
            } else if !alive && !self.lost {
                self.log.push(
                    LogKind::Error,
                    "device lost: no data from the device (link shows disconnected)",
                );
            } else if alive && self.lost {
                self.log.push(LogKind::Info, "device answering again");
            }
            self.lost = !alive;
        }
        // A recorder stops by itself when the device goes away: close it cleanly and say so.
        if self.recorder.as_ref().is_some_and(|r| !r.is_running()) {
            self.stop_recording();
        }
    }

    /// Starts recording the link into `sessions/<record_name>` (a new folder; an existing one
    /// is refused, never overwritten). Reconnecting and recording again starts a new session.
    pub fn start_recording(&mut self) {
        if self.recorder.is_some() {
            return;
        }
        let Link::Connected(c) = &self.link else {
            self.log
                .push(LogKind::Error, "not connected: nothing to record");
            return;
        };
        if c.replay().is_some() {
            self.log.push(
                LogKind::Info,
                "a replay is a recording already: nothing recorded",
            );
            return;
        }
        let name = self.record_name.trim().to_string();
        if name.is_empty() || name.contains('/') || name.contains("..") {
            self.log.push(
                LogKind::Error,
                format!(
                    "invalid session name \"{name}\": allowed a plain folder name, e.g. bench-1"
                ),
            );
            return;
        }
        let dir = self.sessions.home().join(&name);
        let options = crate::session::RecorderOptions {
            dir: dir.clone(),
            channel: None,
            duration: None,
        };
        match crate::session::Recorder::start(&c.client, options) {
            Ok(r) => {
                self.log
                    .push(LogKind::Info, format!("recording to {}", dir.display()));
                self.recorder = Some(r);
            }
            Err(e) => self
                .log
                .push(LogKind::Error, format!("cannot record: {e:#}")),
        }
    }

    /// Stops the recording (if any) and closes its session cleanly.
    pub fn stop_recording(&mut self) {
        let Some(r) = self.recorder.take() else {
            return;
        };
        let dir = r.dir().to_path_buf();
        match r.stop() {
            Ok(m) => {
                let s = m.summary.as_ref();
                self.log.push(
                    LogKind::Info,
                    format!(
                        "recording closed: {} ({} frames, {} lost, {} CRC errors)",
                        dir.display(),
                        s.map_or(0, |s| s.frames),
                        s.map_or(0, |s| s.lost),
                        s.map_or(0, |s| s.crc_errors)
                    ),
                );
            }
            Err(e) => self.log.push(
                LogKind::Error,
                format!("closing recording {}: {e:#}", dir.display()),
            ),
        }
        self.record_name.clear();
        // The library shows the new session.
        self.sessions.refresh_if_shown();
    }

    /// Carries out what the sessions library asked for.
    fn library_requests(&mut self) {
        for r in std::mem::take(&mut self.sessions.requests) {
            match r {
                LibraryRequest::Open(dir) => self.open_review(dir),
                LibraryRequest::Replay(dir) => {
                    // The session through a passive client, from its start at the recorded
                    // pace, in the live views.
                    self.log.push(
                        LogKind::Info,
                        format!("opening session {} (replay)", dir.display()),
                    );
                    self.session_text = dir.display().to_string();
                    self.session_from_s = 0.0;
                    self.session_speed = 1.0;
                    self.settings.backend = BackendChoice::Session {
                        path: dir,
                        from_s: 0.0,
                        speed: 1.0,
                    };
                    self.settings.central_tab = CentralTab::Plots;
                    self.connect();
                }
                LibraryRequest::Compare(a, b) => {
                    self.compare_request = Some((a.clone(), b.clone()));
                    self.compare_review(a, b);
                }
            }
        }
    }

    fn poll_connecting(&mut self) {
        let Link::Connecting(job, choice) = &mut self.link else {
            return;
        };
        let Some(result) = job.poll() else { return };
        let choice = choice.clone();
        match result.and_then(|r| r) {
            Ok(c) => {
                self.log.push(
                    LogKind::Info,
                    format!(
                        "connected to {} ({}): {:?} firmware \"{}\", protocol {}",
                        choice.describe(),
                        c.description,
                        c.hello.kind,
                        c.hello.firmware,
                        c.hello.protocol_version
                    ),
                );
                // A replay cannot be asked: its parameters come from the session's log.
                let replayed = c.replay().map(|r| (r.parameters.clone(), r.from_s));
                self.link = Link::Connected(c);
                self.params_at_connect.clear();
                self.params_now.clear();
                self.store.clear();
                self.frames = 0;
                self.estop_engaged = false;
                match replayed {
                    Some((params, from_s)) => {
                        self.log.push(
                            LogKind::Info,
                            format!(
                                "replay (read-only): {} parameters as in force {from_s} s into \
                                 the recording; the test channel as recorded",
                                params.len()
                            ),
                        );
                        self.params_known(&params);
                    }
                    None => {
                        self.send(Command::GetAllParams, Purpose::Params);
                        self.send_channel_config();
                        self.read_shaping();
                    }
                }
            }
            Err(e) => {
                self.log.push(
                    LogKind::Error,
                    format!("cannot connect to {}: {e}", choice.describe()),
                );
                if self.restore.take().is_some() {
                    self.log.push(
                        LogKind::Error,
                        "the parameters of the previous simulated gimbal were not restored",
                    );
                }
                self.link = Link::Disconnected;
            }
        }
    }

    /// Reads both axes' loop shaping into the Filters tab, when the device has it (a device
    /// without says so in the tab's Apply line instead).
    fn read_shaping(&mut self) {
        for f in &mut self.filters {
            f.loaded = false;
            f.acked = None;
            f.nack = None;
        }
        let supported = self
            .connection()
            .is_some_and(|c| c.client.shaping_supported().is_ok());
        if supported {
            for axis in Axis::ALL {
                self.send(Command::GetShaping { axis }, Purpose::ShapingRead(axis));
            }
        }
    }

    /// Sends `shaping` to `axis` through the client API (`Client::submit_shaping`, which
    /// checks it and the device's support first) and tracks the ACK, as [`BenchApp::send`]
    /// does for other commands.
    pub fn apply_shaping(&mut self, axis: Axis, shaping: &crate::shaping::Shaping) -> bool {
        let what = describe(&Command::SetShaping {
            axis,
            shaping: match crate::link::WireShaping::from_shaping(shaping) {
                Some(w) => w,
                None => {
                    self.filters[axis as usize].nack =
                        Some(format!("at most {} filters", crate::shaping::MAX_FILTERS));
                    return false;
                }
            },
        });
        let Link::Connected(c) = &self.link else {
            self.log
                .push(LogKind::Error, format!("not connected: {what} not sent"));
            return false;
        };
        if c.client.is_passive() {
            self.log.push(
                LogKind::Info,
                format!("replay is read-only: {what} not sent"),
            );
            return false;
        }
        match c.client.submit_shaping(axis, shaping) {
            Ok(ticket) => {
                self.shaping_sent[axis as usize] = Some(shaping.clone());
                self.log.push(LogKind::Sent, what.clone());
                self.filters[axis as usize].nack = None;
                self.pending.push(Pending {
                    ticket,
                    what,
                    purpose: Purpose::Shaping(axis),
                });
                true
            }
            Err(e) => {
                self.log.push(LogKind::Error, format!("{what}: {e}"));
                self.filters[axis as usize].nack = Some(e.to_string());
                false
            }
        }
    }

    /// Sends the test channel selection if it fits the line budget.
    pub fn send_channel_config(&mut self) {
        match self.channel.config(self.baud_now()) {
            Ok(cfg) => {
                self.send(Command::ConfigureChannel(cfg), Purpose::Channel);
            }
            Err(e) => self
                .log
                .push(LogKind::Error, format!("test channel not sent: {e}")),
        }
    }

    /// The line rate of the connection (or the chosen one).
    pub fn baud_now(&self) -> u32 {
        self.connection().map_or(self.baud, |c| c.baud)
    }

    fn drain_telemetry(&mut self) {
        let Link::Connected(c) = &self.link else {
            return;
        };
        let rx = c.client.telemetry();
        let start = Instant::now();
        let mut n = 0;
        while n < DRAIN_MAX && start.elapsed() < DRAIN_BUDGET {
            let Ok(s) = rx.try_recv() else { break };
            n += 1;
            let t = s.time_us as f64 * 1e-6;
            let cfg: ChannelConfig = s.config;
            let ok = self
                .store
                .push_frame(
                    t,
                    cfg.signals()
                        .iter()
                        .zip(s.values())
                        .map(|(id, v)| (id.0, *v)),
                )
                .is_ok();
            if ok {
                self.frames += 1;
            }
            self.status = s.status;
            for (i, sw) in self.sweep.iter_mut().enumerate() {
                let axis = Axis::ALL[i];
                // Sample 0 as `excitation::SampleZero` defines it, from the start's sending on.
                if sw.running
                    && sw.record_start_s.is_none()
                    && crate::excitation::SampleZero::shows_running(axis, s.status)
                {
                    sw.record_start_s = Some(t);
                }
            }
        }
        self.last_drain = n;
        self.estop_engaged = self.status.has(StatusFlags::ESTOP) || (self.estop_engaged && n == 0);
        self.stabilization = self.status.has(StatusFlags::STABILIZATION);
    }

    fn drain_events(&mut self) {
        let Link::Connected(c) = &self.link else {
            return;
        };
        let events: Vec<Event> = c.client.events().try_iter().collect();
        for e in events {
            match e {
                Event::SweepProgress {
                    axis,
                    index,
                    total,
                    frequency_hz,
                } => {
                    let sw = &mut self.sweep[axis as usize];
                    sw.progress = Some((index, total, frequency_hz));
                    sw.running = true;
                }
                Event::MultisineProgress {
                    axis,
                    period,
                    total,
                    transient,
                } => {
                    self.log.push(
                        LogKind::Info,
                        format!("multisine on {axis}: period {} of {total}", period + 1),
                    );
                    let sw = &mut self.sweep[axis as usize];
                    sw.multisine_progress = Some((period, total, transient));
                    sw.running = true;
                }
                Event::SweepDone { axis, completed } => {
                    self.log.push(
                        if completed {
                            LogKind::Info
                        } else {
                            LogKind::Nack
                        },
                        format!(
                            "{} on {axis} {}",
                            if matches!(
                                self.sweep[axis as usize].started,
                                Some(super::sweep_panel::PanelPlan::Multisine(_))
                            ) {
                                "multisine"
                            } else {
                                "sweep"
                            },
                            if completed { "completed" } else { "aborted" }
                        ),
                    );
                    let sw = &mut self.sweep[axis as usize];
                    sw.running = false;
                    if completed {
                        match sw.start_frf(&self.store, &self.repaint) {
                            Ok(job) => self.frf_job = Some(job),
                            Err(e) => self
                                .log
                                .push(LogKind::Error, format!("FRF of the {axis} sweep: {e}")),
                        }
                    }
                    sw.record_start_s = None;
                }
                Event::Watchdog { tripped } => self.log.push(
                    if tripped {
                        LogKind::Error
                    } else {
                        LogKind::Info
                    },
                    if tripped {
                        "device watchdog tripped: host silent, torques set to zero".to_string()
                    } else {
                        "device watchdog cleared".to_string()
                    },
                ),
                Event::EStop { engaged } => {
                    self.estop_engaged = engaged;
                    self.log.push(
                        if engaged {
                            LogKind::Error
                        } else {
                            LogKind::Info
                        },
                        format!(
                            "E-STOP {}",
                            if engaged {
                                "engaged on the device"
                            } else {
                                "released"
                            }
                        ),
                    );
                }
                Event::ChannelConfig { config_id, config } => {
                    self.channel.applied = Some((config_id, config));
                }
            }
        }
    }

    fn poll_pending(&mut self) {
        let mut done = Vec::new();
        self.pending.retain(|p| match p.ticket.try_get() {
            Some(r) => {
                done.push((p.what.clone(), p.purpose, r));
                false
            }
            None => true,
        });
        for (what, purpose, r) in done {
            match r {
                Ok(reply) => {
                    // A start's value is the excitation's duration, not an applied setting.
                    let text = match (purpose, &reply) {
                        (Purpose::Sweep(_), Reply::Value(d)) => format!(" → runs {d:.1} s"),
                        _ => reply_text(&reply),
                    };
                    self.log.push(LogKind::Ack, format!("{what}{text}"));
                    self.on_ack(purpose, reply);
                }
                Err(e) => {
                    let kind = if matches!(e, LinkError::Nack { .. }) {
                        LogKind::Nack
                    } else {
                        LogKind::Error
                    };
                    self.log.push(kind, format!("{what}: {e}"));
                    self.on_refused(purpose, &e);
                }
            }
        }
    }

    fn on_ack(&mut self, purpose: Purpose, reply: Reply) {
        match (purpose, reply) {
            (Purpose::Params, Reply::Params(list)) => self.params_known(&list),
            (Purpose::Param(_), Reply::Param(id, v)) => {
                self.params_now.insert(id.0, v);
                if let Some(axis) = id.axis_of() {
                    self.sos_due[axis as usize] |= is_controller_param(id);
                    self.controller[axis as usize].acknowledged(id, v, false);
                    self.commands[axis as usize].param_known(id, v);
                }
            }
            (Purpose::Mode(axis, mode), _) => self.commands[axis as usize].acked_mode = Some(mode),
            (Purpose::Demand(axis), Reply::Value(v)) => {
                self.commands[axis as usize].acked_demand = Some(v)
            }
            (Purpose::Channel, Reply::Config { config_id, config }) => {
                self.channel.applied = Some((config_id, config));
            }
            (Purpose::Sweep(axis), _) => {
                let sw = &mut self.sweep[axis as usize];
                sw.running = true;
            }
            (Purpose::Shaping(_), Reply::Shaping { axis, shaping }) => {
                self.filters[axis as usize].acknowledged(shaping);
            }
            // A device that runs the chain as sections acknowledged the chain sent.
            (Purpose::Shaping(axis), Reply::Sos { .. }) => {
                if let Some(s) = self.shaping_sent[axis as usize].take() {
                    self.filters[axis as usize].acknowledged(s);
                }
            }
            (Purpose::ShapingRead(_), Reply::Shaping { axis, shaping }) => {
                let f = &mut self.filters[axis as usize];
                // The editor starts from what the device runs (once per connection).
                if !f.loaded {
                    f.show_shaping(&shaping);
                    f.loaded = true;
                }
                f.acked = Some(shaping);
            }
            (Purpose::EStop(on), _) => self.estop_engaged = on,
            (Purpose::Stabilization(on), _) => self.stabilization = on,
            _ => {}
        }
    }

    /// The device's whole parameter set (or a replay's): fills every panel. A simulator just
    /// rebuilt on new models is then sent the parameters changed on its predecessor.
    fn params_known(&mut self, list: &[(crate::link::ParamId, f64)]) {
        let first = self.params_at_connect.is_empty();
        for &(id, v) in list {
            if first {
                self.params_at_connect.insert(id.0, v);
            }
            self.params_now.insert(id.0, v);
            if let Some(axis) = id.axis_of() {
                self.controller[axis as usize].acknowledged(id, v, true);
                self.commands[axis as usize].param_known(id, v);
            }
        }
        let Some(restore) = self.restore.take() else {
            return;
        };
        let differ: Vec<(ParamId, f64)> = restore
            .into_iter()
            .filter(|(id, v)| self.params_now.get(&id.0) != Some(v))
            .collect();
        if differ.is_empty() {
            return;
        }
        self.log.push(
            LogKind::Info,
            format!(
                "restoring on the rebuilt simulator {} changed on the previous one",
                parameters(differ.len())
            ),
        );
        for (id, v) in differ {
            if let Some(axis) = id.axis_of()
                && let Some(f) = self.controller[axis as usize].fields.get_mut(&id.0)
            {
                f.text = super::controller::value_text(v);
            }
            self.send(Command::SetParam { id, value: v }, Purpose::Param(id));
        }
    }

    /// Parameters the device holds at values other than those it reported on connecting.
    fn changed_params(&self) -> Vec<(ParamId, f64)> {
        self.params_now
            .iter()
            .filter(|(id, v)| self.params_at_connect.get(id) != Some(v))
            .map(|(&id, &v)| (ParamId(id), v))
            .collect()
    }

    /// Makes `m` the model in use of its axis: the loop check, the Bode views and the next
    /// identification take it from now on. A connected simulator is rebuilt on it (the
    /// protocol has no command to change a device's model, so the simulator is reconnected:
    /// telemetry restarts, mode Off, and the parameters changed on the old one are sent to the
    /// new one through the link); a hardware device or a replay is not changed by a model.
    pub fn use_model(&mut self, m: ModelInUse) {
        let axis = m.axis();
        let name = m.name.clone();
        self.models.set(m);
        let on_sim = matches!(&self.link, Link::Connected(c) if c.is_simulated());
        let sim_chosen = self.settings.backend == BackendChoice::Simulator;
        if on_sim {
            let changed = self.changed_params();
            let [t, e] = self.models.names();
            self.log.push(
                LogKind::Info,
                format!(
                    "model in use for the {axis} axis: {name}; reconnecting the simulator with it \
                     (traverse: {t}, elevation: {e}): the simulated gimbal is rebuilt, its \
                     telemetry restarts in mode Off{}",
                    if changed.is_empty() {
                        String::new()
                    } else {
                        format!(
                            ", and {} changed on it sent again",
                            parameters(changed.len())
                        )
                    }
                ),
            );
            self.connect();
            self.restore = Some(changed);
        } else if matches!(self.link, Link::Connecting(..)) && sim_chosen {
            self.log.push(
                LogKind::Info,
                format!("model in use for the {axis} axis: {name}; connecting the simulator again with it"),
            );
            self.connect();
        } else if matches!(self.link, Link::Disconnected) && sim_chosen {
            self.log.push(
                LogKind::Info,
                format!("model in use for the {axis} axis: {name}; the simulator is built on it at the next connect"),
            );
        } else {
            self.log.push(
                LogKind::Info,
                format!(
                    "model in use for the {axis} axis: {name}; used for the closed-loop check and \
                     the plots only (a hardware device or a replay is not changed by a model)"
                ),
            );
        }
    }

    /// Loads a model file as the model in use of `axis` (what the Load model… dialog returns).
    pub fn load_model_file(&mut self, axis: Axis, path: &std::path::Path) {
        match ModelInUse::from_file(axis, path) {
            Ok(m) => self.use_model(m),
            Err(e) => self
                .log
                .push(LogKind::Error, format!("model not loaded: {e}")),
        }
    }

    /// What a "Model in use" row asked for.
    pub fn model_request(&mut self, r: ModelRequest) {
        match r {
            ModelRequest::Load(axis) => self.models.open_dialog(axis, &self.repaint),
            ModelRequest::UseShipped(axis) => self.use_model(ModelInUse::shipped(axis)),
        }
    }

    /// Carries out what the identification workspace asked for (after `logic`'s polls and
    /// after each `ui` pass, so a click takes effect in its own frame).
    fn ident_requests(&mut self) {
        for r in std::mem::take(&mut self.ident.requests) {
            self.ident_request(r);
        }
    }

    fn ident_request(&mut self, r: IdentRequest) {
        match r {
            IdentRequest::UseModel(m) => self.use_model(*m),
            IdentRequest::Model(r) => self.model_request(r),
            IdentRequest::Renamed {
                axis,
                revision,
                name,
            } => {
                let old_name = self.models.get(axis).name.clone();
                if self.models.rename(axis, revision, &name) {
                    if self.sim_names[axis as usize] == old_name {
                        self.sim_names[axis as usize] = name.clone();
                    }
                    self.log.push(
                        LogKind::Info,
                        format!("the model in use for the {axis} axis is now called {name}"),
                    );
                }
            }
        }
    }

    fn on_refused(&mut self, purpose: Purpose, e: &LinkError) {
        let reason = match e {
            LinkError::Nack { reason, .. } => reason.clone(),
            other => other.to_string(),
        };
        match purpose {
            Purpose::Param(id) => {
                if let Some(axis) = id.axis_of() {
                    self.controller[axis as usize].refused(id, reason);
                }
            }
            Purpose::Sweep(axis) => {
                let sw = &mut self.sweep[axis as usize];
                sw.running = false;
                sw.error = Some(reason);
            }
            Purpose::Demand(axis) | Purpose::Mode(axis, _) => {
                self.commands[axis as usize].error = Some(reason)
            }
            Purpose::Channel => self.channel.error = Some(reason),
            Purpose::Shaping(axis) | Purpose::ShapingRead(axis) => {
                self.filters[axis as usize].nack = Some(reason)
            }
            _ => {}
        }
    }

    /// Arms a step-response capture after a speed step was sent.
    pub fn arm_capture(&mut self, spec: crate::store::StepCaptureSpec) {
        self.capture = Some(StepCapture::arm(spec, &self.store));
    }

    fn poll_capture(&mut self) {
        let Some(cap) = &mut self.capture else { return };
        match cap.poll(&self.store).clone() {
            CaptureState::Done(rec) => {
                self.log.push(
                    LogKind::Info,
                    format!("step response captured: {}", rec.label),
                );
                self.steps.captures.push(*rec);
                self.capture = None;
            }
            CaptureState::Failed(why) => {
                self.log
                    .push(LogKind::Error, format!("step capture: {why}"));
                self.capture = None;
            }
            _ => {}
        }
    }

    fn poll_frf(&mut self) {
        let Some(job) = &mut self.frf_job else { return };
        let Some(r) = job.poll() else { return };
        self.frf_job = None;
        match r.and_then(|r| r) {
            Ok(f) => {
                self.log.push(
                    LogKind::Info,
                    format!(
                        "FRF of the {} {}: {} frequencies",
                        f.axis,
                        f.excitation,
                        f.points.len()
                    ),
                );
                let at =
                    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
                let origin = format!("the {} {} at {} UTC", f.axis, f.excitation, &at[11..19]);
                self.ident.set_frf(f.axis, f.points, origin);
                self.settings.central_tab = CentralTab::Bode;
                self.settings.bode_view = BodeView::Identification;
            }
            Err(e) => self.log.push(LogKind::Error, format!("FRF: {e}")),
        }
    }

    /// Where background jobs ask for a frame: attach it to the window before the first frame
    /// (the app attaches it on every frame too).
    pub fn repaint(&self) -> &Repaint {
        &self.repaint
    }

    /// Commands still waiting for their answer.
    pub fn pending_count(&self) -> usize {
        self.pending.len()
    }

    /// The telemetry received since connecting.
    pub fn store(&self) -> &TelemetryStore {
        &self.store
    }

    /// The settings (tabs, selected axis), to change.
    pub fn settings_mut(&mut self) -> &mut Settings {
        &mut self.settings
    }

    /// The Filters tab of `axis`, to edit as its fields do.
    pub fn filters_mut(&mut self, axis: Axis) -> &mut FiltersUi {
        &mut self.filters[axis as usize]
    }

    /// True while a tuning of `axis` runs.
    pub fn tune_running(&self, axis: Axis) -> bool {
        self.tune[axis as usize].is_running()
    }

    /// What the Tune tab's Run does for `axis`; false when the tab's fields refused it.
    pub fn start_tuning(&mut self, axis: Axis) -> bool {
        let i = axis as usize;
        self.tune[i].start(self.models.get(axis), &self.controller[i], &mut self.log);
        self.tune[i].is_running()
    }

    /// One whole frame without eframe: [`tick`](Self::tick) then the window's contents into
    /// `ui` (what eframe's `logic` + `ui` do; used by the egui_kittest tests).
    pub fn frame(&mut self, ui: &mut egui::Ui) {
        self.repaint.attach(ui.ctx());
        self.tick();
        self.ui_impl(ui);
    }

    /// Opens `dir` in the review workspace (loads it in the background; the tab shows it).
    pub fn open_review(&mut self, dir: std::path::PathBuf) {
        self.log.push(
            LogKind::Info,
            format!("opening {} for review", dir.display()),
        );
        self.review.open(dir);
        self.settings.central_tab = CentralTab::Review;
    }

    /// Opens `a` for review and `b` to compare its steps with.
    pub fn compare_review(&mut self, a: std::path::PathBuf, b: std::path::PathBuf) {
        self.open_review(a);
        self.review.other_text = b.display().to_string();
        self.review.open_other(b);
    }

    /// What the panels may know of the source.
    pub fn source(&self) -> SourceView<'_> {
        source_view(&self.link, self.lost, self.baud)
    }

    /// Carries out what a panel asked for, through the client API.
    fn carry_out(&mut self, commands: Vec<AppCommand>) {
        for c in commands {
            match c {
                AppCommand::Send(cmd, purpose) => {
                    self.send(*cmd, purpose);
                }
                AppCommand::ArmCapture(spec) => self.arm_capture(spec),
            }
        }
    }

    /// The live data as the command panel reads it.
    pub fn telemetry(&self) -> Telemetry<'_> {
        Telemetry {
            source: self.source(),
            store: &self.store,
            frames: self.frames,
            status: self.status,
        }
    }

    /// The command panel of the selected axis; what it asks for is sent here.
    fn commands_tab(&mut self, ui: &mut egui::Ui) {
        let i = self.settings.axis.min(1);
        let live = Telemetry {
            source: source_view(&self.link, self.lost, self.baud),
            store: &self.store,
            frames: self.frames,
            status: self.status,
        };
        let commands = super::commands::show(
            CommandsContext {
                cmd: &mut self.commands[i],
                live,
                capture_s: self.steps.duration_s,
            },
            ui,
        );
        self.carry_out(commands);
    }

    /// Sends demand `v` to `axis` as the command panel's Send demand does (a speed step also
    /// arms a capture).
    pub fn send_demand(&mut self, axis: Axis, v: f64) {
        let live = Telemetry {
            source: source_view(&self.link, self.lost, self.baud),
            store: &self.store,
            frames: self.frames,
            status: self.status,
        };
        let commands = super::commands::demand_commands(
            CommandsContext {
                cmd: &mut self.commands[axis as usize],
                live,
                capture_s: self.steps.duration_s,
            },
            v,
        );
        self.carry_out(commands);
    }

    /// The sweep panel of the selected axis; what it asks for is sent here.
    fn sweep_tab(&mut self, ui: &mut egui::Ui) {
        let i = self.settings.axis.min(1);
        let source = source_view(&self.link, self.lost, self.baud);
        let commands = super::sweep_panel::show(
            super::sweep_panel::SweepContext {
                sweep: &mut self.sweep[i],
                source,
                torque_limit: self.commands[i].device_torque_limit(),
            },
            ui,
        );
        self.carry_out(commands);
    }

    /// The test channel panel; what it asks for is done here.
    fn channel_tab(&mut self, ui: &mut egui::Ui) {
        let source = source_view(&self.link, self.lost, self.baud);
        let requests = super::channel_panel::show(
            super::channel_panel::ChannelContext {
                channel: &mut self.channel,
                source,
            },
            ui,
        );
        for r in requests {
            match r {
                super::channel_panel::ChannelRequest::Send => self.send_channel_config(),
            }
        }
    }

    /// Why the Filters tab's Apply is not possible now, if it is not.
    fn shaping_blocked(&self) -> Option<String> {
        let Some(c) = self.connection() else {
            return Some("not connected: connect to a device to apply".into());
        };
        if c.client.is_passive() {
            return Some(
                "a replay is read-only: a recording cannot be given filters (connect to a device)"
                    .into(),
            );
        }
        if self.lost {
            return Some("the device is not answering".into());
        }
        c.client.filters_supported().err().map(|e| e.to_string())
    }

    /// The Filters tab of the selected axis; what it asks for is done here.
    fn filters_tab(&mut self, ui: &mut egui::Ui) {
        let i = self.settings.axis.min(1);
        let blocked = self.shaping_blocked();
        let requests = super::filters_panel::show(
            super::filters_panel::FiltersContext {
                axis_index: &mut self.settings.axis,
                filters: &mut self.filters[i],
                controller: &mut self.controller[i],
                model: self.models.get(Axis::ALL[i]),
                blocked,
            },
            ui,
        );
        for r in requests {
            match r {
                FiltersRequest::Model(m) => self.model_request(m),
                FiltersRequest::Apply(axis, s) => {
                    self.apply_shaping(axis, &s);
                }
            }
        }
    }

    /// The review workspace; what it asks for is done here.
    fn review_tab(&mut self, ui: &mut egui::Ui) {
        let requests = super::review_view::show(
            super::review_view::ReviewContext {
                review: &mut self.review,
                session_text: &mut self.session_text,
                extra: &self.plots.settings.extra,
                log: &mut self.log,
            },
            ui,
        );
        for r in requests {
            match r {
                ReviewRequest::Open(dir) => self.open_review(dir),
                ReviewRequest::Identify {
                    axis,
                    points,
                    origin,
                } => {
                    self.ident.set_frf(axis, points, origin);
                    self.settings.axis = axis as usize;
                    self.settings.central_tab = CentralTab::Bode;
                    self.settings.bode_view = BodeView::Identification;
                }
            }
        }
    }

    /// The Tune tab of the selected axis, with the parts of the app it reads and writes; what
    /// it asks for is done here.
    fn tune_tab(&mut self, ui: &mut egui::Ui) {
        let i = self.settings.axis.min(1);
        let axis = Axis::ALL[i];
        let requests = super::tune_panel::show(
            TuneContext {
                tune: &mut self.tune[i],
                controller: &mut self.controller[i],
                model: self.models.get(axis),
                captures: &self.steps.captures,
                log: &mut self.log,
            },
            ui,
        );
        for r in requests {
            match r {
                TuneRequest::Model(m) => self.model_request(m),
                TuneRequest::ShowController => self.settings.side_tab = SideTab::Controller,
            }
        }
    }

    fn ui_impl(&mut self, ui: &mut egui::Ui) {
        if ui.ctx().input(|i| i.key_pressed(egui::Key::Escape)) && self.connection().is_some() {
            self.log.push(LogKind::Error, "E-STOP by key (Escape)");
            self.estop();
        }
        egui::Panel::top("connection_bar").show(ui, |ui| super::connection_bar::show(self, ui));
        egui::Panel::bottom("log")
            .resizable(true)
            .default_size(150.0)
            .show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.strong("Log");
                    ui.weak("every command with its ACK/NACK, and every error");
                });
                self.log.show(ui);
            });
        egui::Panel::left("side")
            .resizable(true)
            .default_size(400.0)
            .min_size(340.0)
            .show(ui, |ui| {
                ui.horizontal(|ui| {
                    for (tab, name) in [
                        (SideTab::Commands, "Commands"),
                        (SideTab::Controller, "Controller"),
                        (SideTab::Sweep, "Sweep"),
                        (SideTab::Channel, "Test channel"),
                        (SideTab::Tune, "Tune"),
                    ] {
                        ui.selectable_value(&mut self.settings.side_tab, tab, name);
                    }
                });
                if self.settings.side_tab != SideTab::Channel {
                    ui.horizontal(|ui| {
                        ui.label("Axis:");
                        ui.selectable_value(&mut self.settings.axis, 0, "Traverse");
                        ui.selectable_value(&mut self.settings.axis, 1, "Elevation");
                    });
                }
                ui.separator();
                egui::ScrollArea::vertical()
                    .auto_shrink([false, false])
                    .show(ui, |ui| match self.settings.side_tab {
                        SideTab::Commands => self.commands_tab(ui),
                        SideTab::Controller => super::controller::show(self, ui),
                        SideTab::Sweep => self.sweep_tab(ui),
                        SideTab::Channel => self.channel_tab(ui),
                        SideTab::Tune => self.tune_tab(ui),
                    });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.selectable_value(
                    &mut self.settings.central_tab,
                    CentralTab::Plots,
                    "Live plots",
                );
                ui.selectable_value(
                    &mut self.settings.central_tab,
                    CentralTab::Steps,
                    "Step response",
                );
                ui.selectable_value(
                    &mut self.settings.central_tab,
                    CentralTab::Bode,
                    "Bode: identification and loop",
                );
                ui.selectable_value(
                    &mut self.settings.central_tab,
                    CentralTab::Filters,
                    "Filters",
                );
                ui.selectable_value(
                    &mut self.settings.central_tab,
                    CentralTab::Sessions,
                    "Sessions",
                );
                ui.selectable_value(&mut self.settings.central_tab, CentralTab::Review, "Review");
            });
            ui.separator();
            match self.settings.central_tab {
                CentralTab::Plots => super::plots::show(
                    super::plots::PlotsContext {
                        plots: &mut self.plots,
                        store: &self.store,
                    },
                    ui,
                ),
                CentralTab::Steps => super::step_view::show(
                    super::step_view::StepContext {
                        steps: &mut self.steps,
                        capturing: self.capture.is_some(),
                    },
                    ui,
                ),
                CentralTab::Bode => {
                    let i = self.settings.axis.min(1);
                    super::bode_tab::show(
                        super::bode_tab::BodeContext {
                            view: &mut self.settings.bode_view,
                            axis: Axis::ALL[i],
                            ident: &mut self.ident,
                            models: &self.models,
                            loop_bode: &mut self.loop_bode[i],
                            controller: &mut self.controller[i],
                            log: &mut self.log,
                        },
                        ui,
                    )
                }
                CentralTab::Filters => self.filters_tab(ui),
                CentralTab::Sessions => super::sessions_view::show(&mut self.sessions, ui),
                CentralTab::Review => self.review_tab(ui),
            }
        });
        self.ident_requests();
        self.library_requests();
    }
}

impl eframe::App for BenchApp {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        self.repaint.attach(ctx);
        self.tick();
        // Keep draining while a device streams, even with no input events (rerun's pattern);
        // background jobs ask for their own frames (`job::Repaint`).
        if matches!(self.link, Link::Connected(_)) {
            ctx.request_repaint_after(Duration::from_millis(16));
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.ui_impl(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.ephemeral {
            return;
        }
        self.settings.plots = self.plots.settings.clone();
        let (sig, div) = self.channel.selection();
        self.settings.channel_signals = sig;
        self.settings.channel_divider = div;
        eframe::set_value(storage, SETTINGS_KEY, &self.settings);
    }

    fn on_exit(&mut self, _gl: Option<&eframe::glow::Context>) {
        self.disconnect();
    }
}

/// The source as the panels see it (from the fields, so a panel's own state can be borrowed
/// beside it); `baud` is the chosen rate, the connection's when connected.
fn source_view(link: &Link, lost: bool, baud: u32) -> SourceView<'_> {
    let connection = match link {
        Link::Connected(c) => Some(c),
        _ => None,
    };
    SourceView {
        connection,
        lost,
        baud: connection.map_or(baud, |c| c.baud),
    }
}

/// "1 parameter", "3 parameters".
fn parameters(n: usize) -> String {
    format!("{n} parameter{}", if n == 1 { "" } else { "s" })
}

/// A command in words for the log.
pub fn describe(cmd: &Command) -> String {
    match cmd {
        Command::SetMode { axis, mode } => format!("set {axis} mode {mode:?}"),
        Command::SetDemand { axis, value } => format!("set {axis} demand {value}"),
        Command::SetGenerator { axis, generator } => format!("set {axis} generator {generator:?}"),
        Command::SetParam { id, value } => format!("set {id} = {value}"),
        Command::GetParam { id } => format!("get {id}"),
        Command::GetAllParams => "get all parameters".into(),
        Command::StartSweep(s) => format!(
            "start sweep on {}: {}–{} Hz step {} Hz, {} cycles, {} ({:?})",
            s.axis, s.start_hz, s.end_hz, s.step_hz, s.cycles, s.amplitude, s.loop_kind
        ),
        Command::StartMultisine(s) => format!(
            "start multisine on {}: {}–{} Hz in {} Hz lines, {} transient + {} analysed periods, \
             peak {} ({:?})",
            s.axis,
            s.start_hz,
            s.end_hz,
            s.step_hz,
            s.transient_periods,
            s.periods,
            s.amplitude,
            s.loop_kind
        ),
        Command::AbortSweep { axis } => format!("abort sweep on {axis}"),
        Command::ConfigureChannel(c) => {
            format!(
                "configure test channel: {} signals, divider {}",
                c.signals().len(),
                c.divider
            )
        }
        Command::EStop { engage } => (if *engage {
            "E-STOP engage"
        } else {
            "E-STOP release"
        })
        .into(),
        Command::Stabilization { on } => {
            format!("stabilization {}", if *on { "on" } else { "off" })
        }
        Command::SetShaping { axis, shaping } => format!(
            "set {axis} loop shaping: {}",
            super::filters_panel::shaping_words(&shaping.to_shaping())
        ),
        Command::GetShaping { axis } => format!("get {axis} loop shaping"),
        other => format!("{other:?}"),
    }
}

fn reply_text(r: &Reply) -> String {
    match r {
        Reply::None => String::new(),
        Reply::Value(v) => format!(" → applied {}", super::controller::value_text(*v)),
        Reply::Param(id, v) => format!(
            " → device holds {id} = {}",
            super::controller::value_text(*v)
        ),
        Reply::Hello(h) => format!(" → {:?} \"{}\"", h.kind, h.firmware),
        Reply::Params(v) => format!(" → {} parameters", v.len()),
        Reply::Config { config_id, config } => {
            format!(
                " → configuration {config_id} in force ({} signals)",
                config.signals().len()
            )
        }
        Reply::Shaping { axis, shaping } => format!(
            " → {axis} runs {}",
            super::filters_panel::shaping_words(shaping)
        ),
        Reply::Sos { axis, sos } => match sos {
            crate::link::WireSos::Controller {
                integral,
                derivative,
            } => format!(
                " → {axis} runs a controller of {} + {} sections",
                integral.len(),
                derivative.len()
            ),
            crate::link::WireSos::Chain(s) => {
                format!(" → {axis} runs a chain of {} sections", s.len())
            }
        },
    }
}

/// Whether `id` is one of an axis's speed-controller parameters (what its realization or gains
/// are made of).
fn is_controller_param(id: ParamId) -> bool {
    use crate::link::AxisParam as P;
    matches!(
        P::from_id(id),
        Some(
            P::ControllerStructure
                | P::Kp
                | P::Ki
                | P::Kd
                | P::Lambda
                | P::Mu
                | P::Realization
                | P::ApproximationOrder
                | P::OraLowHz
                | P::OraHighHz
                | P::AntiWindup
        )
    )
}
