/*
 * gl_params.c — the const tables of docs/protocol.md: the parameter table of §6 (ids, names,
 * units, kinds, ranges as in src/link/params.rs, plus the kit's default values) with
 * ParamInfo::check, the signal catalogue of §5 with its packing (round to nearest, clamp,
 * NaN as 0, as SignalInfo::encode), and the test-channel budget of §1 (frame_budget).
 * Everything here lives in flash; nothing is mutable. One axis block serves both axes and the
 * names sit in packed strings, so the tables cost ~0.9 KB rather than ~3.5 KB.
 */
#include "gl_wire.h"

#include "gl_build.h"
#include "gl_math.h"

#include <math.h>
#include <string.h>

/* ---- parameters ------------------------------------------------------------------------ */

#define PI_D 3.141592653589793

/* One axis block serves both axes (ids 0x0100 + k and 0x0200 + k): names without the axis,
 * which gl_sb_param_name puts in front; the host's descriptions stay on the host. The kit
 * starts with an integer PI (structure PI, lambda -1) because that is what its default
 * sections (one Tustin integrator) realize: status bit 7 is then clear until a realization
 * parameter changes. The defaults that differ between the axes (the thesis's
 * simulation-optimal gains, the actuators' torque limits) are in ELEVATION_DEFAULTS. */
#define REAL GL_PARAM_REAL
#define INT GL_PARAM_INTEGER
#define ENUM GL_PARAM_ENUM
#define BOOL GL_PARAM_BOOL
/* The numbers of the table, each once (an entry holds their indices). */
enum {
    V0, V1, V2, V3, V5, V7, V10, V20, V30, V50, V100, V500, V1000, VM1, V1E4, V001, VPI, VMPI,
    VKP, VKI, VTORQUE, VKP_E, VKI_E, VTORQUE_E
};
const double gl_param_values[] = {0.0,    1.0,    2.0,    3.0,     5.0,     7.0,    10.0,
                                  20.0,   30.0,   50.0,   100.0,   500.0,   1000.0, -1.0,
                                  1e-4,   0.01,   PI_D,   -PI_D,   0.6395,  19.6296, 18.75,
                                  0.4141, 14.5674, 6.25};
/* Names and units packed in one string each (gli_nth), the entries holding indices. */
static const char PARAM_NAMES[] =
    "controller_structure\0"
    "kp\0"
    "ki\0"
    "kd\0"
    "lambda\0"
    "mu\0"
    "realization\0"
    "approximation_order\0"
    "ora_low_hz\0"
    "ora_high_hz\0"
    "torque_limit\0"
    "speed_limit\0"
    "accel_limit\0"
    "position_kp\0"
    "position_min\0"
    "position_max\0"
    "anti_windup\0"
    "speed_feedforward\0"
    "position_feedback";
static const char PARAM_UNITS[] = "-\0" "Nm/(rad/s)\0" "s^lambda\0" "Nm s^(1+mu)/rad\0"
                                  "Hz\0" "Nm\0" "rad/s\0" "rad/s^2\0" "1/s\0" "rad";
enum { U_NONE, U_KP, U_KI, U_KD, U_HZ, U_NM, U_RAD_S, U_RAD_S2, U_PER_S, U_RAD };
#define P(K, UNIT, KIND, MIN, MAX, DEF) {K, KIND, MIN, MAX, DEF, UNIT}
const gl_param_info gl_param_table[GL_AXIS_PARAMS] = {
    P(0x00, U_NONE, ENUM, V0, V3, V0),
    P(0x01, U_KP, REAL, V0, V10, VKP),
    P(0x02, U_KI, REAL, V0, V1000, VKI),
    P(0x03, U_KD, REAL, V0, V10, V0),
    P(0x04, U_NONE, REAL, VM1, V0, VM1),
    P(0x05, U_NONE, REAL, V0, V1, V1),
    P(0x06, U_NONE, ENUM, V0, V7, V0),
    P(0x07, U_NONE, INT, V1, V20, V5),
    P(0x08, U_HZ, REAL, V1E4, V100, V001),
    P(0x09, U_HZ, REAL, V1, V500, V500),
    P(0x0a, U_NM, REAL, V0, V30, VTORQUE),
    P(0x0b, U_RAD_S, REAL, V0, V10, V2),
    P(0x0c, U_RAD_S2, REAL, V0, V1000, V50),
    P(0x0d, U_PER_S, REAL, V0, V100, V5),
    P(0x0e, U_RAD, REAL, VMPI, VPI, VMPI),
    P(0x0f, U_RAD, REAL, VMPI, VPI, VPI),
    P(0x10, U_NONE, BOOL, V0, V1, V1),
    P(0x11, U_NONE, REAL, V0, V2, V1),
    P(0x12, U_NONE, ENUM, V0, V1, V1)};

/* The elevation's own defaults (the table holds the traverse's). */
static const uint8_t ELEVATION_DEFAULTS[][2] = {
    {GL_P_KP, VKP_E}, {GL_P_KI, VKI_E}, {GL_P_TORQUE_LIMIT, VTORQUE_E}};

static const char *const AXIS_NAMES[GL_AXES] = {"traverse.", "elevation."};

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
    return i < 0 ? NULL : &gl_param_table[i % GL_AXIS_PARAMS];
}

uint16_t gl_param_id(int index)
{
    return GL_PARAM_ID(index / GL_AXIS_PARAMS, index % GL_AXIS_PARAMS);
}

double gl_param_default(uint16_t id)
{
    const gl_param_info *p = gl_param_find(id);
    size_t i;
    if (p == NULL) {
        return NAN;
    }
    if ((id >> 8) == 2) {
        for (i = 0; i < sizeof ELEVATION_DEFAULTS / sizeof ELEVATION_DEFAULTS[0]; i++) {
            if (ELEVATION_DEFAULTS[i][0] == p->k) {
                return gl_param_values[ELEVATION_DEFAULTS[i][1]];
            }
        }
    }
    return gl_param_values[p->default_index];
}

const char *gl_param_base_name(uint16_t id)
{
    const gl_param_info *p = gl_param_find(id);
    return p == NULL ? "?" : gli_nth(PARAM_NAMES, p->k);
}

void gl_sb_param_name(gl_sb *sb, uint16_t id)
{
    const gl_param_info *p = gl_param_find(id);
    if (p == NULL) {
        gl_sb_str(sb, "?");
        return;
    }
    gl_sb_str(sb, AXIS_NAMES[(id >> 8) - 1]);
    gl_sb_str(sb, gli_nth(PARAM_NAMES, p->k));
}

int gl_param_is_realization(uint16_t id)
{
    unsigned k = id & 0xFFu;
    return gl_param_index(id) >= 0 &&
           (k == GL_P_CONTROLLER_STRUCTURE || k == GL_P_LAMBDA || k == GL_P_MU ||
            k == GL_P_REALIZATION || k == GL_P_APPROXIMATION_ORDER || k == GL_P_ORA_LOW_HZ ||
            k == GL_P_ORA_HIGH_HZ);
}

int gl_param_check(uint16_t id, double value, gl_refusal *why)
{
    const gl_param_info *p = gl_param_find(id);
    gl_sb sb;
    if (p == NULL) {
        return gl_refusef(why, GL_NACK_UNKNOWN_PARAM, "no parameter with id %x", (unsigned)id);
    }
    /* !(a && b) rather than a chain of ||: a NaN fails every comparison and must fail here. */
    double min = gl_param_values[p->min_index], max = gl_param_values[p->max_index];
    if (gli_finite(value) && value >= min && value <= max &&
        (p->kind == GL_PARAM_REAL || gli_floor(value) == value)) {
        why->code = 0;
        why->reason[0] = '\0';
        return 0;
    }
    /* What is allowed, worded as ParamInfo::check does. */
    gl_sb_init(&sb, why->reason, sizeof why->reason);
    gl_sb_fmt(&sb, "invalid %p = %n: allowed ", (unsigned)id, value);
    switch (p->kind) {
    case GL_PARAM_REAL:
        gl_sb_fmt(&sb, "a finite number in [%n, %n] %s", min, max, gli_nth(PARAM_UNITS, p->unit));
        break;
    case GL_PARAM_BOOL:
        gl_sb_str(&sb, "0 (off) or 1 (on)");
        break;
    default: /* integer and enum (the enum's value names are the host's, ParamInfo) */
        gl_sb_fmt(&sb, "an integer in [%n, %n]", min, max);
        break;
    }
    why->code = GL_NACK_OUT_OF_RANGE;
    return GL_NACK_OUT_OF_RANGE;
}

/* ---- signals --------------------------------------------------------------------------- */

/* One axis block for both axes (ids k and 32 + k; names without the axis), then the two
 * global signals. */
const double gl_signal_scales[5] = {1e-6, 1e-3, 1e-7, 1.0, 0.01};
enum { S_1E6, S_1E3, S_1E7, S_1, S_1E2 };

/* Names packed in one string (gli_nth, by table index); the units are the host's. */
static const char SIGNAL_NAMES[] =
    "speed_demand\0"
    "gyro_rate\0"
    "speed_error\0"
    "torque_command\0"
    "torque_feedback\0"
    "encoder_position\0"
    "position_demand\0"
    "boresight_error\0"
    "p_term\0"
    "i_term\0"
    "d_term\0"
    "saturation\0"
    "true_rate\0"
    "base_rate\0"
    "mode\0"
    "disturbance_estimate\0"
    "sweep_frequency\0"
    "gyro_period";
#define SIG(OFF, WIRE, SCALE, SIM) {OFF, WIRE, SIM, SCALE}
const gl_signal_info gl_signal_table[GL_SIGNAL_ENTRIES] = {
    SIG(0, GL_WIRE_I32, S_1E6, 0),
    SIG(1, GL_WIRE_I32, S_1E6, 0),
    SIG(2, GL_WIRE_I32, S_1E6, 0),
    SIG(3, GL_WIRE_I16, S_1E3, 0),
    SIG(4, GL_WIRE_I16, S_1E3, 0),
    SIG(5, GL_WIRE_I32, S_1E7, 0),
    SIG(6, GL_WIRE_I32, S_1E7, 0),
    SIG(7, GL_WIRE_I32, S_1E7, 0),
    SIG(8, GL_WIRE_I16, S_1E3, 0),
    SIG(9, GL_WIRE_I16, S_1E3, 0),
    SIG(10, GL_WIRE_I16, S_1E3, 0),
    SIG(11, GL_WIRE_U8, S_1, 0),
    SIG(12, GL_WIRE_I32, S_1E6, 1),
    SIG(13, GL_WIRE_I32, S_1E6, 1),
    SIG(14, GL_WIRE_U8, S_1, 0),
    SIG(15, GL_WIRE_I16, S_1E3, 0),
    SIG(64, GL_WIRE_U16, S_1E2, 0),
    SIG(65, GL_WIRE_U16, S_1E7, 0)};

const gl_signal_info *gl_signal_find(uint8_t id)
{
    /* Ids are three dense blocks: 0..15, 32..47, 64..65. */
    if (id < GL_AXIS_SIGNALS) {
        return &gl_signal_table[id];
    }
    if (id >= GL_ELEVATION_SIGNAL_BASE && id < GL_ELEVATION_SIGNAL_BASE + GL_AXIS_SIGNALS) {
        return &gl_signal_table[id - GL_ELEVATION_SIGNAL_BASE];
    }
    if (id == GL_SIG_SWEEP_FREQUENCY || id == GL_SIG_GYRO_PERIOD) {
        return &gl_signal_table[GL_AXIS_SIGNALS + (id - GL_GLOBAL_SIGNAL_BASE)];
    }
    return NULL;
}

void gl_sb_signal_name(gl_sb *sb, uint8_t id)
{
    const gl_signal_info *s = gl_signal_find(id);
    if (s == NULL) {
        gl_sb_str(sb, "?");
        return;
    }
    if (id < GL_GLOBAL_SIGNAL_BASE) {
        gl_sb_str(sb, AXIS_NAMES[id >= GL_ELEVATION_SIGNAL_BASE]);
    }
    gl_sb_str(sb, gli_nth(SIGNAL_NAMES, (unsigned)(s - gl_signal_table)));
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

/* The integer wire types' ranges, by enum gl_wire_type (f32 is not clamped). */
static const double WIRE_RANGE[4][2] = {
    {0.0, 255.0}, {-32768.0, 32767.0}, {0.0, 65535.0}, {-2147483648.0, 2147483647.0}};

void gl_signal_encode(const gl_signal_info *info, double value, uint8_t *out)
{
    double v = gli_isnan(value) ? 0.0 : value;
    uint32_t bits;
    size_t i, n = gl_wire_size(info->wire);
    if (info->wire == GL_WIRE_F32) {
        float f = (float)v;
        memcpy(&bits, &f, sizeof bits);
    } else {
        /* Divide (not multiply by 1/scale) and round half away from zero: SignalInfo::encode;
         * clamped to the type, then its two's complement bytes. */
        const double *r = WIRE_RANGE[info->wire];
        double q = gli_round(v / gl_signal_scales[info->scale_index]);
        q = q < r[0] ? r[0] : (q > r[1] ? r[1] : q);
        bits = (uint32_t)(int32_t)q;
    }
    for (i = 0; i < n; i++) {
        out[i] = (uint8_t)(bits >> (8u * i));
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

    /* floor(baud d / 10000) without a 64-bit division (none is linked for it) */
    out->capacity_per_frame =
        (uint32_t)((uint64_t)(baud / 10000u) * d + (baud % 10000u) * d / 10000u);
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
