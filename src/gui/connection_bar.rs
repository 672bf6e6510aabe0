//! The connection bar: backend choice (simulator, serial port, session), connect and
//! disconnect, the device's hello (and, on the simulator, the models it runs on), link health,
//! stabilization, and the E-STOP (always visible; key Escape).

use eframe::egui;

use super::app::{BenchApp, Link, Purpose};
use super::backend::BackendChoice;
use crate::link::Command;
use crate::link::channel::STANDARD_BAUDS as STANDARD_BAUDS_REF;
use egui::{Color32, RichText};

/// Draws the bar.
pub fn show(app: &mut BenchApp, ui: &mut egui::Ui) {
    ui.add_space(2.0);
    ui.horizontal(|ui| {
        let estop = egui::Button::new(
            RichText::new("  E-STOP  (Esc)  ")
                .strong()
                .size(18.0)
                .color(Color32::WHITE),
        )
        .fill(Color32::from_rgb(200, 30, 30));
        let read_only = app.read_only();
        if ui
            .add_enabled(app.connection().is_some() && read_only.is_none(), estop)
            .on_hover_text("Zero torque on every axis now (key: Escape)")
            .on_disabled_hover_text(read_only.unwrap_or("no device connected"))
            .clicked()
        {
            app.estop();
        }
        if app.estop_engaged {
            ui.label(
                RichText::new("E-STOP ENGAGED")
                    .strong()
                    .color(Color32::from_rgb(240, 70, 70)),
            );
            if ui
                .add_enabled(read_only.is_none(), egui::Button::new("Release E-STOP"))
                .on_disabled_hover_text(read_only.unwrap_or(""))
                .clicked()
            {
                app.send(Command::EStop { engage: false }, Purpose::EStop(false));
            }
        }
        ui.separator();
        backend_choice(app, ui);
        ui.separator();
        match &app.link {
            Link::Disconnected => {
                if ui.button("Connect").clicked() {
                    apply_choice(app);
                    app.connect();
                }
                ui.label(RichText::new("disconnected").color(Color32::GRAY));
            }
            Link::Connecting(..) => {
                ui.spinner();
                ui.label("connecting…");
            }
            Link::Connected(c) => {
                let simulated = c.is_simulated();
                if ui.button("Disconnect").clicked() {
                    app.disconnect();
                } else if simulated {
                    let [t, e] = &app.sim_names;
                    ui.separator();
                    ui.label(format!("simulating traverse: {t} · elevation: {e}"))
                        .on_hover_text("The models in use the simulated gimbal was built on (\"Use this model\" rebuilds it)");
                }
            }
        }
    });
    ui.horizontal(|ui| {
        let Some(c) = app.connection() else {
            ui.weak("no device");
            return;
        };
        let h = c.client.health();
        let hello = c.hello;
        let replay = c.replay().is_some();
        if app.lost && replay {
            ui.label(RichText::new("REPLAY ENDED").strong());
        } else if app.lost {
            ui.label(
                RichText::new("DISCONNECTED — device silent")
                    .strong()
                    .color(Color32::from_rgb(240, 70, 70)),
            );
        } else if replay {
            ui.label(RichText::new("replaying").color(Color32::from_rgb(90, 200, 110)));
        } else {
            ui.label(RichText::new("connected").color(Color32::from_rgb(90, 200, 110)));
        }
        ui.label(format!(
            "{:?} · {} · protocol {}",
            hello.kind, hello.firmware, hello.protocol_version
        ))
        .on_hover_text(c.description.clone());
        ui.separator();
        ui.monospace(format!(
            "{:6.0} frames/s  lost {}  CRC errors {}  RTT {:.1} ms (mean {:.1}, max {:.1})",
            // The client's rate is of the last full second it heard anything in.
            if app.lost { 0.0 } else { h.frames_per_s },
            h.rx.lost_frames,
            h.rx.crc_errors,
            h.rtt_last_s * 1e3,
            h.rtt_mean_s * 1e3,
            h.rtt_max_s * 1e3
        ));
        ui.separator();
        let mut stab = app.stabilization;
        // A replay is read-only: nothing to switch.
        if ui
            .add_enabled(!replay, egui::Checkbox::new(&mut stab, "Stabilization"))
            .on_disabled_hover_text("a replay is read-only: nothing is sent to a device")
            .changed()
        {
            app.send(
                Command::Stabilization { on: stab },
                Purpose::Stabilization(stab),
            );
        }
        ui.separator();
        record_controls(app, ui);
    });
    ui.add_space(2.0);
}

/// Record / Stop recording with the session's name or status.
fn record_controls(app: &mut BenchApp, ui: &mut egui::Ui) {
    if app.recorder.is_some() {
        let status = app.recorder.as_ref().map(|r| r.status());
        let dir = app
            .recorder
            .as_ref()
            .map(|r| r.dir().display().to_string())
            .unwrap_or_default();
        if ui
            .button(RichText::new("Stop recording").color(Color32::from_rgb(235, 90, 80)))
            .clicked()
        {
            app.stop_recording();
        }
        if let Some(st) = status {
            ui.label(format!("REC {dir} · {} frames", st.stream.telemetry));
        }
    } else {
        if app.record_name.is_empty() {
            app.record_name = format!(
                "bench-{}",
                humantime::format_rfc3339_seconds(std::time::SystemTime::now())
                    .to_string()
                    .replace(':', "-")
            );
        }
        let l = ui.label("session");
        ui.add(egui::TextEdit::singleline(&mut app.record_name).desired_width(205.0))
            .labelled_by(l.id);
        // A replay is a recording already (and cannot be asked for its parameters).
        let live = app.connection().is_some_and(|c| c.replay().is_none());
        if ui
                .add_enabled(live, egui::Button::new("Record"))
                .on_hover_text("Records every byte received, the parameters and the command log into sessions/<name> (crash-safe)")
                .on_disabled_hover_text("Connect to a device to record (a replay is a recording already)")
                .clicked()
            {
                app.start_recording();
            }
    }
}

fn backend_choice(app: &mut BenchApp, ui: &mut egui::Ui) {
    let idle = matches!(app.link, Link::Disconnected);
    ui.add_enabled_ui(idle, |ui| {
        let mut kind = match app.settings.backend {
            BackendChoice::Simulator => 0,
            BackendChoice::Serial { .. } => 1,
            BackendChoice::Session { .. } => 2,
        };
        ui.label("Device:");
        ui.selectable_value(&mut kind, 0, "Simulator");
        ui.selectable_value(&mut kind, 1, "Serial");
        ui.selectable_value(&mut kind, 2, "Session");
        match kind {
            1 => {
                let l = ui.label("port");
                egui::ComboBox::from_id_salt("port")
                    .selected_text(if app.port_text.is_empty() {
                        "choose port"
                    } else {
                        app.port_text.as_str()
                    })
                    .show_ui(ui, |ui| {
                        for p in app.ports.clone() {
                            ui.selectable_value(&mut app.port_text, p.clone(), p);
                        }
                    })
                    .response
                    .labelled_by(l.id);
                if ui
                    .button("Refresh")
                    .on_hover_text("Refresh the list of serial ports")
                    .clicked()
                {
                    match crate::link::serial::list_ports() {
                        Ok(p) => app.ports = p,
                        Err(e) => app.log.push(super::log::LogKind::Error, e.to_string()),
                    }
                }
                ui.add(
                    egui::TextEdit::singleline(&mut app.port_text)
                        .desired_width(110.0)
                        .hint_text("/dev/ttyUSB0"),
                );
                let l = ui.label("baud");
                egui::ComboBox::from_id_salt("baud")
                    .selected_text(format!("{}", app.baud))
                    .show_ui(ui, |ui| {
                        for &b in STANDARD_BAUDS_REF {
                            ui.selectable_value(&mut app.baud, b, b.to_string());
                        }
                    })
                    .response
                    .labelled_by(l.id);
            }
            2 => {
                ui.add(
                    egui::TextEdit::singleline(&mut app.session_text)
                        .desired_width(220.0)
                        .hint_text("session directory"),
                );
                let l = ui.label("from");
                ui.add(
                    egui::DragValue::new(&mut app.session_from_s)
                        .range(0.0..=f64::MAX)
                        .speed(0.1)
                        .suffix(" s"),
                )
                .on_hover_text("Start the replay this many seconds into the recording")
                .labelled_by(l.id);
                let l = ui.label("speed");
                egui::ComboBox::from_id_salt("replay_speed")
                    .selected_text(format!("{}×", app.session_speed))
                    .show_ui(ui, |ui| {
                        for s in super::backend::REPLAY_SPEEDS {
                            ui.selectable_value(&mut app.session_speed, s, format!("{s}×"));
                        }
                    })
                    .response
                    .on_hover_text("Replay at this many times the recorded pace")
                    .labelled_by(l.id);
            }
            _ => {}
        }
        let choice = match kind {
            1 => BackendChoice::Serial {
                port: app.port_text.clone(),
                baud: app.baud,
            },
            2 => BackendChoice::Session {
                path: app.session_text.clone().into(),
                from_s: app.session_from_s,
                speed: app.session_speed,
            },
            _ => BackendChoice::Simulator,
        };
        app.settings.backend = choice;
    });
}

fn apply_choice(app: &mut BenchApp) {
    if let BackendChoice::Serial { port, baud } = &mut app.settings.backend {
        *port = app.port_text.clone();
        *baud = app.baud;
    }
}
