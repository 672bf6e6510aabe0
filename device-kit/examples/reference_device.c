/*
 * reference_device.c — the device kit's reference firmware, for a Linux host: a two-axis
 * servo unit built on the kit (gimbal_link.h) and the reference plant (plant.h), served on a
 * pseudo-terminal exactly as `gimbal-bench device --pty` serves the simulator: it prints
 * `pty: /dev/pts/N` on stdout, then runs a real-time 1 kHz loop until SIGINT/SIGTERM.
 *
 *   build/reference-device [--inertia KGM2] [--elevation-inertia KGM2] [--delay S]
 *                          [--resonance HZ,ZETA[,ANTI_HZ,ANTI_ZETA]|none]
 *                          [--torque-loop HZ,ZETA|none] [--torque-limit NM]
 *                          [--gyro-noise RAD_S] [--seed N]
 *   gimbal-bench record --port /dev/pts/N --duration 10 --out sessions/kit-1
 *
 * What the firmware part does (the kit does the protocol): modes off / torque / speed /
 * position per axis (track is refused: no video tracker), demands checked against the
 * limits, step / ramp / sine generators, the speed loop through the kit's speed path (the
 * uploaded sections), a proportional position loop on the integrated gyro angle (or the
 * encoder, parameter position_feedback) through the speed limiter, the excitations the kit
 * plays, zero torque on e-stop and watchdog, and the controller parameters refused as the
 * host's controller model refuses them (it boots as a PI^lambda at lambda = -1). The plant is
 * a host model in its linear part (plant.h): --delay is a model file's delay_s, the shipped
 * models' torque loop (250 Hz, zeta 0.7) included. Capabilities: sweep, fractional,
 * multisine and second-order sections (bits 0, 1, 7, 9).
 *
 * Built a second time as build/reference-device-broken with the kit compiled with
 * -DGL_BREAK_RULE=watchdog: identical except that its watchdog trips after 500 ms instead of
 * 250, so a conformance suite can be shown to fail exactly that check.
 */
#include "gimbal_link.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#ifdef GL_HAVE_PLANT
#include "plant.h"
#else
/* Without examples/plant.h: a rigid body 1/(J s) without delay, mode, torque loop or noise. */
typedef struct gl_plant_config {
    double J, delay_s, res_hz, res_zeta, anti_hz, anti_zeta, tl_hz, tl_zeta;
} gl_plant_config;
typedef struct gl_plant {
    double J, rate, angle, torque;
} gl_plant;
static int gl_plant_init(gl_plant *p, const gl_plant_config *c)
{
    p->J = c->J;
    p->rate = p->angle = p->torque = 0.0;
    return 0;
}
static void gl_plant_set_noise(gl_plant *p, double sigma, uint64_t seed)
{
    (void)p;
    (void)sigma;
    (void)seed;
}
static double gl_plant_step(gl_plant *p, double torque_nm)
{
    p->angle += p->rate * GL_TS_S + 0.5 * torque_nm / p->J * GL_TS_S * GL_TS_S;
    p->rate += torque_nm / p->J * GL_TS_S;
    p->torque = torque_nm;
    return p->rate;
}
static double gl_plant_angle(const gl_plant *p)
{
    return p->angle;
}
static double gl_plant_torque(const gl_plant *p)
{
    return p->torque;
}
#define GL_PLANT_MAX_DELAY_TICKS 64
#define GL_PLANT_TORQUE_LOOP_HZ 0.0
#define GL_PLANT_TORQUE_LOOP_ZETA 0.0
#endif

#define FIRMWARE "gimbal-link reference 1.0"
#define PI_D 3.141592653589793

/* ---- options --------------------------------------------------------------------------- */

typedef struct options {
    double inertia[GL_AXES];
    int elevation_given;
    double delay_s;
    double res_hz, res_zeta;   /* res_hz 0: no structural mode */
    double anti_hz, anti_zeta; /* anti_hz 0: a resonance without anti-resonance */
    double tl_hz, tl_zeta;     /* tl_hz 0: no torque loop */
    double torque_limit;   /* 0: the table's defaults */
    double gyro_noise;
    unsigned long long seed;
} options;

/* One line naming the option and what is allowed, then exit status 2. */
static void bad_option(const char *option, const char *value, const char *allowed)
{
    fprintf(stderr, "reference-device: invalid %s%s%s: allowed %s\n", option,
            value != NULL ? " " : "", value != NULL ? value : "", allowed);
    exit(2);
}

static double number(const char *option, const char *text, double lo, double hi, int lo_open,
                     const char *allowed)
{
    char *end = NULL;
    double v;
    errno = 0;
    v = strtod(text, &end);
    if (end == text || *end != '\0' || errno != 0 || !isfinite(v) || v > hi ||
        (lo_open ? v <= lo : v < lo)) {
        bad_option(option, text, allowed);
    }
    return v;
}

/* HZ,ZETA pairs (at most max_pairs) within (0, hz_max] x (0, zeta_max], or none (0 pairs);
 * out gets hz, zeta, hz, zeta, ... (0 where not given). */
static void hz_zeta(const char *opt, const char *val, int max_pairs, double hz_max,
                    double zeta_max, const char *allowed, double *out)
{
    char text[128];
    char *item;
    int n = 0;
    memset(out, 0, 2 * (size_t)max_pairs * sizeof out[0]);
    if (strcmp(val, "none") == 0) {
        return;
    }
    if (strlen(val) >= sizeof text) {
        bad_option(opt, val, allowed);
    }
    strcpy(text, val);
    for (item = strtok(text, ","); item != NULL; item = strtok(NULL, ",")) {
        if (n >= 2 * max_pairs) {
            bad_option(opt, val, allowed);
        }
        out[n] = number(opt, item, 0.0, n % 2 == 0 ? hz_max : zeta_max, 1, allowed);
        n++;
    }
    if (n == 0 || n % 2 != 0) {
        bad_option(opt, val, allowed);
    }
}

static void usage(FILE *to)
{
    fprintf(to, "usage: reference-device [--inertia KGM2] [--elevation-inertia KGM2] "
                "[--delay S] [--resonance HZ,ZETA[,ANTI_HZ,ANTI_ZETA]|none] "
                "[--torque-loop HZ,ZETA|none] [--torque-limit NM] [--gyro-noise RAD_S] "
                "[--seed N]\n"
                "  --delay S: a model file's delay_s, the torque loop's 2 zeta / omega "
                "included\n");
}

static void parse_options(int argc, char **argv, options *o)
{
    int i;
    o->inertia[GL_TRAVERSE] = 0.0567; /* the thesis's traverse axis (assets/models) */
    o->elevation_given = 0;
    o->delay_s = 0.005902;
    o->res_hz = 0.0;
    o->res_zeta = 0.0;
    o->anti_hz = 0.0;
    o->anti_zeta = 0.0;
    o->tl_hz = GL_PLANT_TORQUE_LOOP_HZ; /* the shipped models' current loop */
    o->tl_zeta = GL_PLANT_TORQUE_LOOP_ZETA;
    o->torque_limit = 0.0;
    o->gyro_noise = 0.0;
    o->seed = 1;
    for (i = 1; i < argc; i++) {
        const char *opt = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(opt, "--help") == 0 || strcmp(opt, "-h") == 0) {
            usage(stdout);
            exit(0);
        }
        if (strncmp(opt, "--", 2) != 0) {
            bad_option("argument", opt, "the options --inertia, --elevation-inertia, --delay, "
                                        "--resonance, --torque-loop, --torque-limit, --gyro-noise, "
                                        "--seed");
        }
        if (val == NULL) {
            bad_option(opt, NULL, "a value after it");
        }
        i++;
        if (strcmp(opt, "--inertia") == 0) {
            o->inertia[GL_TRAVERSE] =
                number(opt, val, 0.0, 1000.0, 1, "a finite inertia in (0, 1000] kg m^2");
        } else if (strcmp(opt, "--elevation-inertia") == 0) {
            o->inertia[GL_ELEVATION] =
                number(opt, val, 0.0, 1000.0, 1, "a finite inertia in (0, 1000] kg m^2");
            o->elevation_given = 1;
        } else if (strcmp(opt, "--delay") == 0) {
            o->delay_s = number(opt, val, 0.0, GL_PLANT_MAX_DELAY_TICKS * GL_TS_S, 0,
                                "a delay in [0, 0.064] s");
        } else if (strcmp(opt, "--resonance") == 0) {
            double v[4];
            hz_zeta(opt, val, 2, 999.999, 1.0,
                    "HZ,ZETA[,ANTI_HZ,ANTI_ZETA] with HZ in (0, 1000) and ZETA in (0, 1], "
                    "or none",
                    v);
            o->res_hz = v[0];
            o->res_zeta = v[1];
            o->anti_hz = v[2];
            o->anti_zeta = v[3];
        } else if (strcmp(opt, "--torque-loop") == 0) {
            double v[2];
            hz_zeta(opt, val, 1, 2000.0, 2.0,
                    "HZ,ZETA with HZ in (0, 2000] and ZETA in (0, 2], or none", v);
            o->tl_hz = v[0];
            o->tl_zeta = v[1];
        } else if (strcmp(opt, "--torque-limit") == 0) {
            o->torque_limit = number(opt, val, 0.0, 30.0, 1, "a torque in (0, 30] Nm");
        } else if (strcmp(opt, "--gyro-noise") == 0) {
            o->gyro_noise = number(opt, val, 0.0, 1.0, 0, "a standard deviation in [0, 1] rad/s");
        } else if (strcmp(opt, "--seed") == 0) {
            char *end = NULL;
            errno = 0;
            o->seed = strtoull(val, &end, 10);
            if (end == val || *end != '\0' || errno != 0 || val[0] == '-') {
                bad_option(opt, val, "a whole number in [0, 18446744073709551615]");
            }
        } else {
            bad_option("option", opt,
                       "--inertia, --elevation-inertia, --delay, --resonance, --torque-loop, "
                       "--torque-limit, "
                       "--gyro-noise, --seed, --help");
        }
    }
    if (!o->elevation_given) {
        o->inertia[GL_ELEVATION] = o->inertia[GL_TRAVERSE] / 5.0;
    }
}

/* ---- the servo unit -------------------------------------------------------------------- */

typedef struct axis_unit {
    gl_plant plant;
    uint8_t mode;
    double demand;    /* Nm, rad/s or rad in the unit of the mode */
    double rate;      /* gyro rate at this tick (rad/s) */
    double encoder;   /* body angle at this tick (rad, unwrapped) */
    double prev_encoder;
    double gyro_angle; /* integrated gyro rate (rad) */
    uint8_t gen_kind;
    double gen_a, gen_b;
    uint32_t gen_t0; /* tick the generator started */
} axis_unit;

typedef struct unit {
    axis_unit axis[GL_AXES];
    int stabilized; /* rate feedback from the gyro (1) or the encoder (0) */
    uint32_t tick;
    int fd; /* pty master */
} unit;

static double wrap_pi(double a)
{
    a = fmod(a + PI_D, 2.0 * PI_D);
    if (a < 0.0) {
        a += 2.0 * PI_D;
    }
    return a - PI_D;
}

static double param(gl_device *dev, uint8_t axis, unsigned k)
{
    return gl_param(dev, GL_PARAM_ID(axis, k));
}

static double generator_offset(const axis_unit *ax, uint32_t tick)
{
    double t = (double)(tick - ax->gen_t0) * GL_TS_S;
    double lim;
    switch (ax->gen_kind) {
    case GL_GEN_STEP:
        return ax->gen_a;
    case GL_GEN_RAMP: /* slope a per second up to |b| */
        lim = fabs(ax->gen_b);
        return fmax(-lim, fmin(lim, ax->gen_a * t));
    case GL_GEN_SINE:
        return ax->gen_a * sin(2.0 * PI_D * ax->gen_b * t);
    default:
        return 0.0;
    }
}

static double measured_position(gl_device *dev, uint8_t a, const axis_unit *ax)
{
    return param(dev, a, GL_P_POSITION_FEEDBACK) != 0.0 ? wrap_pi(ax->gyro_angle)
                                                        : wrap_pi(ax->encoder);
}

/* One axis's 1 ms: sensors, the demand of the mode, the loops, the plant. */
static void axis_step(unit *u, gl_device *dev, uint8_t a, const gl_excitation_sample *ex,
                      gl_axis_signals *sig)
{
    axis_unit *ax = &u->axis[a];
    double encoder_rate = (ax->encoder - ax->prev_encoder) / GL_TS_S;
    double feedback = u->stabilized ? ax->rate : encoder_rate;
    double offset = generator_offset(ax, u->tick);
    double torque = 0.0;
    double position = measured_position(dev, a, ax);

    sig->status = 0;
    sig->v[GL_SIG_POSITION_DEMAND] = 0.0;
    switch (ax->mode) {
    case GL_MODE_TORQUE:
        torque = gl_torque_step(dev, a,
                                ax->demand + offset +
                                    (ex->playing && ex->loop == GL_LOOP_OPEN_TORQUE ? ex->value
                                                                                    : 0.0),
                                sig);
        break;
    case GL_MODE_SPEED:
        torque = gl_speed_step(dev, a,
                               ax->demand + offset +
                                   (ex->playing && ex->loop == GL_LOOP_CLOSED_SPEED ? ex->value
                                                                                    : 0.0),
                               feedback, sig);
        break;
    case GL_MODE_POSITION: {
        double target = wrap_pi(ax->demand + offset);
        double error = wrap_pi(target - position);
        sig->v[GL_SIG_POSITION_DEMAND] = target;
        /* P loop; the speed path's limiter bounds the speed it asks for. */
        torque = gl_speed_step(dev, a, param(dev, a, GL_P_POSITION_KP) * error, feedback, sig);
        break;
    }
    default:
        torque = gl_axis_off(dev, a, feedback, sig);
        break;
    }
    if (ax->mode != GL_MODE_OFF) {
        sig->status |= GL_ST_AXIS_ENABLED;
    }
    if (ax->gen_kind != GL_GEN_OFF) {
        sig->status |= GL_ST_GENERATOR_ACTIVE;
    }
    if (position <= param(dev, a, GL_P_POSITION_MIN) || position >= param(dev, a, GL_P_POSITION_MAX)) {
        sig->status |= GL_ST_POSITION_LIMIT;
    }
    sig->v[GL_SIG_GYRO_RATE] = ax->rate;

    sig->v[GL_SIG_ENCODER_POSITION] = wrap_pi(ax->encoder);
    sig->v[GL_SIG_MODE] = ax->mode;
    if (ax->mode == GL_MODE_OFF || ax->mode == GL_MODE_TORQUE) {
        sig->v[GL_SIG_SPEED_DEMAND] = 0.0;
        sig->v[GL_SIG_SPEED_ERROR] = 0.0;
    }

    /* The plant holds this torque over the tick; its sensors at the next tick. */
    ax->prev_encoder = ax->encoder;
    ax->rate = gl_plant_step(&ax->plant, torque);
    ax->encoder = gl_plant_angle(&ax->plant);
    ax->gyro_angle += ax->rate * GL_TS_S;
    /* as the simulator: the torque the motor applies at the end of the tick */
    sig->v[GL_SIG_TORQUE_FEEDBACK] = gl_plant_torque(&ax->plant);
}

static void control(void *ctx, gl_device *dev, const gl_tick_input *in, gl_signals *sig)
{
    unit *u = ctx;
    uint8_t a;
    for (a = 0; a < GL_AXES; a++) {
        axis_step(u, dev, a, &in->excitation[a], &sig->axis[a]);
    }
    sig->gyro_period = GL_TS_S;
    u->tick++;
}

/* ---- hooks ----------------------------------------------------------------------------- */

static gl_device dev;

static void enter_mode(unit *u, uint8_t a, uint8_t mode)
{
    axis_unit *ax = &u->axis[a];
    if (mode == ax->mode) {
        return;
    }
    /* As the simulator's axis: controller at rest, limiter from the measured rate, generator
     * off, the demand at the present position in position mode, else zero. */
    gl_axis_off(&dev, a, ax->rate, NULL);
    ax->mode = mode;
    ax->gen_kind = GL_GEN_OFF;
    ax->demand = mode == GL_MODE_POSITION ? measured_position(&dev, a, ax) : 0.0;
}

static size_t hook_write(void *ctx, const uint8_t *bytes, size_t n)
{
    unit *u = ctx;
    ssize_t k = write(u->fd, bytes, n);
    return k > 0 ? (size_t)k : 0; /* EAGAIN: the client is not reading; the kit keeps it */
}

static void hook_safe_stop(void *ctx)
{
    unit *u = ctx;
    uint8_t a;
    for (a = 0; a < GL_AXES; a++) {
        enter_mode(u, a, GL_MODE_OFF);
    }
}

static void hook_estop(void *ctx, int engaged)
{
    if (engaged) {
        hook_safe_stop(ctx);
    }
}

static int hook_set_mode(void *ctx, uint8_t axis, uint8_t mode, gl_refusal *why)
{
    (void)why;
    enter_mode(ctx, axis, mode);
    return 0;
}

static int hook_set_demand(void *ctx, uint8_t axis, double value, double *applied,
                           gl_refusal *why)
{
    unit *u = ctx;
    axis_unit *ax = &u->axis[axis];
    char text[GL_MAX_REASON + 1];
    gl_sb sb;
    double lim;
    const char *unit_name;
    gl_sb_init(&sb, text, sizeof text);
    gl_sb_str(&sb, "invalid demand = ");
    gl_sb_num(&sb, value);
    gl_sb_str(&sb, ": allowed ");
    switch (ax->mode) {
    case GL_MODE_TORQUE:
        lim = param(&dev, axis, GL_P_TORQUE_LIMIT);
        unit_name = "Nm";
        break;
    case GL_MODE_SPEED:
        lim = param(&dev, axis, GL_P_SPEED_LIMIT);
        unit_name = "rad/s";
        break;
    case GL_MODE_POSITION: {
        double lo = param(&dev, axis, GL_P_POSITION_MIN), hi = param(&dev, axis, GL_P_POSITION_MAX);
        if (value < lo || value > hi) {
            gl_sb_str(&sb, "a finite rad value within the travel limits [");
            gl_sb_num(&sb, lo);
            gl_sb_str(&sb, ", ");
            gl_sb_num(&sb, hi);
            gl_sb_str(&sb, "]");
            gl_refuse(why, GL_NACK_OUT_OF_RANGE, text);
            return GL_NACK_OUT_OF_RANGE;
        }
        ax->demand = value;
        *applied = value;
        return 0;
    }
    default:
        gl_sb_str(&sb, "no demand in mode off (choose torque, speed or position)");
        gl_refuse(why, GL_NACK_OUT_OF_RANGE, text);
        return GL_NACK_OUT_OF_RANGE;
    }
    if (fabs(value) > lim) {
        gl_sb_str(&sb, "a finite ");
        gl_sb_str(&sb, unit_name);
        gl_sb_str(&sb, " value in [-");
        gl_sb_num(&sb, lim);
        gl_sb_str(&sb, ", ");
        gl_sb_num(&sb, lim);
        gl_sb_str(&sb, "] in mode ");
        gl_sb_str(&sb, ax->mode == GL_MODE_TORQUE ? "torque" : "speed");
        gl_refuse(why, GL_NACK_OUT_OF_RANGE, text);
        return GL_NACK_OUT_OF_RANGE;
    }
    ax->demand = value;
    *applied = value;
    return 0;
}

static int hook_set_generator(void *ctx, uint8_t axis, uint8_t kind, double a, double b,
                              gl_refusal *why)
{
    unit *u = ctx;
    axis_unit *ax = &u->axis[axis];
    if (kind != GL_GEN_OFF && ax->mode == GL_MODE_OFF) {
        gl_refuse(why, GL_NACK_NOT_ALLOWED,
                  "the axis is off: choose torque, speed or position mode first");
        return GL_NACK_NOT_ALLOWED;
    }
    if (kind == GL_GEN_SINE && !(b > 0.0 && b < 500.0)) {
        gl_refuse(why, GL_NACK_OUT_OF_RANGE,
                  "invalid b: allowed a sine frequency in (0, 500) Hz (below Nyquist)");
        return GL_NACK_OUT_OF_RANGE;
    }
    ax->gen_kind = kind;
    ax->gen_a = a;
    ax->gen_b = b;
    ax->gen_t0 = u->tick;
    return 0;
}

static int hook_stabilization(void *ctx, int on, gl_refusal *why)
{
    unit *u = ctx;
    (void)why;
    u->stabilized = on;
    return 0;
}

/* The structure's name as the host writes it (control::Structure). */
static const char *structure_name(double s)
{
    static const char *const NAMES[] = {"PI", "PI^\xce\xbb", "PID", "PI^\xce\xbb" "D^\xce\xbc"};
    return NAMES[(int)s & 3];
}

/* "invalid FIELD = VALUE: allowed WHAT[STRUCTURE TAIL]", FopidParams::validate's words. */
static int controller_refusal(gl_refusal *why, const char *field, double value,
                              const char *what, double structure, const char *tail)
{
    char text[GL_MAX_REASON + 1];
    gl_sb sb;
    gl_sb_init(&sb, text, sizeof text);
    gl_sb_str(&sb, "invalid ");
    gl_sb_str(&sb, field);
    gl_sb_str(&sb, " = ");
    gl_sb_num(&sb, value);
    gl_sb_str(&sb, ": allowed ");
    gl_sb_str(&sb, what);
    if (tail != NULL) {
        gl_sb_str(&sb, structure_name(structure));
        gl_sb_str(&sb, tail);
    }
    gl_refuse(why, GL_NACK_OUT_OF_RANGE, text);
    return GL_NACK_OUT_OF_RANGE;
}

/*
 * SetParam of a controller parameter: what the host's controller model refuses (FopidParams::
 * validate, which the simulator applies): lambda exactly -1 for PI and PID and in (-2, 0)
 * otherwise, mu exactly 1 for PID and in (0, 2) for PI^lambda D^mu, kd 0 without a derivative
 * term. A new structure resets lambda, mu and kd as the simulator does
 * (sim::device::with_controller_param), so the host can send the structure first.
 */
static int hook_param(void *ctx, uint16_t id, double value, gl_refusal *why)
{
    uint8_t a = (uint8_t)((id >> 8) - 1u);
    unsigned k = id & 0xFFu;
    double structure = param(&dev, a, GL_P_CONTROLLER_STRUCTURE);
    double lambda = param(&dev, a, GL_P_LAMBDA), mu = param(&dev, a, GL_P_MU);
    double kd = param(&dev, a, GL_P_KD);
    int free_lambda, free_mu, derivative;
    (void)ctx;
    switch (k) {
    case GL_P_CONTROLLER_STRUCTURE:
        structure = value;
        break;
    case GL_P_LAMBDA:
        lambda = value;
        break;
    case GL_P_MU:
        mu = value;
        break;
    case GL_P_KD:
        kd = value;
        break;
    default:
        return 0;
    }
    free_lambda = structure == 1.0 || structure == 3.0;
    free_mu = structure == 3.0;
    derivative = structure >= 2.0;
    if (k == GL_P_CONTROLLER_STRUCTURE) {
        lambda = free_lambda ? lambda : -1.0;
        mu = derivative && !free_mu ? 1.0 : mu;
        kd = derivative ? kd : 0.0;
    }
    if (free_lambda && !(lambda > -2.0 && lambda < 0.0)) {
        return controller_refusal(why, "lambda", lambda,
                                  "a finite number in (-2, 0) (exponent of s: -0.9 is s^-0.9, "
                                  "a fractional integral)",
                                  structure, NULL);
    }
    if (!free_lambda && lambda != -1.0) {
        return controller_refusal(why, "lambda", lambda, "exactly -1 for structure ", structure,
                                  " (choose PI^\xce\xbb or PI^\xce\xbb" "D^\xce\xbc for a "
                                  "fractional integral)");
    }
    if (free_mu && !(mu > 0.0 && mu < 2.0)) {
        return controller_refusal(why, "mu", mu,
                                  "a finite number in (0, 2) (exponent of s: 0.5 is s^0.5, a "
                                  "fractional derivative)",
                                  structure, NULL);
    }
    if (derivative && !free_mu && mu != 1.0) {
        return controller_refusal(why, "mu", mu,
                                  "exactly 1 for structure PID (choose PI^\xce\xbb" "D^\xce\xbc "
                                  "for a fractional derivative)",
                                  structure, NULL);
    }
    if (!derivative && kd != 0.0) {
        return controller_refusal(why, "kd", kd, "0 for structure ", structure,
                                  " (no derivative term; choose PID or PI^\xce\xbb" "D^\xce\xbc)");
    }
    if (k == GL_P_CONTROLLER_STRUCTURE) {
        /* accepted: the kit stores the structure after this returns */
        gl_param_init(&dev, GL_PARAM_ID(a, GL_P_LAMBDA), lambda);
        gl_param_init(&dev, GL_PARAM_ID(a, GL_P_MU), mu);
        gl_param_init(&dev, GL_PARAM_ID(a, GL_P_KD), kd);
    }
    return 0;
}

static int hook_start_excitation(void *ctx, uint8_t axis, uint8_t loop, gl_refusal *why)
{
    unit *u = ctx;
    (void)why;
    enter_mode(u, axis, loop == GL_LOOP_OPEN_TORQUE ? GL_MODE_TORQUE : GL_MODE_SPEED);
    u->axis[axis].demand = 0.0;
    return 0;
}

static void hook_stop_excitation(void *ctx, uint8_t axis, int completed)
{
    unit *u = ctx;
    (void)completed;
    u->axis[axis].demand = 0.0; /* the axis stays in its mode with zero demand */
}

/* ---- the pseudo-terminal --------------------------------------------------------------- */

/* A pty pair in raw mode (8-bit clean, no echo or line editing), the master non-blocking.
 * The slave stays open for the life of the process so that the master never reads EIO
 * between clients (as src/link/pty.rs does). */
static int open_pty(char *path, size_t cap, int *slave)
{
    struct termios t;
    const char *name;
    int fd = posix_openpt(O_RDWR | O_NOCTTY);
    if (fd < 0 || grantpt(fd) != 0 || unlockpt(fd) != 0 || (name = ptsname(fd)) == NULL) {
        perror("reference-device: opening a pseudo-terminal");
        return -1;
    }
    strncpy(path, name, cap - 1);
    path[cap - 1] = '\0';
    *slave = open(path, O_RDWR | O_NOCTTY);
    if (*slave < 0 || tcgetattr(*slave, &t) != 0) {
        perror("reference-device: opening the pty slave");
        return -1;
    }
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
    t.c_cflag |= CS8;
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    if (tcsetattr(*slave, TCSANOW, &t) != 0 ||
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK) != 0) {
        perror("reference-device: raw mode");
        return -1;
    }
    return fd;
}

/* What the host sent since the last tick, at most what the kit's ring takes now. */
static void read_input(int fd)
{
    uint8_t buf[GL_RX_BUFFER];
    size_t room = gl_rx_room(&dev);
    ssize_t n;
    if (room == 0) {
        return;
    }
    n = read(fd, buf, room < sizeof buf ? room : sizeof buf);
    if (n > 0) {
        gl_rx_bytes(&dev, buf, (size_t)n);
    }
}

static volatile sig_atomic_t stop;

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

static void add_ns(struct timespec *t, long ns)
{
    t->tv_nsec += ns;
    while (t->tv_nsec >= 1000000000L) {
        t->tv_nsec -= 1000000000L;
        t->tv_sec++;
    }
}

static long ns_until(const struct timespec *t)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (long)(t->tv_sec - now.tv_sec) * 1000000000L + (t->tv_nsec - now.tv_nsec);
}

int main(int argc, char **argv)
{
    static unit u;
    options o;
    gl_hooks h;
    gl_identity id;
    char path[128];
    int slave = -1;
    struct timespec next;
    struct sigaction sa;
    uint8_t a;

    parse_options(argc, argv, &o);
    memset(&u, 0, sizeof u);
    u.stabilized = 1;
    for (a = 0; a < GL_AXES; a++) {
        gl_plant_config pc;
        pc.J = o.inertia[a];
        pc.delay_s = o.delay_s;
        pc.res_hz = o.res_hz;
        pc.res_zeta = o.res_zeta;
        pc.anti_hz = o.anti_hz;
        pc.anti_zeta = o.anti_zeta;
        pc.tl_hz = o.tl_hz;
        pc.tl_zeta = o.tl_zeta;
        if (gl_plant_init(&u.axis[a].plant, &pc) != 0) {
            bad_option("plant", NULL, "--inertia > 0, --delay in [0, 0.064] s, --resonance and "
                                      "--torque-loop HZ,ZETA with HZ > 0 and ZETA > 0");
        }
        gl_plant_set_noise(&u.axis[a].plant, o.gyro_noise, o.gyro_noise > 0.0 ? o.seed + a : 0);
    }

    memset(&h, 0, sizeof h);
    h.ctx = &u;
    h.write = hook_write;
    h.watchdog_trip = hook_safe_stop;
    h.control = control;
    h.set_mode = hook_set_mode;
    h.set_demand = hook_set_demand;
    h.set_generator = hook_set_generator;
    h.estop = hook_estop;
    h.stabilization = hook_stabilization;
    h.param = hook_param;
    h.start_excitation = hook_start_excitation;
    h.stop_excitation = hook_stop_excitation;
    id.firmware = FIRMWARE;
    id.capabilities = GL_CAP_FRACTIONAL; /* it runs the uploaded fractional controllers */
    id.baud = GL_DEFAULT_BAUD;
    if (gl_init(&dev, &id, &h) != 0) {
        fprintf(stderr, "reference-device: gl_init refused the hooks\n");
        return 1;
    }
    for (a = 0; a < GL_AXES; a++) {
        /* A PI^lambda at lambda = -1: what the kit's boot section (one Tustin integrator)
         * realizes, and lambda can be moved without changing the structure first. */
        gl_param_init(&dev, GL_PARAM_ID(a, GL_P_CONTROLLER_STRUCTURE), 1.0);
    }
    if (o.torque_limit > 0.0) {
        for (a = 0; a < GL_AXES; a++) {
            gl_param_init(&dev, GL_PARAM_ID(a, GL_P_TORQUE_LIMIT), o.torque_limit);
        }
    }

    u.fd = open_pty(path, sizeof path, &slave);
    if (u.fd < 0) {
        return 1;
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    printf("pty: %s\n", path);
    fflush(stdout);

    clock_gettime(CLOCK_MONOTONIC, &next);
    while (!stop) {
        add_ns(&next, 1000000L);
        /* The multisine's preparation runs in the slack before the tick. */
        while (ns_until(&next) > 300000L && gl_idle(&dev, 2000)) {
        }
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR && !stop) {
        }
        /* Input that arrived meanwhile is handled before the tick, also when it runs late. */
        read_input(u.fd);
        gl_tick(&dev);
        if (ns_until(&next) < -100000000L) {
            /* After a long stall (debugger, loaded machine) do not burst to catch up. */
            clock_gettime(CLOCK_MONOTONIC, &next);
        }
    }
    close(u.fd);
    close(slave);
    return 0;
}
