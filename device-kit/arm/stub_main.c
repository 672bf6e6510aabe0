/*
 * stub_main.c — a minimal Cortex-M4F "firmware" for make arm: it instantiates one gl_device
 * and calls every entry point of the kit (gimbal_link.h, gl_wire.h, gimbal_dsp.h), so that
 * --gc-sections keeps all of it and arm-none-eabi-size reports the kit's real flash and
 * static RAM. It is linked, never run. No heap, no stdio.
 */
#include "gimbal_link.h"

#include <string.h>

static gl_device dev;

/* Results go to a volatile sink so the calls cannot be optimized away. */
static volatile double sink_d;
static volatile uint32_t sink_u;
static volatile uint8_t uart_rx;

static size_t uart_write(void *ctx, const uint8_t *bytes, size_t n)
{
    (void)ctx;
    sink_u += bytes[0];
    return n;
}

static void safe_stop(void *ctx)
{
    (void)ctx;
    sink_u++;
}

static void control(void *ctx, gl_device *d, const gl_tick_input *in, gl_signals *sig)
{
    gl_axis_signals *t = &sig->axis[GL_TRAVERSE];
    (void)ctx;
    t->v[GL_SIG_GYRO_RATE] = in->excitation[GL_TRAVERSE].value;
    sink_d = gl_speed_step(d, GL_TRAVERSE, 0.1, t->v[GL_SIG_GYRO_RATE], t);
    sink_d = gl_torque_step(d, GL_ELEVATION, 0.0, &sig->axis[GL_ELEVATION]);
    sink_d = gl_axis_off(d, GL_ELEVATION, 0.0, &sig->axis[GL_ELEVATION]);
}

static int accept_mode(void *ctx, uint8_t axis, uint8_t mode, gl_refusal *why)
{
    (void)ctx;
    (void)why;
    sink_u = axis + mode;
    return 0;
}

static int accept_demand(void *ctx, uint8_t axis, double value, double *applied,
                         gl_refusal *why)
{
    (void)ctx;
    (void)axis;
    (void)why;
    *applied = value;
    return 0;
}

static int accept_generator(void *ctx, uint8_t axis, uint8_t kind, double a, double b,
                            gl_refusal *why)
{
    (void)ctx;
    (void)axis;
    (void)kind;
    sink_d = a + b;
    gl_refuse(why, GL_NACK_NOT_ALLOWED, "the axis is off");
    return GL_NACK_NOT_ALLOWED;
}

static void estop(void *ctx, int engaged)
{
    (void)ctx;
    sink_u = (uint32_t)engaged;
}

static int stabilization(void *ctx, int on, gl_refusal *why)
{
    (void)ctx;
    (void)why;
    sink_u = (uint32_t)on;
    return 0;
}

static int param(void *ctx, uint16_t id, double value, gl_refusal *why)
{
    (void)ctx;
    (void)why;
    sink_d = value + id;
    return 0;
}

static int start_excitation(void *ctx, uint8_t axis, uint8_t loop, gl_refusal *why)
{
    (void)ctx;
    (void)why;
    sink_u = axis + loop;
    return 0;
}

static void stop_excitation(void *ctx, uint8_t axis, int completed)
{
    (void)ctx;
    sink_u = axis + (uint32_t)completed;
}

/* The wire layer and the numerics a firmware or a bridge may call directly. */
static void wire_and_dsp_entry_points(void)
{
    /* The device's own objects: the stub must not add RAM of its own to the figure. */
    uint8_t *buf = dev.tx;
    gl_decoder *dec = &dev.decoder;
    gl_excitation *ex = &dev.axis[1].ex;
    gl_speed *speed = &dev.axis[1].speed;
    gl_sos *sos = &dev.axis[0].speed.ctl.d.f;
    gl_chain *chain = &dev.axis[0].speed.chain;
    gl_sections *sec = &dev.rx_frame.sos[0];
    static const double row[1][5] = {{0.0005, 0.0005, 0.0, -1.0, 0.0}};
    gl_rows rows = gl_rows_array(1, row);
    gl_dsp_error err;
    gl_frame f;
    gl_command cmd;
    gl_refusal why;
    gl_budget budget;
    gl_writer w;
    gl_sweep_plan sp = {10.0, 20.0, 5.0, 5, 1.0};
    gl_multisine_plan mp = {10.0, 50.0, 5.0, 2.0, 2, 1};
    gl_multisine_info info;
    gl_excite_sample xs;
    gl_speed_out so;
    char text[40];
    size_t n;
    uint64_t total;
    uint32_t steps;

    sink_u = gl_crc32(buf, 64) + gl_crc32_update(0xFFFFFFFFu, buf, 4);
    n = gl_cobs_encode(buf, 8, buf + 16);
    sink_u = (uint32_t)gl_cobs_decode(buf + 16, n, &n);
    n = gl_frame_encode(2, GL_MSG_ACK, 0, buf, 4, buf + 20, 40);
    gl_decoder_init(dec, dev.rx_frame.bytes, sizeof dev.rx_frame.bytes);
    if (gl_decoder_push(dec, buf[0], &f)) {
        sink_u = (uint32_t)gl_command_decode(&f, &cmd, &why);
    }
    sink_u = (uint32_t)(uintptr_t)gl_command_name(buf[1]);
    gl_w_init(&w, buf, 64);
    gl_w_f32(&w, 1.0f);
    gl_put_ack_value(&w, 1, 2.0);
    gl_put_ack_hello(&w, 1, 2, 0, 0, "stub");
    gl_put_ack_params(&w, 1, 0, NULL, NULL);
    gl_put_ack_config(&w, 1, 1, 1, 0, NULL);
    gl_put_ack_sos(&w, 1, 0, 1, 0, NULL, 0, NULL);
    gl_put_nack(&w, 1, GL_NACK_INTERNAL, "x");
    gl_put_telemetry(&w, 1, 0, 0, NULL, 0);
    gl_put_ev_sweep_progress(&w, 0, 0, 1, 10.0f);
    gl_put_ev_sweep_done(&w, 0, 1);
    gl_put_ev_watchdog(&w, 1);
    gl_put_ev_estop(&w, 1);
    gl_put_ev_channel_config(&w, 1, 1, 0, NULL);
    gl_put_ev_multisine_progress(&w, 0, 0, 3, 1);
    sink_d = gl_get_f64(buf) + gl_get_f32(buf) + gl_get_u16(buf);
    gl_signal_encode(gl_signal_find(1), 0.5, buf);
    gl_frame_budget(1, buf, 2, GL_DEFAULT_BAUD, &budget);
    sink_u = budget.fits + (uint32_t)gl_param_check(gl_param_find(0x0101), 12.0, &why);
    sink_u = (uint32_t)gl_param_is_realization(0x0104);
    gl_refuse(&why, GL_NACK_BUSY, "busy");
    sink_u = (uint32_t)gl_fmt_double(text, sizeof text, 0.6395);

    gl_excite_init(ex, 0);
    sink_u = gl_sweep_check(&sp, &err, &total, &steps);
    sink_u = gl_multisine_check(&mp, &err, &info);
    sink_u = gl_excite_start_multisine(ex, &mp, 0, &err);
    while (gl_excite_prepare(ex, 1000)) {
    }
    gl_excite_tick(ex, &xs);
    sink_d = gl_multisine_value_at(ex, 3) + gl_multisine_bound(ex) + gl_excite_duration_s(ex);
    sink_u = gl_excite_active(ex);
    gl_excite_abort(ex);
    sink_u = gl_excite_start_sweep(ex, &sp, 0, &err);
    sink_u = gl_sections_check(&rows, GL_CASCADE_INTEGRAL, &err);
    gl_sos_load(sos, &rows);
    sink_d = gl_sos_process(sos, 1.0) + gl_sos_peek(sos, 1.0);
    sink_u = gl_sos_set_steady_input(sos, 1.0, NULL) + gl_sos_set_steady_output(sos, 1.0, NULL);
    gl_sos_in_force(sos, sec);
    gl_sos_reset(sos);
    sink_u = gl_speed_init(speed, 2.0, 50.0, 5.0, 0.6, 12.0, 0.0, true, &rows, &rows, &err);
    sink_d = gl_speed_tick(speed, 0.1, 0.0, 0.0, false, &so) + gl_torque_tick(speed, 1, 0, &so);
    sink_d = gl_speed_off(speed, 0.0, &so);
    gl_speed_set_limits(speed, 1.0, 10.0, 3.0);
    gl_controller_set_gains(&speed->ctl, 1.0, 2.0, 0.0);
    gl_controller_set_limit(&speed->ctl, 2.0);
    gl_controller_set_anti_windup(&speed->ctl, false);
    sink_u = gl_controller_set_sections(&speed->ctl, &rows, &rows, &err);
    sink_d = gl_controller_step(&speed->ctl, 0.1, false);
    gl_controller_in_force(&speed->ctl, sec, sec);
    gl_controller_reset(&speed->ctl);
    sink_u = gl_controller_init(&speed->ctl, 1, 1, 0, 1, true, &rows, &rows, &err);
    gl_chain_init(chain);
    sink_u = gl_chain_set(chain, &rows, &err);
    sink_d = gl_chain_process(chain, 1.0);
    gl_chain_in_force(chain, sec);
    gl_chain_reset(chain);
}

int main(void)
{
    gl_hooks h;
    gl_identity id;
    uint8_t chunk[4];

    memset(&h, 0, sizeof h);
    h.write = uart_write;
    h.watchdog_trip = safe_stop;
    h.control = control;
    h.set_mode = accept_mode;
    h.set_demand = accept_demand;
    h.set_generator = accept_generator;
    h.estop = estop;
    h.stabilization = stabilization;
    h.param = param;
    h.start_excitation = start_excitation;
    h.stop_excitation = stop_excitation;
    id.firmware = "stub 0.0";
    id.capabilities = GL_CAP_FRACTIONAL;
    id.baud = GL_DEFAULT_BAUD;
    if (gl_init(&dev, &id, &h) != 0) {
        return 1;
    }
    sink_u = (uint32_t)gl_param_init(&dev, GL_PARAM_ID(GL_TRAVERSE, GL_P_TORQUE_LIMIT), 12.0);
    sink_d = gl_param(&dev, GL_PARAM_ID(GL_TRAVERSE, GL_P_KP));
    wire_and_dsp_entry_points();
    for (;;) {
        /* In firmware: gl_rx_byte from the UART interrupt, gl_tick from the 1 kHz timer. */
        gl_rx_byte(&dev, uart_rx);
        chunk[0] = uart_rx;
        chunk[1] = chunk[2] = chunk[3] = 0;
        sink_u = (uint32_t)gl_rx_bytes(&dev, chunk, sizeof chunk);
        gl_tick(&dev);
        sink_u = (uint32_t)gl_idle(&dev, 2000);
        sink_u = gl_capabilities(&dev) + (uint32_t)gl_estop_engaged(&dev) +
                 gl_stats_of(&dev)->ticks + gl_rx_stats(&dev)->frames;
        gl_signals_of(&dev)->gyro_period = 1e-3;
    }
}
