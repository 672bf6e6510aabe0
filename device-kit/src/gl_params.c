/*
 * gl_params.c — the const tables of docs/protocol.md: the parameter table of §6 (ids, names,
 * units, kinds, ranges as in src/link/params.rs, plus the kit's default values) with
 * ParamInfo::check, the signal catalogue of §5 with its packing (round to nearest, clamp,
 * NaN as 0, as SignalInfo::encode), and the test-channel budget of §1 (frame_budget).
 * Everything here lives in flash; nothing is mutable.
 */
#include "gl_wire.h"

#include <math.h>
#include <string.h>

/* ---- parameters ------------------------------------------------------------------------ */

static const char *const STRUCTURES[] = {"PI", "PI^lambda", "PID", "PI^lambda D^mu"};
static const char *const REALIZATIONS[] = {"muir_tustin",   "oustaloup",
                                           "cfe_tustin",    "cfe_al_alaoui",
                                           "pse_grunwald",  "refined_oustaloup",
                                           "carlson",       "matsuda"};
static const char *const FEEDBACKS[] = {"encoder", "gyro_integral"};

#define PI_D 3.141592653589793

/* One axis's block. T: id base (0x0100 / 0x0200), A: name prefix, the rest the defaults
 * that differ between the axes (the thesis's simulation-optimal gains, the actuators'
 * torque limits). The kit starts with an integer PI (structure PI, lambda -1) because that
 * is what its default sections (one Tustin integrator) realize: status bit 7 is then clear
 * until a realization parameter changes. */
#define REAL GL_PARAM_REAL
#define INT GL_PARAM_INTEGER
#define ENUM GL_PARAM_ENUM
#define BOOL GL_PARAM_BOOL
#define AXIS_BLOCK(T, A, KP, KI, TORQUE)                                                      \
    {T + 0x00, ENUM, 4, 0.0, 3.0, 0.0, A ".controller_structure", "-", STRUCTURES},          \
    {T + 0x01, REAL, 0, 0.0, 10.0, KP, A ".kp", "Nm/(rad/s)", NULL},                          \
    {T + 0x02, REAL, 0, 0.0, 1000.0, KI, A ".ki", "s^lambda", NULL},                          \
    {T + 0x03, REAL, 0, 0.0, 10.0, 0.0, A ".kd", "Nm s^(1+mu)/rad", NULL},                    \
    {T + 0x04, REAL, 0, -1.0, 0.0, -1.0, A ".lambda", "-", NULL},                             \
    {T + 0x05, REAL, 0, 0.0, 1.0, 1.0, A ".mu", "-", NULL},                                   \
    {T + 0x06, ENUM, 8, 0.0, 7.0, 0.0, A ".realization", "-", REALIZATIONS},                  \
    {T + 0x07, INT, 0, 1.0, 20.0, 5.0, A ".approximation_order", "-", NULL},                  \
    {T + 0x08, REAL, 0, 1e-4, 100.0, 0.01, A ".ora_low_hz", "Hz", NULL},                      \
    {T + 0x09, REAL, 0, 1.0, 500.0, 500.0, A ".ora_high_hz", "Hz", NULL},                     \
    {T + 0x0a, REAL, 0, 0.0, 30.0, TORQUE, A ".torque_limit", "Nm", NULL},                    \
    {T + 0x0b, REAL, 0, 0.0, 10.0, 2.0, A ".speed_limit", "rad/s", NULL},                     \
    {T + 0x0c, REAL, 0, 0.0, 1000.0, 50.0, A ".accel_limit", "rad/s^2", NULL},                \
    {T + 0x0d, REAL, 0, 0.0, 100.0, 5.0, A ".position_kp", "1/s", NULL},                      \
    {T + 0x0e, REAL, 0, -PI_D, PI_D, -PI_D, A ".position_min", "rad", NULL},                  \
    {T + 0x0f, REAL, 0, -PI_D, PI_D, PI_D, A ".position_max", "rad", NULL},                   \
    {T + 0x10, BOOL, 0, 0.0, 1.0, 1.0, A ".anti_windup", "-", NULL},                          \
    {T + 0x11, REAL, 0, 0.0, 2.0, 1.0, A ".speed_feedforward", "-", NULL},                    \
    {T + 0x12, ENUM, 2, 0.0, 1.0, 1.0, A ".position_feedback", "-", FEEDBACKS}

const gl_param_info gl_param_table[GL_PARAM_COUNT] = {
    AXIS_BLOCK(0x0100, "traverse", 0.6395, 19.6296, 18.75),
    AXIS_BLOCK(0x0200, "elevation", 0.4141, 14.5674, 6.25)};

int gl_param_index(uint16_t id)
{
    unsigned block = id >> 8;
    unsigned k = id & 0xFFu;
    if ((block != 1 && block != 2) || k >= GL_AXIS_PARAMS) {
        return -1;
    }
    return (int)((block - 1) * GL_AXIS_PARAMS + k);
}

const gl_param_info *gl_param_find(uint16_t id)
{
    int i = gl_param_index(id);
    return i < 0 ? NULL : &gl_param_table[i];
}

int gl_param_is_realization(uint16_t id)
{
    unsigned k = id & 0xFFu;
    return gl_param_index(id) >= 0 &&
           (k == GL_P_CONTROLLER_STRUCTURE || k == GL_P_LAMBDA || k == GL_P_MU ||
            k == GL_P_REALIZATION || k == GL_P_APPROXIMATION_ORDER || k == GL_P_ORA_LOW_HZ ||
            k == GL_P_ORA_HIGH_HZ);
}

/* "what is allowed", worded as ParamInfo::check does. */
static void allowed_text(gl_sb *sb, const gl_param_info *p)
{
    unsigned i;
    switch (p->kind) {
    case GL_PARAM_REAL:
        gl_sb_str(sb, "a finite number in [");
        gl_sb_num(sb, p->min);
        gl_sb_str(sb, ", ");
        gl_sb_num(sb, p->max);
        gl_sb_str(sb, "] ");
        gl_sb_str(sb, p->unit);
        break;
    case GL_PARAM_INTEGER:
        gl_sb_str(sb, "an integer in [");
        gl_sb_num(sb, p->min);
        gl_sb_str(sb, ", ");
        gl_sb_num(sb, p->max);
        gl_sb_str(sb, "]");
        break;
    case GL_PARAM_BOOL:
        gl_sb_str(sb, "0 (off) or 1 (on)");
        break;
    default:
        gl_sb_str(sb, "one of ");
        for (i = 0; i < p->n_names; i++) {
            if (i > 0) {
                gl_sb_str(sb, ", ");
            }
            gl_sb_uint(sb, i);
            gl_sb_str(sb, " ");
            gl_sb_str(sb, p->names[i]);
        }
        break;
    }
}

int gl_param_check(const gl_param_info *p, double value, gl_refusal *why)
{
    int integral = p->kind != GL_PARAM_REAL;
    gl_sb sb;
    /* !(a && b) rather than a chain of ||: a NaN fails every comparison and must fail here. */
    if (isfinite(value) && value >= p->min && value <= p->max &&
        (!integral || floor(value) == value)) {
        why->code = 0;
        why->reason[0] = '\0';
        return 0;
    }
    gl_sb_init(&sb, why->reason, sizeof why->reason);
    gl_sb_str(&sb, "invalid ");
    gl_sb_str(&sb, p->name);
    gl_sb_str(&sb, " = ");
    gl_sb_num(&sb, value);
    gl_sb_str(&sb, ": allowed ");
    allowed_text(&sb, p);
    why->code = GL_NACK_OUT_OF_RANGE;
    return GL_NACK_OUT_OF_RANGE;
}

/* ---- signals --------------------------------------------------------------------------- */

#define SIG(ID, NAME, UNIT, WIRE, SCALE, SIM) {ID, WIRE, SIM, SCALE, NAME, UNIT}
#define AXIS_SIGNALS(B, A)                                                                    \
    SIG(B + 0, A ".speed_demand", "rad/s", GL_WIRE_I32, 1e-6, 0),                             \
    SIG(B + 1, A ".gyro_rate", "rad/s", GL_WIRE_I32, 1e-6, 0),                                \
    SIG(B + 2, A ".speed_error", "rad/s", GL_WIRE_I32, 1e-6, 0),                              \
    SIG(B + 3, A ".torque_command", "Nm", GL_WIRE_I16, 1e-3, 0),                              \
    SIG(B + 4, A ".torque_feedback", "Nm", GL_WIRE_I16, 1e-3, 0),                             \
    SIG(B + 5, A ".encoder_position", "rad", GL_WIRE_I32, 1e-7, 0),                           \
    SIG(B + 6, A ".position_demand", "rad", GL_WIRE_I32, 1e-7, 0),                            \
    SIG(B + 7, A ".boresight_error", "rad", GL_WIRE_I32, 1e-7, 0),                            \
    SIG(B + 8, A ".p_term", "Nm", GL_WIRE_I16, 1e-3, 0),                                      \
    SIG(B + 9, A ".i_term", "Nm", GL_WIRE_I16, 1e-3, 0),                                      \
    SIG(B + 10, A ".d_term", "Nm", GL_WIRE_I16, 1e-3, 0),                                     \
    SIG(B + 11, A ".saturation", "-", GL_WIRE_U8, 1.0, 0),                                    \
    SIG(B + 12, A ".true_rate", "rad/s", GL_WIRE_I32, 1e-6, 1),                               \
    SIG(B + 13, A ".base_rate", "rad/s", GL_WIRE_I32, 1e-6, 1),                               \
    SIG(B + 14, A ".mode", "-", GL_WIRE_U8, 1.0, 0),                                          \
    SIG(B + 15, A ".disturbance_estimate", "Nm", GL_WIRE_I16, 1e-3, 0)

const gl_signal_info gl_signal_table[GL_SIGNAL_COUNT] = {
    AXIS_SIGNALS(0, "traverse"), AXIS_SIGNALS(32, "elevation"),
    SIG(64, "sweep_frequency", "Hz", GL_WIRE_U16, 0.01, 0),
    SIG(65, "gyro_period", "s", GL_WIRE_U16, 1e-7, 0)};

const gl_signal_info *gl_signal_find(uint8_t id)
{
    /* Ids are three dense blocks: 0..15, 32..47, 64..65 (table order). */
    if (id < GL_AXIS_SIGNALS) {
        return &gl_signal_table[id];
    }
    if (id >= GL_ELEVATION_SIGNAL_BASE && id < GL_ELEVATION_SIGNAL_BASE + GL_AXIS_SIGNALS) {
        return &gl_signal_table[id - GL_ELEVATION_SIGNAL_BASE + GL_AXIS_SIGNALS];
    }
    if (id == GL_SIG_SWEEP_FREQUENCY || id == GL_SIG_GYRO_PERIOD) {
        return &gl_signal_table[2 * GL_AXIS_SIGNALS + (id - GL_GLOBAL_SIGNAL_BASE)];
    }
    return NULL;
}

size_t gl_wire_size(uint8_t wire)
{
    switch (wire) {
    case GL_WIRE_U8:
        return 1;
    case GL_WIRE_I16:
    case GL_WIRE_U16:
        return 2;
    default:
        return 4;
    }
}

static double clamp(double q, double lo, double hi)
{
    return q < lo ? lo : (q > hi ? hi : q);
}

void gl_signal_encode(const gl_signal_info *info, double value, uint8_t *out)
{
    double v = isnan(value) ? 0.0 : value;
    /* Divide (not multiply by 1/scale) and round half away from zero: SignalInfo::encode. */
    double q = round(v / info->scale);
    gl_writer w;
    gl_w_init(&w, out, 4);
    switch (info->wire) {
    case GL_WIRE_U8:
        gl_w_u8(&w, (uint8_t)clamp(q, 0.0, 255.0));
        break;
    case GL_WIRE_I16:
        gl_w_u16(&w, (uint16_t)(int16_t)clamp(q, -32768.0, 32767.0));
        break;
    case GL_WIRE_U16:
        gl_w_u16(&w, (uint16_t)clamp(q, 0.0, 65535.0));
        break;
    case GL_WIRE_I32:
        gl_w_u32(&w, (uint32_t)(int32_t)clamp(q, -2147483648.0, 2147483647.0));
        break;
    default:
        gl_w_f32(&w, (float)v);
        break;
    }
}

/* ---- budget ---------------------------------------------------------------------------- */

void gl_frame_budget(uint16_t divider, const uint8_t *ids, size_t n, uint32_t baud,
                     gl_budget *out)
{
    uint32_t d = divider == 0 ? 1u : divider;
    size_t samples = 0;
    size_t body;
    size_t i;

    out->capacity_per_frame = (uint32_t)((uint64_t)baud * d / 10000u);
    out->reserve_per_frame = GL_RESERVE_PER_MS * d;
    if (n == 0) {
        out->bytes_per_frame = 0;
        out->fits = 1;
        return;
    }
    for (i = 0; i < n; i++) {
        const gl_signal_info *s = gl_signal_find(ids[i]);
        if (s != NULL) {
            samples += gl_wire_size(s->wire);
        }
    }
    body = GL_HEADER_LEN + GL_TELEMETRY_HEADER + samples + GL_CRC_LEN;
    out->bytes_per_frame = (uint32_t)(GL_COBS_MAX(body) + 1);
    out->fits = out->bytes_per_frame + out->reserve_per_frame <= out->capacity_per_frame;
}
