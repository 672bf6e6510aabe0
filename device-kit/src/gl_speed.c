/*
 * gl_speed.c — one axis's speed path per 1 kHz tick, in the order of the host's firmware model
 * (sim::axis::AxisServo::tick and speed_loop): speed limiter (speed, then acceleration) ->
 * error = demand - rate -> speed controller with the previous tick's saturation flag ->
 * filter chain (minus an optional observer estimate) -> torque saturation. The flag fed back
 * at the next tick is "torque saturated || controller output != unsaturated".
 *
 * C99, no heap, no stdio. See include/gimbal_dsp.h.
 */
#include "gimbal_dsp.h"

#include "gl_build.h"

#include <string.h>

GL_NOINLINE static gl_real clamp_sym(gl_real x, gl_real m)
{
    if (x < -m) {
        return -m;
    }
    if (x > m) {
        return m;
    }
    return x;
}

uint8_t gl_speed_init(gl_speed *s, double speed_limit, double accel_limit, double torque_limit,
                      double kp, double ki, double kd, bool anti_windup,
                      const gl_rows *integral, const gl_rows *derivative, gl_dsp_error *err)
{
    gl_controller c;
    uint8_t st = gl_controller_init(&c, kp, ki, kd, torque_limit, anti_windup, integral,
                                    derivative, err);
    if (st != GL_DSP_OK) {
        return st;
    }
    memset(s, 0, sizeof *s);
    s->ctl = c;
    gl_chain_init(&s->chain);
    gl_speed_set_limits(s, speed_limit, accel_limit, torque_limit);
    return GL_DSP_OK;
}

void gl_speed_set_limits(gl_speed *s, double speed_limit, double accel_limit,
                         double torque_limit)
{
    s->speed_max = (gl_real)speed_limit;
    s->accel_step = (gl_real)(accel_limit * GL_TS_S);
    s->torque_max = (gl_real)torque_limit;
    gl_controller_set_limit(&s->ctl, torque_limit);
}

GL_NOINLINE static gl_real saturate(gl_speed *s, gl_real request, bool estop, gl_speed_out *out)
{
    gl_real x = estop ? 0 : request;
    gl_real torque = clamp_sym(x, s->torque_max);
    out->torque_saturated = (uint8_t)(torque != x);
    if (estop) {
        torque = 0;
    }
    out->torque_command = torque;
    return torque;
}

gl_real gl_speed_tick(gl_speed *s, gl_real request, gl_real rate, gl_real subtract_nm,
                      bool estop, gl_speed_out *out)
{
    gl_speed_out local;
    if (!out) {
        out = &local;
    }
    /* SpeedLimiter::update: saturation, then RateLimiter: y += clamp(x - y, -step, step). */
    gl_real v = clamp_sym(request, s->speed_max);
    out->speed_limited = (uint8_t)(v != request);
    gl_real delta = v - s->demand;
    gl_real step = clamp_sym(delta, s->accel_step);
    out->accel_limited = (uint8_t)(step != delta);
    s->demand += step;
    gl_real demand = s->demand;
    gl_real error = demand - rate;
    gl_real u = gl_controller_step(&s->ctl, error, s->saturated_prev != 0);
    u = gl_chain_process(&s->chain, u) - subtract_nm;
    gl_real torque = saturate(s, u, estop, out);
    int controller_saturated = s->ctl.terms.output != s->ctl.terms.unsaturated;
    s->saturated_prev = (uint8_t)(out->torque_saturated || controller_saturated);
    out->saturated = s->saturated_prev;
    out->speed_demand = demand;
    out->speed_error = error;
    out->p = s->ctl.terms.p;
    out->i = s->ctl.terms.i;
    out->d = s->ctl.terms.d;
    return torque;
}

gl_real gl_torque_tick(gl_speed *s, gl_real request, bool estop, gl_speed_out *out)
{
    gl_speed_out local;
    if (!out) {
        out = &local;
    }
    memset(out, 0, sizeof *out);
    gl_real torque = saturate(s, request, estop, out);
    s->saturated_prev = out->torque_saturated;
    out->saturated = s->saturated_prev;
    return torque;
}

gl_real gl_speed_off(gl_speed *s, gl_real rate, gl_speed_out *out)
{
    gl_speed_out local;
    if (!out) {
        out = &local;
    }
    memset(out, 0, sizeof *out);
    gl_controller_reset(&s->ctl);
    s->demand = rate;
    s->saturated_prev = 0;
    return 0;
}
