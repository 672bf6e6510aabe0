/*
 * gl_axis.c — the kit's bridge to its numerics (gimbal_dsp.h): per axis, the excitation
 * started by StartSweep / StartMultisine and advanced each tick, the uploads of
 * SetControllerSos / SetChainSos read straight from the received frame (no copy) and applied
 * bumplessly, the sections in force for ACK Sos, the parameters that shape the speed path
 * (gains, limits, anti-windup), and the speed-loop services the firmware's control step
 * calls. The numerics' refusals become NACK reasons worded as the host's checks word them.
 */
#include "gl_internal.h"

#include <string.h>

/* The boot integral cascade: one Tustin integrator T/2 (1 + z^-1)/(1 - z^-1), which is what
 * the default parameters (structure PI, lambda = -1) describe, so status bit 7 starts clear. */
static const double TUSTIN_INTEGRATOR[1][5] = {{GL_TS_S / 2.0, GL_TS_S / 2.0, 0.0, -1.0, 0.0}};

static double param(const gl_device *dev, uint8_t axis, unsigned k)
{
    return dev->params[axis * GL_AXIS_PARAMS + k];
}

/* ---- reasons --------------------------------------------------------------------------- */

/* "invalid <field>[ section <n>][ <coeff>] = <value>: allowed <allowed>", allowed formatted
 * with args (its %n, as gl_refusef). */
static void dsp_reason(const gl_dsp_error *e, gl_refusal *why)
{
    gl_sb sb;
    gl_sb_init(&sb, why->reason, sizeof why->reason);
    gl_sb_fmt(&sb, "invalid %s", e->field != NULL ? e->field : "value");
    if (e->section > 0) {
        gl_sb_fmt(&sb, " section %u", (unsigned)e->section);
    }
    if (e->coeff != NULL) {
        gl_sb_fmt(&sb, " %s", e->coeff);
    }
    if (e->value_text != NULL) {
        gl_sb_fmt(&sb, " = %s: allowed ", e->value_text);
    } else {
        gl_sb_fmt(&sb, " = %n: allowed ", e->value);
    }
    gl_sb_fmt(&sb, e->allowed != NULL ? e->allowed : "?", e->args[0], e->args[1]);
    why->code = e->code != 0 ? e->code : GL_NACK_INTERNAL;
}

/* Busy is a state, not a bad field: its `allowed` is the whole reason (gimbal_dsp.h). Any
 * other refusal is worded from its fields. */
static int refused(uint8_t code, const gl_dsp_error *e, gl_refusal *why)
{
    if (code == GL_DSP_BUSY) {
        gl_refuse(why, GL_NACK_BUSY,
                  e->allowed != NULL ? e->allowed : "the axis is busy: abort its excitation first");
        return GL_NACK_BUSY;
    }
    dsp_reason(e, why);
    why->code = code;
    return code;
}

/* ---- sections from the frame ----------------------------------------------------------- */

static void wire_row(const void *ctx, unsigned k, double c[5])
{
    gl_wire_section((const gl_wire_sections *)ctx, k, c);
}

static gl_rows wire_rows(const gl_wire_sections *s)
{
    gl_rows r;
    r.n = s->n;
    r.get = wire_row;
    r.ctx = s;
    return r;
}

/* ---- setup and parameters -------------------------------------------------------------- */

static void apply_gains(gl_device *dev, uint8_t axis)
{
    double kp = param(dev, axis, GL_P_KP);
    /* Parallel gains of the tuning-form parameters: Kp = kp, Ki = kp * ki, Kd = kd. */
    gl_controller_set_gains(&dev->axis[axis].speed.ctl, kp, kp * param(dev, axis, GL_P_KI),
                            param(dev, axis, GL_P_KD));
}

void gla_init(gl_device *dev, uint8_t axis)
{
    gl_axis_state *ax = &dev->axis[axis];
    gl_rows integral = gl_rows_array(1, TUSTIN_INTEGRATOR);
    gl_rows none = gl_rows_array(0, NULL);
    gl_dsp_error err;
    double kp = param(dev, axis, GL_P_KP);

    gl_excite_init(&ax->ex, axis);
    memset(&ax->last, 0, sizeof ax->last);
    /* Cannot fail: the boot sections pass every check. */
    (void)gl_speed_init(&ax->speed, param(dev, axis, GL_P_SPEED_LIMIT),
                        param(dev, axis, GL_P_ACCEL_LIMIT), param(dev, axis, GL_P_TORQUE_LIMIT),
                        kp, kp * param(dev, axis, GL_P_KI), param(dev, axis, GL_P_KD),
                        param(dev, axis, GL_P_ANTI_WINDUP) != 0.0, &integral, &none, &err);
}

void gla_param_changed(gl_device *dev, uint8_t axis, unsigned k)
{
    gl_speed *s = &dev->axis[axis].speed;
    switch (k) {
    case GL_P_KP:
    case GL_P_KI:
    case GL_P_KD:
        apply_gains(dev, axis);
        break;
    case GL_P_TORQUE_LIMIT:
    case GL_P_SPEED_LIMIT:
    case GL_P_ACCEL_LIMIT:
        gl_speed_set_limits(s, param(dev, axis, GL_P_SPEED_LIMIT),
                            param(dev, axis, GL_P_ACCEL_LIMIT),
                            param(dev, axis, GL_P_TORQUE_LIMIT));
        break;
    case GL_P_ANTI_WINDUP:
        gl_controller_set_anti_windup(&s->ctl, param(dev, axis, GL_P_ANTI_WINDUP) != 0.0);
        break;
    default:
        /* The realization parameters only mark the sections stale (gl_dispatch.c); the
         * position-loop ones are the firmware's (gl_param). */
        break;
    }
}

/* ---- excitations ----------------------------------------------------------------------- */

int gla_start(gl_device *dev, const gl_command *c, double *duration_s, gl_refusal *why)
{
    gl_dsp_error err;
    uint8_t code;
    uint8_t axis;
    memset(&err, 0, sizeof err);
    if (c->type == GL_CMD_START_SWEEP) {
        gl_sweep_plan p;
        axis = c->u.start_sweep.axis;
        p.start_hz = c->u.start_sweep.start_hz;
        p.end_hz = c->u.start_sweep.end_hz;
        p.step_hz = c->u.start_sweep.step_hz;
        p.cycles = c->u.start_sweep.cycles;
        p.amplitude = c->u.start_sweep.amplitude;
        code = gl_excite_start_sweep(&dev->axis[axis].ex, &p, c->u.start_sweep.loop, &err);
    } else {
        gl_multisine_plan p;
        axis = c->u.start_multisine.axis;
        p.start_hz = c->u.start_multisine.start_hz;
        p.end_hz = c->u.start_multisine.end_hz;
        p.step_hz = c->u.start_multisine.step_hz;
        p.amplitude = c->u.start_multisine.amplitude;
        p.periods = c->u.start_multisine.periods;
        p.transient = c->u.start_multisine.transient;
        code = gl_excite_start_multisine(&dev->axis[axis].ex, &p, c->u.start_multisine.loop,
                                         &err);
    }
    if (code != GL_DSP_OK) {
        return refused(code, &err, why);
    }
    *duration_s = gl_excite_duration_s(&dev->axis[axis].ex);
    return 0;
}

void gla_advance(gl_device *dev, uint8_t axis, gl_excitation_sample *out)
{
    gl_axis_state *ax = &dev->axis[axis];
    gl_excite_tick(&ax->ex, &ax->last);
    out->playing = ax->last.playing;
    out->active = ax->last.active;
    out->loop = ax->last.loop;
    out->value = ax->last.playing ? ax->last.value : 0.0;
    out->f_hz = ax->last.f_hz;
}

int gla_active(const gl_device *dev, uint8_t axis)
{
    return gl_excite_active(&dev->axis[axis].ex) ? 1 : 0;
}

void gla_abort(gl_device *dev, uint8_t axis)
{
    gl_excite_abort(&dev->axis[axis].ex);
}

/* ---- sections -------------------------------------------------------------------------- */

int gla_upload(gl_device *dev, const gl_command *c, gl_refusal *why)
{
    gl_dsp_error err;
    uint8_t code;
    memset(&err, 0, sizeof err);
    if (c->type == GL_CMD_SET_CONTROLLER_SOS) {
        gl_axis_state *ax = &dev->axis[c->u.controller_sos.axis];
        gl_rows integral = wire_rows(&c->u.controller_sos.integral);
        gl_rows derivative = wire_rows(&c->u.controller_sos.derivative);
        code = gl_controller_set_sections(&ax->speed.ctl, &integral, &derivative, &err);
        if (code == GL_DSP_OK) {
            ax->stale = 0; /* the sections are what the parameters say again */
        }
    } else {
        gl_rows chain = wire_rows(&c->u.chain_sos.sections);
        code = gl_chain_set(&dev->axis[c->u.chain_sos.axis].speed.chain, &chain, &err);
    }
    return code == GL_DSP_OK ? 0 : refused(code, &err, why);
}

void gla_put_sos(gl_device *dev, uint32_t cmd_id, uint8_t axis, uint8_t which, gl_writer *w)
{
    /* The received frame's bytes are free by now (an upload has been applied before its ACK
     * is written): they hold the read-out, which saves a kilobyte of RAM. */
    gl_sections *a = &dev->rx_frame.sos[0];
    gl_sections *b = &dev->rx_frame.sos[1];
    if (which == 0) {
        gl_controller_in_force(&dev->axis[axis].speed.ctl, a, b);
    } else {
        gl_chain_in_force(&dev->axis[axis].speed.chain, a);
        b->n = 0;
    }
    gl_put_ack_sos(w, cmd_id, axis, which, a->n, &a->c[0][0], b->n, &b->c[0][0]);
}

/* ---- speed-loop services --------------------------------------------------------------- */

static double report(const gl_speed_out *o, gl_real torque, gl_axis_signals *out)
{
    if (out != NULL) {
        out->v[GL_SIG_SPEED_DEMAND] = o->speed_demand;
        out->v[GL_SIG_SPEED_ERROR] = o->speed_error;
        out->v[GL_SIG_TORQUE_COMMAND] = o->torque_command;
        out->v[GL_SIG_P_TERM] = o->p;
        out->v[GL_SIG_I_TERM] = o->i;
        out->v[GL_SIG_D_TERM] = o->d;
        out->v[GL_SIG_SATURATION] = o->saturated ? 1.0 : 0.0;
        out->status = (uint8_t)(out->status & ~(GL_ST_TORQUE_SATURATED | GL_ST_SPEED_LIMITED |
                                                GL_ST_ACCEL_LIMITED));
        if (o->torque_saturated) {
            out->status |= GL_ST_TORQUE_SATURATED;
        }
        if (o->speed_limited) {
            out->status |= GL_ST_SPEED_LIMITED;
        }
        if (o->accel_limited) {
            out->status |= GL_ST_ACCEL_LIMITED;
        }
    }
    return (double)torque;
}

/* The three services in one body (each called every tick of its mode). */
enum { SVC_SPEED, SVC_TORQUE, SVC_OFF };

static double service(gl_device *dev, uint8_t axis, int what, double a, double rate,
                      gl_axis_signals *out)
{
    gl_speed_out o;
    gl_real t;
    gl_speed *s = &dev->axis[axis % GL_AXES].speed;
    memset(&o, 0, sizeof o);
    if (what == SVC_SPEED) {
        t = gl_speed_tick(s, (gl_real)a, (gl_real)rate, 0, dev->estop != 0, &o);
    } else if (what == SVC_TORQUE) {
        t = gl_torque_tick(s, (gl_real)a, dev->estop != 0, &o);
    } else {
        t = gl_speed_off(s, (gl_real)rate, &o);
    }
    return report(&o, t, out);
}

double gl_speed_step(gl_device *dev, uint8_t axis, double speed_request, double rate,
                     gl_axis_signals *out)
{
    return service(dev, axis, SVC_SPEED, speed_request, rate, out);
}

double gl_torque_step(gl_device *dev, uint8_t axis, double torque_request,
                      gl_axis_signals *out)
{
    return service(dev, axis, SVC_TORQUE, torque_request, 0.0, out);
}

double gl_axis_off(gl_device *dev, uint8_t axis, double rate, gl_axis_signals *out)
{
    return service(dev, axis, SVC_OFF, 0.0, rate, out);
}
