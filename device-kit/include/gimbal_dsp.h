/*
 * gimbal_dsp.h — the numerics of the gimbal-bench device kit: what a servo unit's firmware
 * runs every 1 kHz tick when it speaks docs/protocol.md.
 *
 *   1. Excitations (src/gl_excite.c): the stepped sine of StartSweep and the Schroeder
 *      multisine of StartMultisine, checked as the host's plans are (SweepPlan::validate_for,
 *      MultisinePlan::validate_for) and played sample for sample as the host's schedules
 *      (SweepSchedule::value_at_sample, MultisineSchedule::value_at_sample).
 *   2. Second-order sections (src/gl_sos.c): the check of protocol.md "Second-order sections",
 *      the TDF-II cascade of lti::SosFilter, the speed controller of control::Fopid running
 *      uploaded sections (clamp anti-windup, bumpless changes) and the filter chain of
 *      shaping::FilterChain::set_sections.
 *   3. The speed path (src/gl_speed.c): speed limiter -> error -> controller (previous tick's
 *      saturation flag) -> chain -> torque saturation, as sim::axis::AxisServo::tick.
 *
 * C99, no heap, no stdio; only <stdint.h> <stddef.h> <stdbool.h> <string.h> <math.h>. Every
 * buffer has a compile-time size. The only file-scope state of the module is the multisine
 * store (one per unit, see "Multisine" below); everything else lives in the objects given.
 *
 * ---------------------------------------------------------------------------------------------
 * Precision: GL_REAL
 * ---------------------------------------------------------------------------------------------
 * gl_real is double by default; -DGL_REAL_FLOAT makes it float (a single-precision unit).
 * Coefficients arrive as f64 on the wire; a float unit stores them rounded and answers ACK Sos
 * with what it stores (gl_*_in_force), so the host's loop check evaluates exactly what runs.
 * The section check is then applied to the rounded coefficients too (a section stable in
 * double may round onto the unit circle).
 *
 * Agreement with the host (test/dsp_test.c against test/golden/vectors.txt):
 *   double build: stepped sine, controller, chain within 1e-12 * max(1, |ref|) (the same
 *   difference equations in the same order); multisine plans stored in double (see below)
 *   within 1e-12 * max(1, |ref|); plans stored as int16 within GL_MS_Q_BOUND(amplitude).
 *
 * ---------------------------------------------------------------------------------------------
 * Multisine: the largest plan, storage, precision, preparation
 * ---------------------------------------------------------------------------------------------
 * THE LARGEST PLAN the kit accepts: a period of N = 4000 samples (step_hz = 0.25 Hz, 4 s) with
 * up to GL_MS_MAX_LINES = 1000 lines, e.g. the thesis traverse band 5-200 Hz (781 lines) or
 * 5-254.75 Hz (1000 lines), any number of periods the protocol carries. It takes the whole
 * store: GL_MS_STORE_BYTES = 8000 bytes of int16 period. Beyond it: step_hz < 0.25 Hz is
 * refused naming step_hz, more than 1000 lines naming end_hz (NACK OutOfRange, "on this
 * unit"), each where the host checks its own, larger limits (periods of 2^20 samples,
 * 2^28 lines x samples), so the field named is the host's. N must also have a factor
 * N2 <= 40 leaving N1 = N/N2 small enough for the preparation's tables in the store (below
 * ~700): every N = 1000/step_hz of a usual step does (4000 = 125 x 32, 2000, 1000, 500, ...);
 * a prime N above ~750 or e.g. 2 x 1009 does not (about a quarter of all N <= 4000, e.g.
 * step_hz = 1000/3989): refused naming step_hz.
 *
 * STATIC RAM of this module: 8496 bytes = the store (8000) + one column accumulator (320) +
 * the preparation's state (176). The objects the firmware allocates: gl_speed 2072 bytes
 * (double build) / 1036 (float build) and gl_excitation 120 / 128 bytes, per axis.
 * One store serves the unit: a StartMultisine on one axis while the other axis's multisine
 * holds it is refused GL_DSP_BUSY; stepped sines need no store.
 *
 * FORMATS (from the plan alone; gl_multisine_info.exact):
 *   - exact: the period as gl_real, for N <= GL_MS_REAL_MAX_PERIOD (double build on a host:
 *     1000, i.e. step_hz >= 1 Hz; float build: 2000), synthesized in gl_real (double: with the
 *     host's phases); the double build agrees with MultisineSchedule::value_at_sample within
 *     1e-12 * max(1, |ref|) (measured 5e-15), a float build within ~2e-7 of the amplitude
 *     (measured). On a CPU without double hardware (__ARM_FP without bit 3, e.g. the
 *     Cortex-M4F) GL_MS_REAL_MAX_PERIOD defaults to 0 in a double build: soft double would make
 *     the preparation seconds long, so every plan is int16 there.
 *   - int16: N <= 4000: q = round(32767 x / peak), played as q * amplitude / 32767,
 *     synthesized in single precision. Bound against the host:
 *         |v - v_host| <= GL_MS_Q_BOUND(amplitude) = amplitude * (1/65534 + 2^-20),
 *     half an LSB of the peak-scaled int16 plus the float synthesis (measured: at most
 *     0.507 LSB on the thesis plans, i.e. the synthesis adds < 0.01 LSB; 2^-20 is 0.03 LSB).
 *
 * PREPARATION (the host's synthesize + peak + rest_start, without its O(K N) sum and O(N)
 * buffers): the period is a DFT of the line coefficients, evaluated in two stages (N = N1 N2,
 * sample n = n1 + N1 n2, harmonic m = j2 + N2 j1; per column n1 an O(K) sum into N2 buckets,
 * then an N2-point DFT, an FFT when N2 is a power of two), O(N1 K + N N2 log N2) per pass.
 * Pass 1 finds the peak and the start sample n0 (rest_start: where the running sum is closest
 * to its mean; the running sum minus its mean is itself a multisine with coefficients
 * a_m / (W^m - 1), evaluated in the same columns); start candidates the float evaluation cannot
 * separate are re-evaluated in double, so n0 is the host's. Pass 2 writes the period column by
 * column into the store; its tables sit in the store's tail and the last columns, which
 * overwrite them, compute what they lost on the fly. Work is counted in units (about one
 * complex multiply-add): the thesis traverse plan is 627 000 units.
 *   Host (x86-64, gcc -O2, test/timing_test.c): 1.3-1.6 ms one shot (2.1-2.5 ns/unit); with
 *   a budget of 20 000 units, 29 calls of at most 65-80 us.
 *   Cortex-M4F 168 MHz, estimated from operation counts (float FPU, ~12-14 cycles/unit):
 *   45-55 ms, + ~15 ms when the double refinement runs (soft double; it does on the thesis
 *   plans), so ~70 ms at worst: inside the 100 frames after the ACK in which the host looks
 *   for sample 0 (session::sweeps START_SEARCH_FRAMES), but without much margin.
 * gl_excite_prepare(ex, budget) runs from the main loop, outside the tick; a budget of 7000
 * units is about 0.5 ms on the M4F (each call does at least one column: 2 800 units for the
 * thesis plan, up to ~6 500 for a last column that recomputes its tables). The excitation
 * plays sample 0 in the first tick after the preparation ends (status bit 5 from that tick
 * on; meanwhile gl_excite_active is true, so a second start is Busy).
 *
 * RAM AND FLASH OF THE WHOLE KIT on the Cortex-M4F (make arm: the float build, every global
 * symbol kept, with a minimal firmware and its startup; 32 KiB / 16 KiB targets): flash
 * 32 399 bytes, static RAM 15 801 (the store 8000, gl_device 7280). The double build would
 * take 38 848 / 17 880: soft double throughout, libm's sin and cos (the stepped sine, the
 * fade-in, the exact multisine kernel) and two 2072-byte speed paths.
 *
 * SOFT DOUBLE IN THE FLOAT BUILD: the f64 of the wire is read and written as bits; what stays
 * double is what must decide exactly as the host does: the plan and section checks, the
 * multisine start-sample refinement, parameter checks, telemetry packing (value / scale,
 * rounded, as SignalInfo::encode: ~400 cycles per signal and frame on the M4F) and the
 * numbers of NACK reasons. The tick's numerics (cascades, limiter, the multisine sample, the
 * stepped sine's phase as 64-bit fixed point) are single precision; floor, ceil, round,
 * isfinite come from the bits (no libm).
 *
 * ---------------------------------------------------------------------------------------------
 * Timing of one axis's tick (sections 12 + 12 + 8, a multisine playing in the speed loop)
 * ---------------------------------------------------------------------------------------------
 *   Host measurement (test/timing_test.c, x86-64 gcc -O2; each tick's time is its minimum
 *     over 3 identical runs, which removes the host scheduler's interruptions):
 *     gl_excite_tick + gl_speed_tick: median 0.12 us, 99.9 % 0.15-0.17 us, worst 0.4-1.7 us
 *     (double and float builds alike on x86-64).
 *   Cortex-M4F 168 MHz, estimated from operation counts: ~380 floating-point operations
 *     (32 sections x 9, the integral cascade's peek for the clamp 12 x 2, terms, limiter,
 *     saturation, excitation) and ~310 loads/stores:
 *     float build: ~1 000 cycles ~ 6 us per axis and tick (a multisine sample adds three
 *     integer divisions, a stepped sine one 64-bit multiply and turn_f);
 *     double build (soft-float, ~50 cycles per libgcc double operation): ~20 000 cycles
 *     ~ 120 us per axis and tick (12 % of the 1 ms tick), + ~20 us for the stepped sine's sin.
 *   So a Cortex-M4F unit should use the float build (-DGL_REAL_FLOAT); the double build is
 *   for hosts and double-FPU parts (Cortex-M7).
 */
#ifndef GIMBAL_DSP_H
#define GIMBAL_DSP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ==========================================================================================
 * Common
 * ======================================================================================== */

#ifdef GL_REAL_FLOAT
typedef float gl_real;
#else
typedef double gl_real;
#endif

/** The servo period (s) and rate (Hz): every excitation and filter runs at 1 kHz. */
#define GL_TS_S 1e-3
#define GL_RATE_HZ 1000

/**
 * Status of a DSP call. The values are the protocol's NACK codes, so a firmware passes them on
 * unchanged: 0 ok, 2 Malformed (a section count beyond the wire's limits), 4 OutOfRange (a
 * field outside what is allowed), 5 NotAllowed, 7 Busy.
 */
enum gl_dsp_status {
    GL_DSP_OK = 0,
    GL_DSP_MALFORMED = 2,
    GL_DSP_OUT_OF_RANGE = 4,
    GL_DSP_NOT_ALLOWED = 5,
    GL_DSP_BUSY = 7
};

/**
 * Why a call refused, in pieces the protocol side formats into the NACK reason (no stdio here):
 *
 *   "invalid <field>[ section <section> <coeff>] = <value>: allowed <allowed>"
 *
 * where every "%n" in `allowed` is replaced by args[0], args[1] in order (numbers formatted as
 * the kit formats numbers, gl_fmt_double, as gl_sb_fmt does). `field` is the name the host's
 * check uses (start_hz, end_hz, step_hz, cycles, amplitude, periods, transient_periods, integral,
 * derivative, chain, ...); for sections it is the cascade's name and `section` (from 1) and
 * `coeff` ("b0" "b1" "b2" "a1" "a2") say where; for a count, section = 0 and coeff = "sections"
 * (printed "<field> sections"). value_text, when not NULL, replaces the number `value` (a
 * count with a comment, as the host writes it). For GL_DSP_BUSY, `allowed` is the whole
 * reason by itself, one sentence sent as it is (e.g. "a sweep already runs on this axis: abort
 * it first", the host's words for a multisine too); `field` is then "axis".
 * Every string is static.
 */
typedef struct gl_dsp_error {
    uint8_t code;          /* enum gl_dsp_status */
    uint8_t section;       /* 1-based section, 0: none */
    const char *field;     /* e.g. "step_hz", "integral" */
    const char *coeff;     /* "b0".."a2", "sections", or NULL */
    double value;          /* the refused value */
    const char *value_text; /* NULL: print value */
    const char *allowed;   /* what is allowed; "%n" -> args[i] */
    double args[2];
} gl_dsp_error;

/* ==========================================================================================
 * Excitations (src/gl_excite.c)
 * ======================================================================================== */

/** Stepped sine of StartSweep (the wire's fields; settle cycles = min(cycles/5, cycles-1)). */
typedef struct gl_sweep_plan {
    double start_hz;
    double end_hz;
    double step_hz;
    uint16_t cycles;
    double amplitude;
} gl_sweep_plan;

/** Multisine of StartMultisine (the wire's fields). */
typedef struct gl_multisine_plan {
    double start_hz;
    double end_hz;
    double step_hz;
    double amplitude;
    uint16_t periods;
    uint16_t transient;
} gl_multisine_plan;

/** Host limits (analysis::sweep, analysis::multisine). */
#define GL_MAX_SWEEP_STEPS 100000u
#define GL_MAX_SWEEP_SAMPLES (1ull << 40)
#define GL_MS_HOST_MAX_PERIOD (1ul << 20)
#define GL_MS_HOST_MAX_LINE_SAMPLES (1ull << 28)

/** This kit's multisine limits and store (see the top of this file). */
#define GL_MS_MAX_PERIOD 4000u
#define GL_MS_MAX_LINES 1000u
/** The unit's multisine store: the period, and the preparation's tables while it runs. */
#define GL_MS_STORE_BYTES (2u * GL_MS_MAX_PERIOD)
#ifndef GL_MS_REAL_MAX_PERIOD
#if defined(__ARM_FP) && !(__ARM_FP & 0x08) && !defined(GL_REAL_FLOAT)
#define GL_MS_REAL_MAX_PERIOD 0u /* no double FPU: the exact kernel would be too slow */
#elif defined(GL_REAL_FLOAT)
#define GL_MS_REAL_MAX_PERIOD 2000u
#else
#define GL_MS_REAL_MAX_PERIOD 1000u
#endif
#endif
/** The documented bound of an int16-stored period against the host's sample. */
#define GL_MS_Q_BOUND(amplitude) ((amplitude) * (1.0 / 65534.0 + 1.0 / 1048576.0))

/** What a valid multisine plan resolves to (gl_multisine_check). */
typedef struct gl_multisine_info {
    uint32_t period;        /* N, samples per period */
    uint32_t lines;         /* K */
    uint32_t first;         /* harmonic of the first line, start_hz / step_hz */
    uint64_t total;         /* samples of the whole excitation, (periods + transient) N */
    double duration_s;      /* total * 1e-3, the ACK value */
    uint8_t exact;          /* 1: stored as gl_real (double: host agreement 1e-12); 0: int16 */
    uint16_t n1, n2;        /* the preparation's factorization, N = n1 * n2 */
    uint32_t work;          /* preparation work units (gl_excite_prepare's budget) */
} gl_multisine_info;

/** What an excitation is doing. */
enum gl_excite_state {
    GL_EX_IDLE = 0,
    GL_EX_SWEEP = 1,        /* stepped sine playing */
    GL_EX_PREPARING = 2,    /* multisine being prepared: gl_excite_prepare from the main loop */
    GL_EX_MULTISINE = 3     /* multisine playing */
};

/** Event flags of a tick (gl_excite_sample.events). */
#define GL_EXEV_STEP 0x01   /* this sample starts stepped-sine step `index` (0 included):
                               SweepProgress{index, total, f_hz} */
#define GL_EXEV_PERIOD 0x02 /* this sample starts multisine period `index` (0 included):
                               MultisineProgress{index, total, transient} */
#define GL_EXEV_DONE 0x04   /* this was the last sample: SweepDone{completed = 1}; the
                               excitation is idle from now on (status bit 5 already clear in
                               this tick's telemetry, as the simulator does) */

/** One tick of an excitation. */
typedef struct gl_excite_sample {
    double value;       /* the sample (Nm or rad/s); 0 when nothing plays */
    double f_hz;        /* sweep_frequency: the step's frequency, a multisine's fundamental
                           1/period; 0 when nothing plays */
    uint8_t playing;    /* 1 when `value` is an excitation sample (enter it into the loop) */
    uint8_t active;     /* still running or preparing after this tick (a start is Busy);
                           status bit 5 needs a sample played too */
    uint8_t loop;       /* enum gl_loop of gl_wire.h: 0 open torque, 1 closed speed */
    uint8_t events;     /* GL_EXEV_* */
    uint16_t index;     /* step index, or period (counted from 0 over transient + analysed) */
    uint16_t total;     /* steps (min(count, 65535)), or transient + periods */
    uint16_t transient; /* multisine: transient periods */
} gl_excite_sample;

/** One axis's excitation. Plain data: allocate statically, gl_excite_init once. */
typedef struct gl_excitation {
    uint8_t axis;
    uint8_t state;      /* enum gl_excite_state */
    uint8_t loop;
    uint8_t owns_store;
    /* stepped sine */
    double start_hz, step_hz, amplitude;
    uint32_t cycles;
    uint32_t steps;     /* number of frequencies */
    uint32_t step;      /* current step index */
    uint64_t j;         /* sample within the step */
    uint64_t n_step;    /* samples of the current step */
    double f_hz;        /* current frequency / fundamental */
    /* both */
    uint64_t k;         /* samples played */
    uint64_t total;     /* samples in all */
    /* multisine */
    uint32_t period;    /* N */
    uint32_t n0;        /* the period's start sample (rest_start) */
    uint16_t cols, rows; /* N = cols x rows: the store holds the period column by column */
    uint16_t periods_all, transient;
    uint8_t exact;
    gl_real out_scale;  /* int16 path: amplitude / 32767 */
#ifdef GL_REAL_FLOAT
    float amp_f;        /* the stepped sine's amplitude */
    uint64_t dphase;    /* its phase step in turns, f ts 2^64 */
#endif
} gl_excitation;

void gl_excite_init(gl_excitation *ex, uint8_t axis);

/**
 * Checks a stepped-sine plan as SweepPlan::validate_for(1e-3) with settle cycles
 * min(cycles/5, cycles-1) and cycles 0 refused first ("cycles"), and the schedule's length
 * (O(steps)). On success *total gets the samples and *steps the frequencies (either may be
 * NULL). Returns GL_DSP_OK or GL_DSP_OUT_OF_RANGE with *err filled.
 */
uint8_t gl_sweep_check(const gl_sweep_plan *p, gl_dsp_error *err, uint64_t *total,
                       uint32_t *steps);

/**
 * Checks a multisine plan as MultisinePlan::validate_for(1e-3), then this kit's limits
 * (period, lines, factorization). On success fills *info (may be NULL).
 */
uint8_t gl_multisine_check(const gl_multisine_plan *p, gl_dsp_error *err,
                           gl_multisine_info *info);

/**
 * Starts a stepped sine on the axis (sample 0 in the next tick). GL_DSP_BUSY while an
 * excitation runs or prepares on this axis; GL_DSP_OUT_OF_RANGE for a bad plan. The ACK's
 * duration is gl_excite_duration_s().
 */
uint8_t gl_excite_start_sweep(gl_excitation *ex, const gl_sweep_plan *p, uint8_t loop,
                              gl_dsp_error *err);

/**
 * Starts a multisine: checks it, takes the unit's store (GL_DSP_BUSY if the other axis holds
 * it, or if this axis runs an excitation) and enters GL_EX_PREPARING. Then call
 * gl_excite_prepare() from the main loop until it returns 0; sample 0 plays in the first tick
 * after that. The ACK's duration (gl_excite_duration_s) is known at once.
 */
uint8_t gl_excite_start_multisine(gl_excitation *ex, const gl_multisine_plan *p, uint8_t loop,
                                  gl_dsp_error *err);

/**
 * Advances a multisine's preparation by about `budget` work units (at least one column;
 * 0 = everything at once). Returns 1 while work remains, 0 when the excitation is ready (or
 * not preparing). Not to be called from inside the tick interrupt while the tick may call
 * gl_excite_tick on the same excitation (the tick only reads the state byte).
 */
int gl_excite_prepare(gl_excitation *ex, uint32_t budget);

/** Stops whatever runs or prepares on the axis and frees the store (AbortSweep, e-stop). */
void gl_excite_abort(gl_excitation *ex);

/** One 1 kHz tick: the next sample and the events it carries. O(1) (one sin for a sweep). */
void gl_excite_tick(gl_excitation *ex, gl_excite_sample *out);

/** Whether a sweep or multisine runs or prepares (Busy; status bit 5 only once it plays). */
bool gl_excite_active(const gl_excitation *ex);

/** Duration (s) of the running excitation, total samples x 1e-3 (the host's duration_s). */
double gl_excite_duration_s(const gl_excitation *ex);

/**
 * Multisine sample k (0 <= k < total) of a ready excitation (= MultisineSchedule::
 * value_at_sample(k) within the documented bound), without playing it. 0 otherwise.
 */
double gl_multisine_value_at(const gl_excitation *ex, uint64_t k);

/** The stored period's bound against the host: 0 for an exact period, else GL_MS_Q_BOUND. */
double gl_multisine_bound(const gl_excitation *ex);

#ifndef GL_NO_TEST_HOOKS /* make arm leaves them out: a firmware has no use for them */
/** For tests: store every following plan as int16 (to check that path's bound on plans small
 *  enough for the exact one too). Not for firmware. */
void gl_excite_force_int16(bool on);

/** For tests: how many preparations re-evaluated close start candidates in double. */
uint32_t gl_excite_refinements(void);
#endif

/* ==========================================================================================
 * Second-order sections (src/gl_sos.c)
 * ======================================================================================== */

#define GL_MAX_SECTIONS 12
#define GL_MAX_CHAIN_SECTIONS 8

/** Which cascade a set of sections is for (its counts and allowed poles). */
enum gl_cascade {
    GL_CASCADE_INTEGRAL = 0,   /* 1..12 sections, one pole at z = 1 allowed, none at -1 */
    GL_CASCADE_DERIVATIVE = 1, /* 0..12, strictly stable */
    GL_CASCADE_CHAIN = 2       /* 0..8, strictly stable */
};

/**
 * Sections as received, read through a callback so that a firmware can check and load them
 * straight from the frame (gl_wire_section) without copying: get(ctx, k, c) puts section k
 * (0-based) into c[0..4] = b0 b1 b2 a1 a2 (a0 = 1).
 */
typedef struct gl_rows {
    uint8_t n;
    void (*get)(const void *ctx, unsigned k, double c[5]);
    const void *ctx;
} gl_rows;

/** Rows from an array of n x 5 doubles (tests, local tables). */
gl_rows gl_rows_array(unsigned n, const double (*rows)[5]);

/** Sections as a plain array (what gl_*_in_force returns: the coefficients stored). */
typedef struct gl_sections {
    uint8_t n;
    double c[GL_MAX_SECTIONS][5];
} gl_sections;

/** Relative tolerance of "a pole at z = 1" (link::sos::INTEGRATOR_TOL, lti::filter). */
#define GL_INTEGRATOR_TOL 1e-12

/**
 * Checks sections for a cascade as link::sos::WireSections::check does (and, in a float build,
 * the coefficients rounded to float): count (GL_DSP_MALFORMED beyond the wire's limit, e.g.
 * 13 integral or 9 chain sections; GL_DSP_OUT_OF_RANGE for 0 integral sections), finite,
 * stable (|a2| < 1 and |a1| < 1 + a2; the integral cascade may hold one section with a pole at
 * z = 1, |1 + a1 + a2| <= 1e-12 (1 + |a1| + |a2|) and |a2| < 1). *err names the cascade, the
 * section (from 1) and the coefficient.
 */
uint8_t gl_sections_check(const gl_rows *rows, enum gl_cascade which, gl_dsp_error *err);

/** A running TDF-II cascade of up to GL_MAX_SECTIONS sections (lti::SosFilter). */
typedef struct gl_sos {
    uint8_t n;
    gl_real c[GL_MAX_SECTIONS][5]; /* b0 b1 b2 a1 a2 */
    gl_real s[GL_MAX_SECTIONS][2];
} gl_sos;

/** Loads up to GL_MAX_SECTIONS rows (unchecked: check first) at rest. */
void gl_sos_load(gl_sos *f, const gl_rows *rows);
void gl_sos_reset(gl_sos *f);
/** One sample: y = b0 v + s0; s0 = b1 v - a1 y + s1; s1 = b2 v - a2 y, section by section. */
gl_real gl_sos_process(gl_sos *f, gl_real x);
/** What gl_sos_process(x) would return, without changing the state. */
gl_real gl_sos_peek(const gl_sos *f, gl_real x);
/** Steady state for input x held forever (SosFilter::set_steady_input); false (state
 *  cleared) with a pole at z = 1 and x != 0. *y (may be NULL) gets the output. */
bool gl_sos_set_steady_input(gl_sos *f, gl_real x, gl_real *y);
/** Steady state whose output is y (SosFilter::set_steady_output); false (state cleared) when
 *  none exists. *x (may be NULL) gets the constant input assumed. */
bool gl_sos_set_steady_output(gl_sos *f, gl_real y, gl_real *x);
/** The coefficients stored (rounded to gl_real). */
void gl_sos_in_force(const gl_sos *f, gl_sections *out);

/* ---- the speed controller running uploaded sections (control::Fopid::from_sections) ---- */

/** The terms of the last tick (control::fopid::Terms), for the test channel. */
typedef struct gl_terms {
    gl_real p, i, d;      /* i and d include their bumpless offsets */
    gl_real unsaturated;  /* p + i + d */
    gl_real output;       /* clamped to +-limit */
    uint8_t saturated;    /* output != unsaturated, or the external flag */
} gl_terms;

/** One term: a cascade, its gain, the bumpless offset and a pending change (internal). */
typedef struct gl_path {
    gl_sos f;
    gl_real gain;
    gl_real offset;
    gl_real last_raw;     /* the cascade's last output (without offset) */
    gl_real last_input;   /* the last ungained input */
    uint8_t has_filter;
    uint8_t gain_before;  /* 1: integral (gain before the cascade), 0: derivative (after) */
    uint8_t armed;        /* a change waits for the next tick */
    uint8_t old_kind;     /* 0 same cascade, 1 another cascade, 2 none */
    gl_real old_gain;
    gl_real old_p, old_q; /* the old cascade's peek(x) = old_p x + old_q at the switch */
} gl_path;

typedef struct gl_controller {
    gl_real kp;
    gl_real limit;        /* output limited to [-limit, limit] */
    gl_real decay;        /* exp(-ts / transfer_time), transfer_time 0.02 s */
    uint8_t anti_windup;  /* 1: clamp (integral input 0 while saturated) */
    gl_path i, d;
    gl_terms terms;
} gl_controller;

/** Transfer time of the bumpless changes (FopidParams::transfer_time). */
#define GL_TRANSFER_TIME_S 0.02

/**
 * A controller at rest: parallel gains (Kp = kp, Ki = kp*ki, Kd = kd of the tuning-form
 * parameters), torque limit, anti-windup, the integral cascade (1..12) and the derivative
 * cascade (0..12; 0: no derivative term, Kd unused). Checks the sections first; on refusal
 * nothing changes.
 */
uint8_t gl_controller_init(gl_controller *c, double kp, double ki, double kd, double limit,
                           bool anti_windup, const gl_rows *integral,
                           const gl_rows *derivative, gl_dsp_error *err);

/**
 * One tick (Fopid::update_with_saturation): error e, the previous tick's saturation flag
 * (used with anti-windup). Returns the output, within +-limit; c->terms holds the terms.
 */
gl_real gl_controller_step(gl_controller *c, gl_real e, bool saturated_prev);

/** New gains, bumplessly at the next tick (Fopid::set_params with the realization kept). */
void gl_controller_set_gains(gl_controller *c, double kp, double ki, double kd);

/** New cascades, bumplessly at the next tick (Fopid::set_sections): a new integral cascade
 *  starts in the steady state holding the integral's last raw value, a new derivative cascade
 *  in the steady state of its last input; the difference decays with 20 ms. Checks first; on
 *  refusal nothing changes. */
uint8_t gl_controller_set_sections(gl_controller *c, const gl_rows *integral,
                                   const gl_rows *derivative, gl_dsp_error *err);

/** Limit and anti-windup take effect at the next tick (no transfer, as the host). */
void gl_controller_set_limit(gl_controller *c, double limit);
void gl_controller_set_anti_windup(gl_controller *c, bool on);
/** Back to rest (mode off): states, offsets, pending changes cleared. */
void gl_controller_reset(gl_controller *c);
/** The sections stored (ACK Sos, GetSos): derivative n = 0 without a derivative term. */
void gl_controller_in_force(const gl_controller *c, gl_sections *integral,
                            gl_sections *derivative);

/* ---- the filter chain (shaping::FilterChain with uploaded sections) ---- */

typedef struct gl_chain {
    uint8_t n;            /* 0: identity */
    gl_real c[GL_MAX_CHAIN_SECTIONS][5];
    gl_real s[GL_MAX_CHAIN_SECTIONS][2];
    gl_real last_input;
} gl_chain;

void gl_chain_init(gl_chain *ch);
/** Replaces the chain bumplessly (the new one starts in the steady state of the last input;
 *  if it has none, at rest). Checks first; on refusal nothing changes. */
uint8_t gl_chain_set(gl_chain *ch, const gl_rows *rows, gl_dsp_error *err);
gl_real gl_chain_process(gl_chain *ch, gl_real x);
void gl_chain_reset(gl_chain *ch);
void gl_chain_in_force(const gl_chain *ch, gl_sections *out);

/* ==========================================================================================
 * The speed path of one axis (src/gl_speed.c)
 * ======================================================================================== */

/** Outputs of one tick, for the test channel and the status bits. */
typedef struct gl_speed_out {
    gl_real speed_demand;   /* after the limiters (signal speed_demand) */
    gl_real speed_error;    /* demand - rate */
    gl_real torque_command; /* after the saturation */
    gl_real p, i, d;        /* controller terms (0 in torque mode) */
    uint8_t saturated;      /* signal saturation: torque saturated or controller limited */
    uint8_t torque_saturated; /* status bit 0 */
    uint8_t speed_limited;  /* status bit 1: |request| above speed_limit */
    uint8_t accel_limited;  /* status bit 2: the acceleration limiter held the demand */
} gl_speed_out;

typedef struct gl_speed {
    gl_controller ctl;
    gl_chain chain;
    gl_real speed_max;      /* rad/s */
    gl_real accel_step;     /* accel_limit x ts (rad/s per tick) */
    gl_real torque_max;     /* Nm */
    gl_real demand;         /* the acceleration limiter's output */
    uint8_t saturated_prev; /* the flag fed to the controller at the next tick */
} gl_speed;

/**
 * An axis's speed path at rest with its controller (see gl_controller_init) and an empty
 * chain; limits: speed_limit (rad/s), accel_limit (rad/s^2), torque_limit (Nm, also the
 * controller's limit).
 */
uint8_t gl_speed_init(gl_speed *s, double speed_limit, double accel_limit, double torque_limit,
                      double kp, double ki, double kd, bool anti_windup,
                      const gl_rows *integral, const gl_rows *derivative, gl_dsp_error *err);

/** New limits (SetParam torque_limit / speed_limit / accel_limit); the limiter keeps its
 *  output. */
void gl_speed_set_limits(gl_speed *s, double speed_limit, double accel_limit,
                         double torque_limit);

/**
 * One tick in speed or position mode (AxisServo::speed_loop + the saturation):
 * demand = accel_limit(clamp(request, +-speed_limit)); error = demand - rate;
 * u = controller(error, previous saturation flag); u = chain(u) - subtract_nm (a disturbance
 * observer's estimate, 0 without); torque = clamp(u, +-torque_limit), 0 under e-stop.
 * The flag for the next tick: torque saturated || controller output != unsaturated.
 */
gl_real gl_speed_tick(gl_speed *s, gl_real request, gl_real rate, gl_real subtract_nm,
                      bool estop, gl_speed_out *out);

/** One tick in torque mode: the request (demand + open-loop excitation) straight to the
 *  saturation. */
gl_real gl_torque_tick(gl_speed *s, gl_real request, bool estop, gl_speed_out *out);

/** Mode off: controller at rest, limiter at the measured rate, torque 0. */
gl_real gl_speed_off(gl_speed *s, gl_real rate, gl_speed_out *out);

#ifdef __cplusplus
}
#endif

#endif /* GIMBAL_DSP_H */
