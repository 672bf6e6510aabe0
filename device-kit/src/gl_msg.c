/*
 * gl_msg.c — decoding every host command of docs/protocol.md §4 (layouts byte for byte as
 * src/link/message.rs), with the field checks that need no device state: each refusal names
 * the field and what is allowed. The device messages are written by gl_put.c.
 */
#include "gl_wire.h"

#include "gl_build.h"

#include <string.h>

/* ---- command names --------------------------------------------------------------------- */

/* The names in type order, one string (no table of pointers): "unknown" first. */
static const char COMMAND_NAMES[] =
    "unknown\0Hello\0Heartbeat\0SetMode\0SetDemand\0SetGenerator\0GetParam\0SetParam\0"
    "GetAllParams\0StartSweep\0AbortSweep\0ConfigureChannel\0EStop\0Stabilization\0"
    "SetDisturbance\0BaseMotion\0SetLinkFaults\0StartMultisine\0SetShaping\0GetShaping\0"
    "SetControllerSos\0SetChainSos\0GetSos";

const char *gl_command_name(uint8_t type)
{
    return gli_nth(COMMAND_NAMES, type > GL_CMD_GET_SOS ? 0u : type);
}

/* ---- command decoding ------------------------------------------------------------------ */

/* A payload reader whose running off the end is sticky: fields read past the end read as
 * zero and the decode reports truncation once, at the end of the layout. */
typedef struct reader {
    const uint8_t *p;
    size_t n;
    size_t pos;
    int truncated;
} reader;

static const uint8_t *take(reader *r, size_t k)
{
    static const uint8_t ZERO[8] = {0};
    const uint8_t *at;
    if (r->truncated || k > r->n - r->pos) {
        r->truncated = 1;
        return ZERO; /* callers take at most 8 bytes through this */
    }
    at = r->p + r->pos;
    r->pos += k;
    return at;
}

static uint8_t rd_u8(reader *r)
{
    return take(r, 1)[0];
}

static uint16_t rd_u16(reader *r)
{
    return gl_get_u16(take(r, 2));
}

static uint32_t rd_u32(reader *r)
{
    return gl_get_u32(take(r, 4));
}

static double rd_f64(reader *r)
{
    return gl_get_f64(take(r, 8));
}

/* "invalid FIELD = V: allowed ALLOWED" with code. Returns the code. */
static int bad_value(gl_refusal *why, uint8_t code, const char *field, uint32_t v,
                     const char *allowed)
{
    return gl_refusef(why, code, "invalid %s = %u: allowed %s", field, (unsigned)v, allowed);
}

/* A byte-valued field checked against 0..max as it is read; the first bad one is kept. */
typedef struct field_check {
    gl_refusal *why;
    int failed;
} field_check;

static uint8_t rd_enum(reader *r, field_check *fc, const char *field, uint8_t max,
                       const char *allowed)
{
    uint8_t v = rd_u8(r);
    if (!r->truncated && v > max && !fc->failed) {
        fc->failed = bad_value(fc->why, GL_NACK_MALFORMED, field, v, allowed);
    }
    return v;
}

static uint8_t rd_axis(reader *r, field_check *fc)
{
    return rd_enum(r, fc, "axis", 1, "0 (traverse) or 1 (elevation)");
}

static uint8_t rd_bool(reader *r, field_check *fc, const char *field)
{
    return rd_enum(r, fc, field, 1, "0 or 1");
}

static uint8_t rd_loop(reader *r, field_check *fc)
{
    return rd_enum(r, fc, "loop", 1, "0 (open torque) or 1 (closed speed)");
}

/* A section list: n u8 then n sections, left in the payload. A count beyond the wire's limit
 * is Malformed; the lower limit (1 integral section) is the device check's (OutOfRange, as
 * WireSections::check), so every caller passes min 0. */
static void rd_sections(reader *r, field_check *fc, const char *field, uint8_t min,
                        uint8_t max, gl_wire_sections *s)
{
    size_t bytes;
    s->n = rd_u8(r);
    s->raw = r->p + r->pos;
    if (r->truncated) {
        s->n = 0;
        return;
    }
    if (s->n < min || s->n > max) {
        if (!fc->failed) {
            fc->failed = gl_refusef(fc->why, GL_NACK_MALFORMED,
                                    "invalid %s count = %u: allowed %u to %u sections", field,
                                    (unsigned)s->n, (unsigned)min, (unsigned)max);
        }
        s->n = 0;
        r->pos = r->n; /* the rest cannot be parsed with a wrong count */
        return;
    }
    bytes = (size_t)s->n * GL_SECTION_BYTES;
    if (bytes > r->n - r->pos) {
        r->truncated = 1;
        s->n = 0;
        return;
    }
    r->pos += bytes;
}

void gl_wire_section(const gl_wire_sections *s, unsigned k, double c[5])
{
    unsigned j;
    for (j = 0; j < 5; j++) {
        c[j] = gl_get_f64(s->raw + (size_t)k * GL_SECTION_BYTES + 8u * j);
    }
}

static void rd_configure(reader *r, field_check *fc, gl_command *c)
{
    size_t i;
    c->u.configure.divider = rd_u16(r);
    c->u.configure.n = rd_u8(r);
    if (r->truncated) {
        return;
    }
    if (c->u.configure.n > GL_MAX_SIGNALS) {
        if (!fc->failed) {
            fc->failed = bad_value(fc->why, GL_NACK_MALFORMED, "signal count",
                                   c->u.configure.n, "at most 64 signals");
        }
        r->pos = r->n;
        return;
    }
    for (i = 0; i < c->u.configure.n; i++) {
        c->u.configure.ids[i] = rd_u8(r);
    }
}

/* Value checks of a structurally complete ConfigureChannel, in ChannelConfig::new's order. */
static int check_configure(const gl_command *c, gl_refusal *why)
{
    size_t i, j;
    if (c->u.configure.divider == 0) {
        /* OutOfRange rather than Malformed: the layout is fine, the value is not (issue 17). */
        return bad_value(why, GL_NACK_OUT_OF_RANGE, "divider", 0,
                         "an integer >= 1 (frame every divider ms)");
    }
    for (i = 0; i < c->u.configure.n; i++) {
        uint8_t id = c->u.configure.ids[i];
        if (gl_signal_find(id) == NULL) {
            return bad_value(why, GL_NACK_MALFORMED, "signal", id,
                             "an id of the signal catalogue");
        }
        for (j = 0; j < i; j++) {
            if (c->u.configure.ids[j] == id) {
                return gl_refusef(why, GL_NACK_MALFORMED,
                                  "invalid signal = %g: allowed each signal at most once",
                                  (unsigned)id);
            }
        }
    }
    return 0;
}

static void rd_shaping(reader *r, field_check *fc, gl_command *c)
{
    size_t i;
    c->u.set_shaping.axis = rd_axis(r, fc);
    c->u.set_shaping.n = rd_u8(r);
    if (r->truncated) {
        return;
    }
    if (c->u.set_shaping.n > GL_MAX_SHAPING_FILTERS) {
        if (!fc->failed) {
            fc->failed = bad_value(fc->why, GL_NACK_MALFORMED, "filter count",
                                   c->u.set_shaping.n, "0 to 4 filters");
        }
        r->pos = r->n;
        return;
    }
    for (i = 0; i < c->u.set_shaping.n; i++) {
        gl_shaping_filter *f = &c->u.set_shaping.filter[i];
        f->kind = rd_u8(r);
        f->p[0] = rd_f64(r);
        f->p[1] = rd_f64(r);
        f->p[2] = rd_f64(r);
        if (!r->truncated && (f->kind < 1 || f->kind > 4) && !fc->failed) {
            fc->failed = bad_value(fc->why, GL_NACK_MALFORMED, "filter kind", f->kind,
                                   "1 notch, 2 low-pass, 3 second-order low-pass, "
                                   "4 lead-lag");
        }
    }
    c->u.set_shaping.observer_on = rd_bool(r, fc, "observer on");
    c->u.set_shaping.j = rd_f64(r);
    c->u.set_shaping.delay = rd_f64(r);
    c->u.set_shaping.order = rd_u8(r);
    c->u.set_shaping.cutoff = rd_f64(r);
}

/* Reads the arguments of command type t; 0 when the type is known. */
GL_NOINLINE static int rd_arguments(reader *r, field_check *fc, gl_command *c)
{
    switch (c->type) {
    case GL_CMD_HELLO:
    case GL_CMD_HEARTBEAT:
    case GL_CMD_GET_ALL_PARAMS:
        break;
    case GL_CMD_SET_MODE:
        c->u.set_mode.axis = rd_axis(r, fc);
        c->u.set_mode.mode =
            rd_enum(r, fc, "mode", 4, "0 off, 1 torque, 2 speed, 3 position, 4 track");
        break;
    case GL_CMD_SET_DEMAND:
        c->u.set_demand.axis = rd_axis(r, fc);
        c->u.set_demand.value = rd_f64(r);
        break;
    case GL_CMD_SET_GENERATOR:
        c->u.set_generator.axis = rd_axis(r, fc);
        c->u.set_generator.kind =
            rd_enum(r, fc, "generator kind", 3, "0 off, 1 step, 2 ramp, 3 sine");
        c->u.set_generator.a = rd_f64(r);
        c->u.set_generator.b = rd_f64(r);
        break;
    case GL_CMD_GET_PARAM:
        c->u.get_param.id = rd_u16(r);
        break;
    case GL_CMD_SET_PARAM:
        c->u.set_param.id = rd_u16(r);
        c->u.set_param.value = rd_f64(r);
        break;
    case GL_CMD_START_SWEEP:
        c->u.start_sweep.axis = rd_axis(r, fc);
        c->u.start_sweep.start_hz = rd_f64(r);
        c->u.start_sweep.end_hz = rd_f64(r);
        c->u.start_sweep.step_hz = rd_f64(r);
        c->u.start_sweep.cycles = rd_u16(r);
        c->u.start_sweep.amplitude = rd_f64(r);
        c->u.start_sweep.loop = rd_loop(r, fc);
        break;
    case GL_CMD_START_MULTISINE:
        c->u.start_multisine.axis = rd_axis(r, fc);
        c->u.start_multisine.start_hz = rd_f64(r);
        c->u.start_multisine.end_hz = rd_f64(r);
        c->u.start_multisine.step_hz = rd_f64(r);
        c->u.start_multisine.amplitude = rd_f64(r);
        c->u.start_multisine.periods = rd_u16(r);
        c->u.start_multisine.transient = rd_u16(r);
        c->u.start_multisine.loop = rd_loop(r, fc);
        break;
    case GL_CMD_ABORT_SWEEP:
    case GL_CMD_GET_SHAPING:
        c->u.axis_only.axis = rd_axis(r, fc);
        break;
    case GL_CMD_CONFIGURE_CHANNEL:
        rd_configure(r, fc, c);
        break;
    case GL_CMD_ESTOP:
        c->u.flag.on = rd_bool(r, fc, "engage");
        break;
    case GL_CMD_STABILIZATION:
    case GL_CMD_BASE_MOTION:
        c->u.flag.on = rd_bool(r, fc, "on");
        break;
    case GL_CMD_SET_DISTURBANCE:
        c->u.disturbance.axis = rd_axis(r, fc);
        c->u.disturbance.slot = rd_u8(r);
        c->u.disturbance.amplitude = rd_f64(r);
        c->u.disturbance.frequency_hz = rd_f64(r);
        c->u.disturbance.phase = rd_f64(r);
        break;
    case GL_CMD_SET_LINK_FAULTS:
        c->u.link_faults.bit_flip = rd_f64(r);
        c->u.link_faults.drop = rd_f64(r);
        c->u.link_faults.insert = rd_f64(r);
        c->u.link_faults.stall_ms = rd_u32(r);
        break;
    case GL_CMD_SET_SHAPING:
        rd_shaping(r, fc, c);
        break;
    case GL_CMD_SET_CONTROLLER_SOS:
        c->u.controller_sos.axis = rd_axis(r, fc);
        rd_sections(r, fc, "integral", 0, GL_WIRE_MAX_INTEGRAL,
                    &c->u.controller_sos.integral);
        rd_sections(r, fc, "derivative", 0, GL_WIRE_MAX_DERIVATIVE,
                    &c->u.controller_sos.derivative);
        break;
    case GL_CMD_SET_CHAIN_SOS:
        c->u.chain_sos.axis = rd_axis(r, fc);
        rd_sections(r, fc, "chain", 0, GL_WIRE_MAX_CHAIN, &c->u.chain_sos.sections);
        break;
    case GL_CMD_GET_SOS:
        c->u.get_sos.axis = rd_axis(r, fc);
        c->u.get_sos.which = rd_enum(r, fc, "which", 1, "0 (controller) or 1 (chain)");
        break;
    default:
        return -1;
    }
    return 0;
}

static int structural(gl_refusal *why, const char *name, const char *what)
{
    return gl_refusef(why, GL_NACK_MALFORMED, "malformed %s%s", name, what);
}

int gl_command_decode(const gl_frame *f, gl_command *cmd, gl_refusal *why)
{
    reader r;
    field_check fc;

    memset(cmd, 0, sizeof *cmd);
    why->code = 0;
    why->reason[0] = '\0';
    if (f->len < 4) {
        return GL_DECODE_NO_ID;
    }
    r.p = f->payload;
    r.n = f->len;
    r.pos = 0;
    r.truncated = 0;
    fc.why = why;
    fc.failed = 0;
    cmd->type = f->type;
    cmd->cmd_id = rd_u32(&r);
    if (rd_arguments(&r, &fc, cmd) != 0) {
        return gl_refusef(why, GL_NACK_UNKNOWN_COMMAND,
                          "unknown command type %x (this device speaks protocol version 2 "
                          "with capability bit 9)",
                          (unsigned)f->type);
    }
    if (fc.failed) {
        return fc.failed;
    }
    if (r.truncated) {
        return structural(why, gl_command_name(f->type), ": the payload ends inside its fields");
    }
    if (r.pos != r.n) {
        return structural(why, gl_command_name(f->type), ": trailing bytes after its fields");
    }
    if (cmd->type == GL_CMD_CONFIGURE_CHANNEL) {
        return check_configure(cmd, why);
    }
    return GL_DECODE_OK;
}
