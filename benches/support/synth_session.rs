//! A synthetic session: the simulated servo unit (`sim::device::SimDevice` behind the real
//! device server) stepped as fast as it runs, its device → host bytes written into a
//! [`SessionWriter`] with host time = device time, the commands a recorder would log
//! (parameters, test channel) and speed steps on the traverse axis every `step_every_s`.

use std::path::Path;

use gimbal_bench::link::{
    Axis, ChannelConfig, Command, DeviceBackend, DeviceServer, Encoder, MAX_ENCODED, Mode, PARAMS,
    Pacing, Reply, ServerConfig, encode_command, in_process_pair,
};
use gimbal_bench::session::describe::{
    catalogue_json, channel_json, command_json, hello_json, outcome_json, params_json,
};
use gimbal_bench::session::{CommandLogEntry, Manifest, SessionWriter, Summary};
use gimbal_bench::sim::device::SimDevice;

/// Records `seconds` of device time into the new folder `dir`; returns the frames recorded.
pub fn record(dir: &Path, seconds: u64, channel: &ChannelConfig, step_every_s: u64) -> u64 {
    let (host, dev) = in_process_pair();
    let config = ServerConfig {
        pacing: Pacing::AsFastAsPossible,
        ..Default::default()
    };
    let mut server = DeviceServer::new(SimDevice::new(7).unwrap(), dev, config);
    let backend = server.backend();
    let params: Vec<_> = PARAMS
        .iter()
        .filter_map(|p| Some((p.id, backend.get_param(p.id)?)))
        .collect();
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    let m = Manifest::new(
        &name,
        hello_json(&backend.hello()),
        catalogue_json(),
        params_json(&params),
    );
    let mut w = SessionWriter::create(dir, m).unwrap();
    let mut enc = Encoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let mut cmd_id = 0u32;
    let mut send = |cmd: Command, t_us: u64, reply: Reply, w: &mut SessionWriter, log: bool| {
        cmd_id += 1;
        let n = encode_command(&mut enc, cmd_id, &cmd, &mut out).unwrap();
        host.tx.send(out[..n].to_vec()).unwrap();
        if log {
            w.log_command(CommandLogEntry {
                host_time_us: t_us,
                cmd_id: Some(cmd_id),
                command: command_json(&cmd),
                outcome: outcome_json(&Ok(reply)),
                round_trip_us: Some(1000),
            })
            .unwrap();
        }
    };
    send(
        Command::GetAllParams,
        0,
        Reply::Params(params.clone()),
        &mut w,
        true,
    );
    send(
        Command::ConfigureChannel(*channel),
        0,
        Reply::Config {
            config_id: 1,
            config: *channel,
        },
        &mut w,
        true,
    );
    w.update_manifest(|m| m.test_channel = channel_json(1, channel))
        .unwrap();
    let ticks = seconds * 1000;
    let mut level = 0.2;
    for k in 0..ticks {
        let t_us = k * 1000;
        if k == 100 {
            let c = Command::SetMode {
                axis: Axis::Traverse,
                mode: Mode::Speed,
            };
            send(c, t_us, Reply::None, &mut w, true);
        }
        if k >= 500 && (k - 500) % (step_every_s * 1000) == 0 {
            let c = Command::SetDemand {
                axis: Axis::Traverse,
                value: level,
            };
            send(c, t_us, Reply::Value(level), &mut w, true);
            level = -level;
        }
        if k % 50 == 0 {
            // Feeds the watchdog, which counts wall time when the device runs flat out.
            send(Command::Heartbeat, t_us, Reply::None, &mut w, false);
        }
        server.step();
        while let Ok(bytes) = host.rx.try_recv() {
            w.append_at(t_us, &bytes).unwrap();
        }
        w.tick_at(t_us).unwrap();
    }
    let frames = server.stats().telemetry_frames;
    w.close(Summary {
        frames,
        duration_s: seconds as f64,
        stop_reason: "duration".into(),
        ..Default::default()
    })
    .unwrap();
    frames
}
