/*
 * gl_dispatch.c — what each command does on the device: the state checks the protocol asks
 * of every unit (e-stop, a sweep already running, the axis's mode, parameter conflicts,
 * the test-channel budget, simulator-only commands), then the firmware's hook or the kit's
 * own action, and the ACK or NACK. Replies and reasons follow src/link/server.rs and
 * src/sim/device.rs so that the host cannot tell the kit from the simulator but by its Hello.
 */
#include "gl_internal.h"

#include "gl_math.h"

#include <math.h>
#include <string.h>

/* ---- replies --------------------------------------------------------------------------- */

void gli_nack(gli_reply *r, uint32_t cmd_id, const gl_refusal *why)
{
    r->w.len = 0;
    r->w.overflow = 0;
    gl_put_nack(&r->w, cmd_id, why->code, why->reason);
    r->type = GL_MSG_NACK;
}

static void refuse(gli_reply *r, uint32_t cmd_id, uint8_t code, const char *reason)
{
    gl_refusal why;
    gl_refuse(&why, code, reason);
    gli_nack(r, cmd_id, &why);
}

/* Unsupported, the command named in fmt's %s (the host knows what it sent). */
static void unsupported(gli_reply *r, const gl_command *c, const char *fmt)
{
    gl_refusal why;
    gl_refusef(&why, GL_NACK_UNSUPPORTED, fmt, gl_command_name(c->type));
    gli_nack(r, c->cmd_id, &why);
}

static void ack_none(gli_reply *r, uint32_t cmd_id)
{
    gl_put_ack_none(&r->w, cmd_id);
    r->type = GL_MSG_ACK;
}

static void ack_value(gli_reply *r, uint32_t cmd_id, double v)
{
    gl_put_ack_value(&r->w, cmd_id, v);
    r->type = GL_MSG_ACK;
}

static void clear_why(gl_refusal *why)
{
    why->code = 0;
    why->reason[0] = '\0';
}

/* A hook's refusal as a NACK: its code (the return value when it wrote none), and a reason
 * even when it forgot one. */
static void hook_refused(gli_reply *r, uint32_t cmd_id, int rc, gl_refusal *why)
{
    if (why->code == 0) {
        why->code = (rc >= GL_NACK_UNKNOWN_COMMAND && rc <= GL_NACK_INTERNAL) ? (uint8_t)rc
                                                                               : GL_NACK_INTERNAL;
    }
    if (why->reason[0] == '\0') {
        gl_refuse(why, why->code, "refused by the firmware");
    }
    gli_nack(r, cmd_id, why);
}

static const char *mode_name(uint8_t mode)
{
    static const char *const NAMES[] = {"off", "torque", "speed", "position", "track"};
    return mode < 5 ? NAMES[mode] : "?";
}

/* "invalid FIELD = VALUE: allowed ALLOWED" with a number as the value. */
static void invalid_number(gl_refusal *why, uint8_t code, const char *field, double v,
                           const char *allowed)
{
    gl_refusef(why, code, "invalid %s = %n: allowed %s", field, v, allowed);
}

/* ---- excitations ----------------------------------------------------------------------- */

void gli_abort(gl_device *dev, uint8_t axis)
{
    if (!gla_active(dev, axis)) {
        return;
    }
    gla_abort(dev, axis);
    dev->axis[axis].aborted = 1;
    if (dev->hooks.stop_excitation != NULL) {
        dev->hooks.stop_excitation(dev->hooks.ctx, axis, 0);
    }
}

void gli_abort_all(gl_device *dev)
{
    uint8_t a;
    for (a = 0; a < GL_AXES; a++) {
        gli_abort(dev, a);
    }
}

static void start_excitation(gl_device *dev, const gl_command *c, gli_reply *r)
{
    uint8_t axis = c->type == GL_CMD_START_SWEEP ? c->u.start_sweep.axis
                                                 : c->u.start_multisine.axis;
    uint8_t loop = c->type == GL_CMD_START_SWEEP ? c->u.start_sweep.loop
                                                 : c->u.start_multisine.loop;
    gl_refusal why;
    double duration = 0.0;
    int rc;

    if (dev->hooks.start_excitation == NULL) {
        unsupported(r, c, "this device takes no %s: it runs no excitations (capability bits 0 "
                          "and 7)");
        return;
    }
    if (gla_active(dev, axis)) {
        refuse(r, c->cmd_id, GL_NACK_BUSY, "a sweep already runs on this axis: abort it first");
        return;
    }
    if (dev->estop) {
        gl_refusef(&why, GL_NACK_NOT_ALLOWED,
                   "invalid %s = start: allowed no %s while the e-stop is active",
                   c->type == GL_CMD_START_SWEEP ? "sweep" : "multisine",
                   c->type == GL_CMD_START_SWEEP ? "sweep" : "excitation");
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    clear_why(&why);
    rc = gla_start(dev, c, &duration, &why);
    if (rc != 0) {
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    clear_why(&why);
    rc = dev->hooks.start_excitation(dev->hooks.ctx, axis, loop, &why);
    if (rc != 0) {
        gla_abort(dev, axis); /* the firmware refused: nothing runs */
        hook_refused(r, c->cmd_id, rc, &why);
        return;
    }
    /* Sample 0 plays in this tick (a multisine once prepared, gl_idle), and its first
     * SweepProgress / MultisineProgress follows this ACK. */
    ack_value(r, c->cmd_id, duration);
}

static void abort_sweep(gl_device *dev, const gl_command *c, gli_reply *r)
{
    if (dev->hooks.start_excitation == NULL) {
        unsupported(r, c, "this device takes no %s: it runs no excitations (capability bits 0 "
                          "and 7)");
        return;
    }
    gli_abort(dev, c->u.axis_only.axis);
    ack_none(r, c->cmd_id);
}

/* ---- motion ---------------------------------------------------------------------------- */

static void set_mode(gl_device *dev, const gl_command *c, gli_reply *r)
{
    uint8_t axis = c->u.set_mode.axis;
    uint8_t mode = c->u.set_mode.mode;
    gl_refusal why;
    int rc;

    if (dev->hooks.set_mode == NULL) {
        unsupported(r, c, "this device takes no %s");
        return;
    }
    if (mode == GL_MODE_TRACK && !(dev->capabilities & GL_CAP_TRACKING)) {
        refuse(r, c->cmd_id, GL_NACK_UNSUPPORTED,
               "track mode needs a video tracker: this device has none (capability bit 2)");
        return;
    }
    if (dev->estop && mode != GL_MODE_OFF) {
        gl_refusef(&why, GL_NACK_NOT_ALLOWED,
                   "invalid mode = %s: allowed off only while the e-stop is active (clear it "
                   "first)",
                   mode_name(mode));
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    if (gla_active(dev, axis)) {
        /* The excitation's own mode is a no-op; off ends it (as the safe stop does); any
         * other mode would pull the loop from under it. */
        uint8_t own = dev->axis[axis].ex.loop == GL_LOOP_OPEN_TORQUE ? GL_MODE_TORQUE
                                                                     : GL_MODE_SPEED;
        if (mode == GL_MODE_OFF) {
            gli_abort(dev, axis);
        } else if (mode != own) {
            refuse(r, c->cmd_id, GL_NACK_BUSY,
                   "a sweep runs on this axis: abort it first (AbortSweep) or set mode off");
            return;
        }
    }
    clear_why(&why);
    rc = dev->hooks.set_mode(dev->hooks.ctx, axis, mode, &why);
    if (rc != 0) {
        hook_refused(r, c->cmd_id, rc, &why);
        return;
    }
    ack_none(r, c->cmd_id);
}

static void set_demand(gl_device *dev, const gl_command *c, gli_reply *r)
{
    double value = c->u.set_demand.value;
    double applied = value;
    gl_refusal why;
    int rc;

    if (dev->hooks.set_demand == NULL) {
        unsupported(r, c, "this device takes no %s");
        return;
    }
    if (!gli_finite(value)) {
        invalid_number(&why, GL_NACK_OUT_OF_RANGE, "demand", value,
                       "a finite number in the unit of the axis's mode");
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    clear_why(&why);
    rc = dev->hooks.set_demand(dev->hooks.ctx, c->u.set_demand.axis, value, &applied, &why);
    if (rc != 0) {
        hook_refused(r, c->cmd_id, rc, &why);
        return;
    }
    ack_value(r, c->cmd_id, applied);
}

static void set_generator(gl_device *dev, const gl_command *c, gli_reply *r)
{
    gl_refusal why;
    int rc;

    if (dev->hooks.set_generator == NULL) {
        unsupported(r, c, "this device takes no %s");
        return;
    }
    if (!gli_finite(c->u.set_generator.a) || !gli_finite(c->u.set_generator.b)) {
        int bad_a = !gli_finite(c->u.set_generator.a);
        invalid_number(&why, GL_NACK_OUT_OF_RANGE, bad_a ? "a" : "b",
                       bad_a ? c->u.set_generator.a : c->u.set_generator.b, "a finite number");
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    clear_why(&why);
    rc = dev->hooks.set_generator(dev->hooks.ctx, c->u.set_generator.axis,
                                  c->u.set_generator.kind, c->u.set_generator.a,
                                  c->u.set_generator.b, &why);
    if (rc != 0) {
        hook_refused(r, c->cmd_id, rc, &why);
        return;
    }
    ack_none(r, c->cmd_id);
}

static void estop(gl_device *dev, const gl_command *c, gli_reply *r)
{
    uint8_t engage = c->u.flag.on;
    /* Always available: an e-stop that depended on an optional hook would not be one. */
    dev->estop = engage;
    if (engage) {
        gli_abort_all(dev);
    }
    if (dev->hooks.estop != NULL) {
        dev->hooks.estop(dev->hooks.ctx, engage);
    } else if (engage) {
        dev->hooks.watchdog_trip(dev->hooks.ctx);
    }
    r->post |= GLI_POST_ESTOP;
    ack_none(r, c->cmd_id);
}

static void stabilization(gl_device *dev, const gl_command *c, gli_reply *r)
{
    gl_refusal why;
    int rc;
    if (dev->hooks.stabilization == NULL) {
        unsupported(r, c, "this device takes no %s: its feedback is fixed");
        return;
    }
    clear_why(&why);
    rc = dev->hooks.stabilization(dev->hooks.ctx, c->u.flag.on, &why);
    if (rc != 0) {
        hook_refused(r, c->cmd_id, rc, &why);
        return;
    }
    dev->stabilization = c->u.flag.on;
    ack_none(r, c->cmd_id);
}

/* ---- parameters ------------------------------------------------------------------------ */

static void unknown_param(gli_reply *r, uint32_t cmd_id, uint16_t id)
{
    gl_refusal why;
    gl_refusef(&why, GL_NACK_UNKNOWN_PARAM, "no parameter with id %x", (unsigned)id);
    gli_nack(r, cmd_id, &why);
}

int gli_param_conflict(const gl_device *dev, int i, double value, gl_refusal *why)
{
    unsigned k = (unsigned)(i % GL_AXIS_PARAMS);
    int base = i - (int)k;
    int other;
    int below; /* 1: value must be below the other; 0: above */

    switch (k) {
    case GL_P_ORA_LOW_HZ:
        other = base + GL_P_ORA_HIGH_HZ;
        below = 1;
        break;
    case GL_P_ORA_HIGH_HZ:
        other = base + GL_P_ORA_LOW_HZ;
        below = 0;
        break;
    case GL_P_POSITION_MIN:
        other = base + GL_P_POSITION_MAX;
        below = 1;
        break;
    case GL_P_POSITION_MAX:
        other = base + GL_P_POSITION_MIN;
        below = 0;
        break;
    default:
        return 0;
    }
    if (below ? value < dev->params[other] : value > dev->params[other]) {
        return 0;
    }
    return gl_refusef(why, GL_NACK_CONFLICT, "invalid %p = %n: allowed %s %p = %n",
                      (unsigned)gl_param_id(i), value, below ? "below" : "above",
                      (unsigned)gl_param_id(other), dev->params[other]);
}

static void set_param(gl_device *dev, const gl_command *c, gli_reply *r)
{
    uint16_t id = c->u.set_param.id;
    double value = c->u.set_param.value;
    int i = gl_param_index(id);
    uint8_t axis;
    unsigned k;
    gl_refusal why;
    int rc;

    if (i < 0) {
        unknown_param(r, c->cmd_id, id);
        return;
    }
    if (gl_param_check(id, value, &why) != 0 ||
        gli_param_conflict(dev, i, value, &why) != 0) {
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    if (dev->hooks.param != NULL) {
        clear_why(&why);
        rc = dev->hooks.param(dev->hooks.ctx, id, value, &why);
        if (rc != 0) {
            hook_refused(r, c->cmd_id, rc, &why);
            return;
        }
    }
    axis = (uint8_t)(i / GL_AXIS_PARAMS);
    k = (unsigned)(i % GL_AXIS_PARAMS);
    /* The kit does not realize s^lambda itself: a realization parameter that changes keeps
     * the sections running and marks them stale until the next SetControllerSos. */
    if (gl_param_is_realization(id) && value != dev->params[i]) {
        dev->axis[axis].stale = 1;
    }
    dev->params[i] = value;
    gla_param_changed(dev, axis, k);
    gl_put_ack_param(&r->w, c->cmd_id, id, dev->params[i]);
    r->type = GL_MSG_ACK;
}

static void get_param(gl_device *dev, const gl_command *c, gli_reply *r)
{
    int i = gl_param_index(c->u.get_param.id);
    if (i < 0) {
        unknown_param(r, c->cmd_id, c->u.get_param.id);
        return;
    }
    gl_put_ack_param(&r->w, c->cmd_id, c->u.get_param.id, dev->params[i]);
    r->type = GL_MSG_ACK;
}

static void get_all_params(gl_device *dev, const gl_command *c, gli_reply *r)
{
    unsigned i;
    gl_w_u32(&r->w, c->cmd_id);
    gl_w_u8(&r->w, GL_ACK_PARAMS);
    gl_w_u8(&r->w, GL_PARAM_COUNT);
    for (i = 0; i < GL_PARAM_COUNT; i++) {
        gl_w_u16(&r->w, gl_param_id((int)i));
        gl_w_f64(&r->w, dev->params[i]);
    }
    r->type = GL_MSG_ACK;
    r->remember = 0; /* 386 bytes: answered again by reading the table again */
}

/* ---- test channel ---------------------------------------------------------------------- */

static void over_budget(gl_refusal *why, const gl_budget *b, unsigned n, uint16_t divider)
{
    /* Worded as the host's Budget::check. */
    gl_refusef(why, GL_NACK_OVER_BUDGET,
               "test channel over budget: %u signal%s %u bytes per frame (worst case with "
               "framing) but the line carries %u bytes per %u ms frame, of which %u are "
               "reserved for replies; remove signals or raise the divider",
               n, n == 1 ? " needs" : "s need", (unsigned)b->bytes_per_frame,
               (unsigned)b->capacity_per_frame, (unsigned)divider,
               (unsigned)b->reserve_per_frame);
}

static void configure_channel(gl_device *dev, const gl_command *c, gli_reply *r)
{
    const uint8_t n = c->u.configure.n;
    const uint16_t divider = c->u.configure.divider;
    gl_budget b;
    gl_refusal why;
    unsigned i;

    for (i = 0; i < n; i++) {
        const gl_signal_info *s = gl_signal_find(c->u.configure.ids[i]);
        if (s->sim_only) {
            gl_refusef(&why, GL_NACK_UNSUPPORTED,
                       "this device cannot supply signal %g (simulator only)",
                       (unsigned)c->u.configure.ids[i]);
            gli_nack(r, c->cmd_id, &why);
            return;
        }
    }
    gl_frame_budget(divider, c->u.configure.ids, n, dev->identity.baud, &b);
    if (!b.fits) {
        over_budget(&why, &b, n, divider);
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    dev->divider = divider;
    dev->n_signals = n;
    memcpy(dev->signals, c->u.configure.ids, n);
    dev->config_id = (uint8_t)(dev->config_id + 1u);
    gl_put_ack_config(&r->w, c->cmd_id, dev->config_id, divider, n, dev->signals);
    r->type = GL_MSG_ACK;
    r->post |= GLI_POST_CHANNEL_CONFIG; /* in force from the next telemetry frame */
}

/* ---- sections -------------------------------------------------------------------------- */

static void upload(gl_device *dev, const gl_command *c, gli_reply *r)
{
    gl_refusal why;
    uint8_t axis = c->type == GL_CMD_SET_CHAIN_SOS ? c->u.chain_sos.axis
                                                   : c->u.controller_sos.axis;
    uint8_t which = c->type == GL_CMD_SET_CHAIN_SOS ? 1 : 0;
    clear_why(&why);
    if (gla_upload(dev, c, &why) != 0) {
        gli_nack(r, c->cmd_id, &why);
        return;
    }
    gla_put_sos(dev, c->cmd_id, axis, which, &r->w);
    r->type = GL_MSG_ACK;
    r->sos = 1;
    r->sos_axis = axis;
    r->sos_which = which;
}

/* ---- the table of commands ------------------------------------------------------------- */

void gli_execute(gl_device *dev, const gl_command *c, gli_reply *r)
{
    r->w.len = 0;
    r->w.overflow = 0;
    r->remember = 1;
    r->post = 0;
    r->sos = 0;
    switch (c->type) {
    case GL_CMD_HELLO:
        gl_put_ack_hello(&r->w, c->cmd_id, GL_PROTOCOL_VERSION, 0, dev->capabilities,
                         dev->identity.firmware);
        r->type = GL_MSG_ACK;
        r->post |= GLI_POST_CHANNEL_CONFIG;
        break;
    case GL_CMD_HEARTBEAT:
        ack_none(r, c->cmd_id);
        break;
    case GL_CMD_SET_MODE:
        set_mode(dev, c, r);
        break;
    case GL_CMD_SET_DEMAND:
        set_demand(dev, c, r);
        break;
    case GL_CMD_SET_GENERATOR:
        set_generator(dev, c, r);
        break;
    case GL_CMD_GET_PARAM:
        get_param(dev, c, r);
        break;
    case GL_CMD_SET_PARAM:
        set_param(dev, c, r);
        break;
    case GL_CMD_GET_ALL_PARAMS:
        get_all_params(dev, c, r);
        break;
    case GL_CMD_START_SWEEP:
    case GL_CMD_START_MULTISINE:
        start_excitation(dev, c, r);
        break;
    case GL_CMD_ABORT_SWEEP:
        abort_sweep(dev, c, r);
        break;
    case GL_CMD_CONFIGURE_CHANNEL:
        configure_channel(dev, c, r);
        break;
    case GL_CMD_ESTOP:
        estop(dev, c, r);
        break;
    case GL_CMD_STABILIZATION:
        stabilization(dev, c, r);
        break;
    case GL_CMD_SET_DISTURBANCE:
    case GL_CMD_BASE_MOTION:
    case GL_CMD_SET_LINK_FAULTS:
        unsupported(r, c, "%s exists only on the simulator");
        break;
    case GL_CMD_SET_SHAPING:
    case GL_CMD_GET_SHAPING:
        refuse(r, c->cmd_id, GL_NACK_UNSUPPORTED,
               "this device has no loop-shaping filters (capability bit 8): upload the chain "
               "as sections with SetChainSos");
        break;
    case GL_CMD_SET_CONTROLLER_SOS:
    case GL_CMD_SET_CHAIN_SOS:
        upload(dev, c, r);
        break;
    case GL_CMD_GET_SOS:
        gla_put_sos(dev, c->cmd_id, c->u.get_sos.axis, c->u.get_sos.which, &r->w);
        r->type = GL_MSG_ACK;
        r->sos = 1;
        r->sos_axis = c->u.get_sos.axis;
        r->sos_which = c->u.get_sos.which;
        break;
    default:
        /* gl_command_decode refuses unknown types; this only guards the table. */
        refuse(r, c->cmd_id, GL_NACK_UNKNOWN_COMMAND, "unknown command");
        break;
    }
}
