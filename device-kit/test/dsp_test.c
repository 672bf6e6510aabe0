/*
 * dsp_test.c — tests of the device kit's numerics (include/gimbal_dsp.h) and of the reference
 * plant (examples/plant.[ch]):
 *   1. own cases: the stepped sine and the multisine against a C transliteration of the host's
 *      direct algorithms (analysis::sweep, analysis::multisine: synthesize, peak, rest_start,
 *      fade_in), both period formats (exact and int16, with the documented bound), the plan
 *      checks and the kit's limits, incremental preparation, events; the section check; the
 *      cascade's steady states; the controller (integrator, anti-windup, bumpless changes
 *      against a twin); the chain; the speed path; the plant's FRF against the analytic
 *      sampled response (alias sum, closed form) and its time response against its FRF;
 *   2. the golden vectors written by the Rust host (test/golden/vectors.txt): every numeric
 *      record kind (sweep, sweep_sample, multisine, multisine_sample, bad_multisine,
 *      controller, controller_step, controller_change, chain, chain_step, chain_change,
 *      bad_sections). A missing file is a failure, never a skip.
 * Exit status 0 only if every check passed.
 */
#include "gimbal_dsp.h"
#include "golden.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The plant is example code, not part of the library: compiled into this test. */
#include "../examples/plant.c"

#define PI 3.14159265358979323846
#define TAU 6.283185307179586

static int failures, checks;

#define CHECK(cond, ...)                                                                       \
    do {                                                                                       \
        checks++;                                                                              \
        if (!(cond)) {                                                                         \
            failures++;                                                                        \
            if (failures <= 60) {                                                              \
                printf("FAIL %s:%d: ", __FILE__, __LINE__);                                    \
                printf(__VA_ARGS__);                                                           \
                printf("\n");                                                                  \
            }                                                                                  \
        }                                                                                      \
    } while (0)

/* Tolerance of the host-agreement checks: 1e-12 relative in the double build (the golden
 * format's), looser in a float build (single-precision arithmetic). */
static const double TOL = sizeof(gl_real) == sizeof(double) ? 1e-12 : 2e-4;
/* The controller and chain of a float build: single-precision states of sections with poles
 * near z = 1 (an Oustaloup band from 0.01 Hz) drift by tenths of a percent from the double
 * host; the golden format's 1e-12 is for the double build. */
static const double TOL_LOOP = sizeof(gl_real) == sizeof(double) ? 1e-12 : 2e-2;
static double worst_loop_rel;

/* A tolerance of the own cases: as given in the double build, single-precision sized in a
 * float build. */
static double T(double tol)
{
    return sizeof(gl_real) == sizeof(double) ? tol : fmax(tol, 3e-5);
}

static int close_to(double got, double want, double tol)
{
    double m = fabs(want) > 1.0 ? fabs(want) : 1.0;
    return fabs(got - want) <= tol * m;
}

/* ============================================================================================
 * Host references (transliterations of the Rust, for the own cases)
 * ========================================================================================== */

#define REF_MAX_N 4000

typedef struct ref_ms {
    uint32_t N, K, first, n0, transient;
    uint64_t total;
    double peak, amplitude;
    double table[REF_MAX_N];
} ref_ms;

static double ref_x[REF_MAX_N], ref_cos[REF_MAX_N], ref_sin[REF_MAX_N], ref_sums[REF_MAX_N];

/* MultisinePlan::schedule for a plan known to be valid, N <= REF_MAX_N. */
static int ref_multisine(const gl_multisine_plan *p, ref_ms *r)
{
    double n_exact = 1.0 / (p->step_hz * 1e-3);
    uint32_t N = (uint32_t)round(n_exact);
    uint32_t first = (uint32_t)round(p->start_hz / p->step_hz);
    uint64_t last = (uint64_t)floor((p->end_hz / p->step_hz) * (1.0 + 1e-9));
    if (last > (N - 1) / 2) {
        last = (N - 1) / 2;
    }
    if (N > REF_MAX_N) {
        return 0;
    }
    uint32_t K = (uint32_t)(last - first + 1);
    for (uint32_t j = 0; j < N; j++) {
        ref_sin[j] = sin(TAU * (double)j / (double)N);
        ref_cos[j] = cos(TAU * (double)j / (double)N);
        ref_x[j] = 0.0;
    }
    for (uint32_t k = 1; k <= K; k++) {
        double phi = -PI * (double)((uint64_t)k * (k - 1)) / (double)K;
        double s = sin(phi), c = cos(phi);
        uint32_t m = (first + k - 1) % N;
        uint32_t idx = 0;
        for (uint32_t n = 0; n < N; n++) {
            ref_x[n] += c * ref_cos[idx] - s * ref_sin[idx];
            idx += m;
            if (idx >= N) {
                idx -= N;
            }
        }
    }
    double peak = 0.0;
    for (uint32_t n = 0; n < N; n++) {
        peak = fmax(peak, fabs(ref_x[n]));
    }
    double s = 0.0;
    for (uint32_t n = 0; n < N; n++) {
        ref_sums[n] = s;
        s += ref_x[n];
    }
    double mean = 0.0;
    for (uint32_t n = 0; n < N; n++) {
        mean += ref_sums[n];
    }
    mean /= (double)N;
    uint32_t n0 = 0;
    for (uint32_t n = 1; n < N; n++) {
        if (fabs(ref_sums[n] - mean) < fabs(ref_sums[n0] - mean)) {
            n0 = n;
        }
    }
    double scale = p->amplitude / peak;
    for (uint32_t j = 0; j < N; j++) {
        r->table[j] = scale * ref_x[(j + n0) % N];
    }
    r->N = N;
    r->K = K;
    r->first = first;
    r->n0 = n0;
    r->peak = peak;
    r->amplitude = p->amplitude;
    r->transient = p->transient;
    r->total = ((uint64_t)p->periods + p->transient) * N;
    return 1;
}

static double ref_fade(uint64_t j, uint64_t n)
{
    uint64_t f = n / 2 > 1 ? n / 2 : 1;
    if (j + 1 >= f) {
        return 1.0;
    }
    return 0.5 * (1.0 - cos(PI * (double)(j + 1) / (double)f));
}

static double ref_ms_value(const ref_ms *r, uint64_t k)
{
    uint64_t j = k % r->N;
    double v = r->table[j];
    return k < r->N && r->transient > 0 ? ref_fade(j, r->N) * v : v;
}

/* SweepSchedule::value_at_sample, sequentially: call with k = 0, 1, 2, ... */
typedef struct ref_sweep {
    gl_sweep_plan p;
    uint32_t step;
    uint64_t j, n;
    double f;
} ref_sweep;

static uint64_t ref_samples_for(uint32_t cycles, double f)
{
    double v = ceil((double)cycles / (f * 1e-3) - 1e-9);
    return v > 0 ? (uint64_t)v : 0;
}

static void ref_sweep_init(ref_sweep *r, const gl_sweep_plan *p)
{
    r->p = *p;
    r->step = 0;
    r->j = 0;
    r->f = p->start_hz;
    r->n = ref_samples_for(p->cycles, r->f);
}

static double ref_sweep_next(ref_sweep *r, double *f)
{
    *f = r->f;
    double v = r->p.amplitude * sin(TAU * r->f * ((double)r->j * 1e-3));
    if (++r->j >= r->n) {
        r->step++;
        r->j = 0;
        r->f = r->p.start_hz + (double)r->step * r->p.step_hz;
        r->n = ref_samples_for(r->p.cycles, r->f);
    }
    return v;
}

/* ============================================================================================
 * Own cases: excitations
 * ========================================================================================== */

static gl_multisine_plan msplan(double s, double e, double st, double a, int periods, int tr)
{
    gl_multisine_plan p;
    p.start_hz = s;
    p.end_hz = e;
    p.step_hz = st;
    p.amplitude = a;
    p.periods = (uint16_t)periods;
    p.transient = (uint16_t)tr;
    return p;
}

static ref_ms the_ref;

/* Prepares `p` on `ex` (one shot, or in small budgets) and compares every sample of the first
 * two periods (and the last one) with the host reference. */
static void check_multisine_against_ref(const gl_multisine_plan *p, int force_q, uint32_t budget)
{
    static gl_excitation ex;
    gl_excite_init(&ex, 0);
    gl_excite_force_int16(force_q != 0);
    gl_dsp_error err;
    uint8_t st = gl_excite_start_multisine(&ex, p, 0, &err);
    gl_excite_force_int16(false);
    CHECK(st == GL_DSP_OK, "multisine %g-%g/%g refused: %s", p->start_hz, p->end_hz, p->step_hz,
          err.field ? err.field : "?");
    if (st != GL_DSP_OK) {
        return;
    }
    int calls = 0;
    while (gl_excite_prepare(&ex, budget)) {
        calls++;
        gl_excite_sample s;
        gl_excite_tick(&ex, &s);
        CHECK(!s.playing && s.active, "a preparing multisine must not play but be active");
    }
    if (budget) {
        CHECK(calls > 2, "incremental preparation took %d calls", calls);
    }
    CHECK(ex.state == GL_EX_MULTISINE, "not ready after preparation");
    if (!ref_multisine(p, &the_ref)) {
        return;
    }
    double bound = gl_multisine_bound(&ex);
    CHECK(force_q ? bound > 0 : 1, "forced int16 has no bound");
    double worst = 0.0;
    uint64_t n = the_ref.total;
    for (uint64_t k = 0; k < n; k++) {
        if (k >= 2 * (uint64_t)the_ref.N && k < n - the_ref.N) {
            continue;
        }
        double want = ref_ms_value(&the_ref, k);
        double got = gl_multisine_value_at(&ex, k);
        double e = fabs(got - want);
        worst = fmax(worst, e);
        double tol = bound + TOL * fmax(1.0, fabs(want));
        if (sizeof(gl_real) != sizeof(double) && bound == 0) {
            tol = 1e-6 * p->amplitude;
        }
        if (!(e <= tol)) {
            CHECK(0, "multisine %g-%g/%g %s k=%llu: got %.17g want %.17g (bound %g)", p->start_hz,
                  p->end_hz, p->step_hz, bound > 0 ? "int16" : "exact", (unsigned long long)k,
                  got, want, tol);
            break;
        }
    }
    checks++;
    printf("  multisine %6.2f-%6.2f Hz step %5.2f: N %4u = %3u x %2u K %4u n0 %4u %-5s worst "
           "|err| %.3g (%.4f LSB of the int16 peak), refinements so far %u\n",
           p->start_hz, p->end_hz, p->step_hz, the_ref.N, ex.cols, ex.rows, the_ref.K,
           the_ref.n0, bound > 0 ? "int16" : "exact", worst, worst / (p->amplitude / 32767.0),
           gl_excite_refinements());
    /* playing agrees with random access; events and the end */
    gl_excite_sample s;
    uint64_t k = 0;
    int periods_seen = 0, done = 0;
    while (!done) {
        gl_excite_tick(&ex, &s);
        if (!s.playing) {
            CHECK(0, "multisine stopped early at %llu", (unsigned long long)k);
            break;
        }
        if (k < 3 * (uint64_t)the_ref.N) {
            double want = ref_ms_value(&the_ref, k);
            if (!(fabs(s.value - want) <= bound + (sizeof(gl_real) == 8 ? TOL : 1e-6) *
                                                     fmax(1.0, fabs(want)) * p->amplitude)) {
                CHECK(0, "tick %llu: %.17g vs %.17g", (unsigned long long)k, s.value, want);
                break;
            }
        }
        if (s.events & GL_EXEV_PERIOD) {
            CHECK(k % the_ref.N == 0 && s.index == k / the_ref.N, "period event at %llu index %u",
                  (unsigned long long)k, s.index);
            periods_seen++;
        }
        CHECK(close_to(s.f_hz, 1.0 / (the_ref.N * 1e-3), 1e-15), "fundamental %g", s.f_hz);
        k++;
        if (s.events & GL_EXEV_DONE) {
            done = 1;
            CHECK(!s.active && k == the_ref.total, "done at %llu of %llu, active %d",
                  (unsigned long long)k, (unsigned long long)the_ref.total, s.active);
        } else if (!s.active) {
            CHECK(0, "inactive before the end at %llu", (unsigned long long)k);
            break;
        }
    }
    CHECK(periods_seen == (int)(p->periods + p->transient), "%d period events", periods_seen);
    CHECK(!gl_excite_active(&ex), "still active after the end");
}

static void test_multisine(void)
{
    printf("multisine against the host's direct synthesis:\n");
    gl_multisine_plan plans[] = {
        msplan(10, 100, 2, 3.0, 3, 1),     /* the host's `small`, N 500 */
        msplan(10, 50, 5, 2.0, 2, 1),      /* N 200 */
        msplan(4, 60, 2, 0.5, 3, 0),       /* no transient */
        msplan(1, 400, 1, 1.5, 2, 1),      /* N 1000, K 400: the largest exact period */
        msplan(5, 200, 0.5, 2.0, 2, 1),    /* N 2000: int16 */
        msplan(5, 200, 0.25, 7.5, 2, 1),   /* thesis traverse: N 4000, K 781 */
        msplan(10, 200, 0.25, 2.5, 2, 1),  /* thesis elevation: K 761 */
        msplan(5, 254.75, 0.25, 1.0, 2, 1),/* N 4000, K 1000: the largest plan */
        msplan(250, 499, 1, 1.0, 2, 0),    /* high band, K 250 */
        msplan(5, 10, 5, 1.0, 2, 1),       /* two lines */
    };
    for (size_t i = 0; i < sizeof plans / sizeof plans[0]; i++) {
        check_multisine_against_ref(&plans[i], 0, 0);
    }
    /* the int16 path on the plans that fit the exact one, and incremental preparation */
    check_multisine_against_ref(&plans[0], 1, 0);
    check_multisine_against_ref(&plans[3], 1, 0);
    check_multisine_against_ref(&plans[5], 0, 5000);
    check_multisine_against_ref(&plans[0], 0, 700);

    /* checks: the host's refusals and this kit's limits */
    struct {
        gl_multisine_plan p;
        const char *field;
    } bad[] = {
        {msplan(10, 50, 0.3, 2, 2, 1), "step_hz"},
        {msplan(10, 50, 5, 2, 1, 1), "periods"},
        {msplan(12.5, 50, 5, 2, 2, 1), "start_hz"},
        {msplan(10, 600, 5, 2, 2, 1), "end_hz"},
        {msplan(10, 50, 5, -1, 2, 1), "amplitude"},
        {msplan(50, 10, 5, 2, 2, 1), "end_hz"},
        {msplan(0, 50, 5, 2, 2, 1), "start_hz"},
        {msplan(10, 50, 5, NAN, 2, 1), "amplitude"},
        {msplan(5, 200, 1e-4, 2, 2, 1), "step_hz"},   /* period above 2^20 */
        {msplan(5, 200, 0.1, 2, 2, 1), "step_hz"},    /* 10000 samples: above this unit's 4000 */
        {msplan(5, 300, 0.25, 2, 2, 1), "end_hz"},    /* 1181 lines: above 1000 */
        {msplan(1000.0 / 3989.0, 100, 1000.0 / 3989.0, 2, 2, 1), "step_hz"}, /* prime N */
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        gl_dsp_error err;
        uint8_t st = gl_multisine_check(&bad[i].p, &err, NULL);
        CHECK(st == GL_DSP_OUT_OF_RANGE && err.field && strcmp(err.field, bad[i].field) == 0,
              "bad multisine %zu: status %u field %s (want %s)", i, st,
              err.field ? err.field : "-", bad[i].field);
    }
    /* the thesis plan's figures */
    gl_multisine_info info;
    gl_multisine_plan th = msplan(5, 200, 0.25, 7.5, 6, 1);
    CHECK(gl_multisine_check(&th, NULL, &info) == GL_DSP_OK, "thesis plan refused");
    CHECK(info.period == 4000 && info.lines == 781 && info.first == 20 && info.total == 28000 &&
              info.duration_s == 28.0 && !info.exact,
          "thesis plan: N %u K %u first %u total %llu", info.period, info.lines, info.first,
          (unsigned long long)info.total);
    printf("  thesis traverse plan: N %u = %u x %u, %u work units\n", info.period, info.n1,
           info.n2, info.work);

    /* one store for the unit: the other axis is Busy; abort frees it */
    static gl_excitation a, b;
    gl_excite_init(&a, 0);
    gl_excite_init(&b, 1);
    gl_dsp_error err;
    CHECK(gl_excite_start_multisine(&a, &plans[1], 0, &err) == GL_DSP_OK, "start a");
    CHECK(gl_excite_start_multisine(&b, &plans[1], 0, &err) == GL_DSP_BUSY, "b not busy");
    CHECK(gl_excite_start_multisine(&a, &plans[1], 0, &err) == GL_DSP_BUSY, "a twice");
    gl_sweep_plan sp = {10, 20, 5, 5, 1.0};
    CHECK(gl_excite_start_sweep(&b, &sp, 0, &err) == GL_DSP_OK, "a sweep needs no store");
    gl_excite_abort(&b);
    gl_excite_abort(&a);
    CHECK(gl_excite_start_multisine(&b, &plans[1], 1, &err) == GL_DSP_OK, "b after abort");
    CHECK(gl_excite_duration_s(&b) == 0.6, "duration %g", gl_excite_duration_s(&b));
    gl_excite_abort(&b);
    /* aborted half-way through its preparation, the store is free for the other axis */
    CHECK(gl_excite_start_multisine(&a, &plans[5], 0, &err) == GL_DSP_OK, "thesis on a");
    CHECK(gl_excite_prepare(&a, 3000) == 1, "prepares in steps");
    gl_excite_abort(&a);
    CHECK(!gl_excite_active(&a) && gl_excite_prepare(&a, 0) == 0, "aborted");
    CHECK(gl_excite_start_multisine(&b, &plans[0], 0, &err) == GL_DSP_OK, "b after a's abort");
    while (gl_excite_prepare(&b, 0)) {
    }
    ref_multisine(&plans[0], &the_ref);
    CHECK(fabs(gl_multisine_value_at(&b, 777) - ref_ms_value(&the_ref, 777)) < 1e-6,
          "b's period is its own after a's aborted preparation");
    gl_excite_abort(&b);
}

static void test_sweep(void)
{
    gl_sweep_plan plans[] = {
        {10, 20, 5, 5, 1.0}, {3, 7.5, 1.5, 3, 0.2}, {100, 400, 150, 40, 2.5}, {5, 200, 0.25, 25, 7.5}};
    uint64_t want_total[] = {500 + 334 + 250, 0, 0, 0};
    for (size_t i = 0; i < sizeof plans / sizeof plans[0]; i++) {
        static gl_excitation ex;
        gl_excite_init(&ex, 1);
        gl_dsp_error err;
        CHECK(gl_excite_start_sweep(&ex, &plans[i], 1, &err) == GL_DSP_OK, "sweep %zu refused",
              i);
        if (want_total[i]) {
            CHECK(ex.total == want_total[i], "sweep total %llu", (unsigned long long)ex.total);
        }
        ref_sweep r;
        ref_sweep_init(&r, &plans[i]);
        uint64_t k = 0;
        uint32_t steps = 0;
        double worst = 0;
        for (;;) {
            gl_excite_sample s;
            gl_excite_tick(&ex, &s);
            double f;
            double v = ref_sweep_next(&r, &f);
            worst = fmax(worst, fabs(s.value - v));
            if (!close_to(s.value, v, TOL) || s.f_hz != f) {
                CHECK(0, "sweep %zu k %llu: %.17g (%g Hz) vs %.17g (%g Hz)", i,
                      (unsigned long long)k, s.value, s.f_hz, v, f);
                break;
            }
            if (s.events & GL_EXEV_STEP) {
                CHECK(s.index == steps, "step event %u, want %u", s.index, steps);
                steps++;
            }
            k++;
            if (s.events & GL_EXEV_DONE) {
                CHECK(!s.active && k == ex.total + 0 * k, "done");
                break;
            }
        }
        CHECK(steps == ex.steps, "sweep %zu: %u step events of %u", i, steps, ex.steps);
        if (i == 3) {
            CHECK(ex.steps == 781, "thesis sweep has %u steps", ex.steps);
        }
    }
    /* thesis: 25 cycles at 5 Hz = 5000 samples exactly; 5.25 Hz 4762 (the host's test) */
    CHECK(ref_samples_for(25, 5.0) == 5000 && ref_samples_for(25, 5.25) == 4762, "samples_for");
    struct {
        gl_sweep_plan p;
        const char *field;
    } bad[] = {
        {{5, 4, 0.25, 25, 7.5}, "end_hz"},
        {{5, 500, 0.25, 25, 7.5}, "end_hz"},
        {{5, 200, 0, 25, 7.5}, "step_hz"},
        {{5, 200, 1e-6, 25, 7.5}, "step_hz"},
        {{5, 200, 0.25, 0, 7.5}, "cycles"},
        {{5, 200, 0.25, 25, NAN}, "amplitude"},
        {{5, 200, 0.25, 2, 7.5}, "cycles"}, /* 2 cycles after settling: 10 samples at 200 Hz */
        {{-1, 200, 0.25, 25, 7.5}, "start_hz"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        gl_dsp_error err;
        uint8_t st = gl_sweep_check(&bad[i].p, &err, NULL, NULL);
        CHECK(st == GL_DSP_OUT_OF_RANGE && err.field && strcmp(err.field, bad[i].field) == 0,
              "bad sweep %zu: status %u field %s (want %s)", i, st, err.field ? err.field : "-",
              bad[i].field);
    }
}

/* ============================================================================================
 * Own cases: sections, controller, chain, speed path
 * ========================================================================================== */

static const double TUSTIN[1][5] = {{0.5e-3, 0.5e-3, 0.0, -1.0, 0.0}};

static void test_sections(void)
{
    struct {
        enum gl_cascade which;
        unsigned n;
        double rows[13][5];
        uint8_t code;
        const char *coeff;
        uint8_t section;
    } cases[] = {
        {GL_CASCADE_INTEGRAL, 0, {{0}}, GL_DSP_OUT_OF_RANGE, "sections", 0},
        {GL_CASCADE_INTEGRAL, 2, {{1, 0, 0, -1, 0}, {1, 0, 0, -1, 0}}, GL_DSP_OUT_OF_RANGE, "a1", 2},
        {GL_CASCADE_INTEGRAL, 1, {{1, 0, 0, 1, 0}}, GL_DSP_OUT_OF_RANGE, "a1", 1},
        {GL_CASCADE_INTEGRAL, 1, {{1, 0, 0, -1.9, 0.9}}, GL_DSP_OK, NULL, 0},
        {GL_CASCADE_INTEGRAL, 2, {{1, 0, 0, 0.5, 0}, {1, 0, 0, 0, 1.2}}, GL_DSP_OUT_OF_RANGE, "a2", 2},
        {GL_CASCADE_DERIVATIVE, 1, {{1, 0, 0, -1, 0}}, GL_DSP_OUT_OF_RANGE, "a1", 1},
        {GL_CASCADE_DERIVATIVE, 1, {{1, INFINITY, 0, 0.5, 0}}, GL_DSP_OUT_OF_RANGE, "b1", 1},
        {GL_CASCADE_DERIVATIVE, 0, {{0}}, GL_DSP_OK, NULL, 0},
        {GL_CASCADE_DERIVATIVE, 13, {{0}}, GL_DSP_MALFORMED, "sections", 0},
        {GL_CASCADE_CHAIN, 1, {{1, 0, 0, 0, 1}}, GL_DSP_OUT_OF_RANGE, "a2", 1},
        {GL_CASCADE_CHAIN, 9, {{1, 0, 0, 0.5, 0}}, GL_DSP_MALFORMED, "sections", 0},
        {GL_CASCADE_CHAIN, 1, {{1, -1.8, 0.9, -1.8, 0.85}}, GL_DSP_OK, NULL, 0},
        {GL_CASCADE_CHAIN, 1, {{1, NAN, 0.9, -1.8, 0.85}}, GL_DSP_OUT_OF_RANGE, "b1", 1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        if (cases[i].n > 1 && cases[i].n <= 12 && cases[i].rows[1][0] == 0) {
            for (unsigned k = 1; k < cases[i].n; k++) {
                memcpy(cases[i].rows[k], cases[i].rows[0], sizeof cases[i].rows[0]);
            }
        }
        gl_rows r = gl_rows_array(cases[i].n, (const double(*)[5])cases[i].rows);
        gl_dsp_error err;
        uint8_t st = gl_sections_check(&r, cases[i].which, &err);
        CHECK(st == cases[i].code, "section case %zu: status %u want %u", i, st, cases[i].code);
        if (cases[i].coeff) {
            CHECK(err.coeff && strcmp(err.coeff, cases[i].coeff) == 0 &&
                      err.section == cases[i].section,
                  "section case %zu names %s section %u", i, err.coeff ? err.coeff : "-",
                  err.section);
            const char *names[] = {"integral", "derivative", "chain"};
            CHECK(err.field && strcmp(err.field, names[cases[i].which]) == 0, "case %zu field",
                  i);
        }
    }
    /* stable in double, on the unit circle once rounded to float: a float unit refuses it */
    double edge[1][5] = {{1, 0, 0, 0, 0.999999999}};
    gl_rows re = gl_rows_array(1, (const double(*)[5])edge);
    gl_dsp_error ee;
    uint8_t st_edge = gl_sections_check(&re, GL_CASCADE_CHAIN, &ee);
    CHECK(sizeof(gl_real) == sizeof(double) ? st_edge == GL_DSP_OK
                                            : st_edge == GL_DSP_OUT_OF_RANGE &&
                                                  strcmp(ee.coeff, "a2") == 0,
          "a section rounding onto the unit circle: status %u", st_edge);
    /* the cascade: steady states and peek */
    double rows[3][5] = {{0.2, 0.2, 0, -0.6, 0}, {1.0, 0.5, 0.1, -0.3, 0.02}, {2, 0, 0, 0, 0}};
    gl_rows r = gl_rows_array(2, (const double(*)[5])rows);
    gl_sos f;
    gl_sos_load(&f, &r);
    double h = 1.0 * (1.6 / (1.0 - 0.3 + 0.02));
    gl_real y;
    CHECK(gl_sos_set_steady_input(&f, 2.5, &y) && close_to(y, 2.5 * h, T(1e-6)), "steady input");
    for (int k = 0; k < 5; k++) {
        gl_real p = gl_sos_peek(&f, 2.5);
        gl_real q = gl_sos_process(&f, 2.5);
        CHECK(p == q && close_to(q, y, sizeof(gl_real) == 8 ? 1e-13 : 1e-6), "held output %g",
              (double)q);
    }
    double irow[3][5] = {{0.5, 0, 0, -0.5, 0}, {0.5e-3, 0.5e-3, 0, -1, 0}, {2, 0, 0, 0, 0}};
    gl_rows ir = gl_rows_array(3, (const double(*)[5])irow);
    gl_sos_load(&f, &ir);
    gl_real x;
    CHECK(gl_sos_set_steady_output(&f, 3.0, &x) && x == 0, "steady output through an integrator");
    for (int k = 0; k < 5; k++) {
        CHECK(close_to(gl_sos_process(&f, 0), 3.0, T(1e-6)), "held integral");
    }
    CHECK(!gl_sos_set_steady_input(&f, 1.0, NULL), "no steady input through an integrator");
}

static void test_controller(void)
{
    gl_rows ri = gl_rows_array(1, TUSTIN);
    gl_rows none = gl_rows_array(0, NULL);
    gl_controller c, twin;
    double kp = 0.5, ki = 20.0;
    CHECK(gl_controller_init(&c, kp, ki, 0, 5.0, true, &ri, &none, NULL) == GL_DSP_OK, "init");
    /* PI with a Tustin integrator: i[k] = Ki ts (k + 1/2) e for a constant e */
    for (int k = 0; k < 100; k++) {
        gl_real u = gl_controller_step(&c, 0.1, false);
        double want_i = ki * 1e-3 * (k + 0.5) * 0.1;
        CHECK(close_to(c.terms.i, want_i, T(1e-9)) && close_to(u, kp * 0.1 + want_i, T(1e-9)),
              "PI k %d: i %g want %g", k, (double)c.terms.i, want_i);
    }
    /* saturation: the unsaturated output beyond the limit clamps the integral's input */
    gl_real before = c.terms.i;
    gl_controller_step(&c, 100.0, false);
    CHECK(c.terms.output == 5.0 && c.terms.saturated, "saturates");
    gl_real held = c.terms.i; /* the Tustin half-step of the last nonzero input */
    CHECK(close_to(held, before + ki * 0.5e-3 * 0.1, T(1e-9)), "clamped step %g", (double)held);
    gl_controller_step(&c, 100.0, false);
    CHECK(c.terms.i == held, "integral held while saturated");
    /* the external flag clamps too; without anti-windup it does not */
    gl_controller_step(&c, 0.0, true);
    CHECK(c.terms.i == held && c.terms.saturated, "external flag");
    gl_controller_set_anti_windup(&c, false);
    gl_controller_step(&c, 1.0, true);
    CHECK(c.terms.i > held, "no anti-windup: the integral runs");

    /* bumpless changes against a twin that does not change */
    double rows[2][5] = {{0.0123, -0.011, 0.0012, -1.5, 0.56}, {1.0, -0.9, 0.0, -0.95, 0.0}};
    double drows[1][5] = {{10.0, -10.0, 0.0, -0.2, 0.0}};
    gl_rows r2 = gl_rows_array(2, (const double(*)[5])rows);
    gl_rows rd = gl_rows_array(1, (const double(*)[5])drows);
    gl_controller_init(&c, 0.6, 12.0, 0.003, 4.0, true, &r2, &rd, NULL);
    gl_controller_init(&twin, 0.6, 12.0, 0.003, 4.0, true, &r2, &rd, NULL);
    for (int k = 0; k < 200; k++) {
        double e = 0.3 * sin(0.05 * k) + 0.05;
        gl_controller_step(&c, e, false);
        gl_controller_step(&twin, e, false);
    }
    /* identical sections again: the output at the switch is the twin's, exactly continuous */
    CHECK(gl_controller_set_sections(&c, &r2, &rd, NULL) == GL_DSP_OK, "set sections");
    double e = 0.21;
    gl_real u1 = gl_controller_step(&c, e, false), u2 = gl_controller_step(&twin, e, false);
    CHECK(close_to(u1, u2, sizeof(gl_real) == 8 ? 1e-12 : 1e-5), "bumpless sections: %.17g vs %.17g",
          (double)u1, (double)u2);
    /* a gain change (on a fresh pair): the output differs only by dKp e at the switch */
    gl_controller_init(&c, 0.6, 12.0, 0.003, 4.0, true, &r2, &rd, NULL);
    gl_controller_init(&twin, 0.6, 12.0, 0.003, 4.0, true, &r2, &rd, NULL);
    for (int k = 0; k < 200; k++) {
        double ek = 0.3 * sin(0.05 * k) + 0.05;
        gl_controller_step(&c, ek, false);
        gl_controller_step(&twin, ek, false);
    }
    gl_controller_set_gains(&c, 0.9, 30.0, 0.006);
    u1 = gl_controller_step(&c, e, false);
    u2 = gl_controller_step(&twin, e, false);
    CHECK(close_to(u1 - u2, (0.9 - 0.6) * e, sizeof(gl_real) == 8 ? 1e-12 : 1e-5),
          "bumpless gains: %.17g", (double)(u1 - u2));
    /* afterwards the offset decays with 20 ms */
    gl_real off0 = c.i.offset;
    for (int k = 0; k < 20; k++) {
        gl_controller_step(&c, e, false);
    }
    CHECK(close_to(c.i.offset, off0 * pow(exp(-0.05), 20), T(1e-6)), "offset decay");
    gl_sections si, sd;
    gl_controller_in_force(&c, &si, &sd);
    CHECK(si.n == 2 && sd.n == 1 && si.c[0][3] == (double)(gl_real)-1.5 &&
              sd.c[0][0] == (double)(gl_real)10.0,
          "in force");
    /* a refused upload changes nothing */
    double badr[1][5] = {{1, 0, 0, 0, 1}};
    gl_rows rb = gl_rows_array(1, (const double(*)[5])badr);
    gl_dsp_error err;
    CHECK(gl_controller_set_sections(&c, &r2, &rb, &err) == GL_DSP_OUT_OF_RANGE &&
              strcmp(err.field, "derivative") == 0,
          "refused derivative");
    gl_controller_in_force(&c, &si, &sd);
    CHECK(sd.n == 1 && c.d.armed == 0, "nothing changed");
    /* dropping the derivative term */
    CHECK(gl_controller_set_sections(&c, &r2, &none, NULL) == GL_DSP_OK, "no derivative");
    gl_real dprev = c.terms.d;
    gl_controller_step(&c, e, false);
    CHECK(close_to(c.terms.d, dprev * exp(-0.05), T(1e-6)), "derivative term decays away");
}

static void test_chain(void)
{
    gl_chain ch;
    gl_chain_init(&ch);
    CHECK(gl_chain_process(&ch, 1.25) == 1.25, "empty chain is the identity");
    /* a unit-DC-gain low-pass and a notch: bumpless replacement at a held input */
    double lp[1][5] = {{0.1, 0.1, 0, -0.8, 0}};
    double notch[2][5] = {{0.95, -1.8, 0.9, -1.8, 0.85}, {0.5, 0, 0, -0.5, 0}};
    gl_rows rl = gl_rows_array(1, (const double(*)[5])lp);
    gl_rows rn = gl_rows_array(2, (const double(*)[5])notch);
    CHECK(gl_chain_set(&ch, &rl, NULL) == GL_DSP_OK, "chain set");
    for (int k = 0; k < 400; k++) {
        gl_chain_process(&ch, 2.0);
    }
    gl_real y0 = gl_chain_process(&ch, 2.0);
    CHECK(close_to(y0, 2.0, T(1e-6)), "low-pass settled at %g", (double)y0);
    CHECK(gl_chain_set(&ch, &rn, NULL) == GL_DSP_OK, "chain replace");
    double dc = (0.95 - 1.8 + 0.9) / (1 - 1.8 + 0.85) * 1.0;
    gl_real y1 = gl_chain_process(&ch, 2.0);
    CHECK(close_to(y1, 2.0 * dc, T(1e-6)), "starts in the steady state: %g", (double)y1);
    gl_sections s;
    gl_chain_in_force(&ch, &s);
    CHECK(s.n == 2 && s.c[0][1] == (double)(gl_real)-1.8, "chain in force");
    gl_rows none = gl_rows_array(0, NULL);
    CHECK(gl_chain_set(&ch, &none, NULL) == GL_DSP_OK && gl_chain_process(&ch, 3.0) == 3.0,
          "back to the identity");
}

static void test_speed(void)
{
    gl_rows ri = gl_rows_array(1, TUSTIN);
    gl_rows none = gl_rows_array(0, NULL);
    gl_speed s;
    gl_speed_out o;
    CHECK(gl_speed_init(&s, 2.0, 100.0, 3.0, 2.0, 10.0, 0, true, &ri, &none, NULL) == GL_DSP_OK,
          "speed init");
    /* the acceleration limit: 0.1 rad/s per tick */
    gl_speed_tick(&s, 5.0, 0.0, 0.0, false, &o);
    CHECK(close_to(o.speed_demand, 0.1, T(1e-12)) && o.speed_limited && o.accel_limited,
          "limiter: %g", (double)o.speed_demand);
    for (int k = 0; k < 30; k++) {
        gl_speed_tick(&s, 5.0, 0.0, 0.0, false, &o);
    }
    CHECK(close_to(o.speed_demand, 2.0, T(1e-12)) && !o.accel_limited, "speed limit");
    CHECK(o.torque_command == 3.0 && o.saturated, "torque saturates: %g",
          (double)o.torque_command);
    /* the flag fed back: the integral is held while saturated */
    gl_real i0 = o.i;
    gl_speed_tick(&s, 5.0, 0.0, 0.0, false, &o);
    CHECK(o.i == i0, "anti-windup through the speed path");
    /* e-stop: zero torque */
    gl_real t = gl_speed_tick(&s, 5.0, 0.0, 0.0, true, &o);
    CHECK(t == 0 && o.torque_command == 0, "e-stop");
    /* torque mode: straight to the saturation */
    t = gl_torque_tick(&s, -7.0, false, &o);
    CHECK(t == -3.0 && o.torque_saturated && o.saturated, "torque mode saturates");
    t = gl_torque_tick(&s, 1.5, false, &o);
    CHECK(t == 1.5 && !o.saturated, "torque mode");
    /* off: at rest, the limiter at the measured rate */
    gl_speed_off(&s, 0.7, &o);
    CHECK(s.demand == (gl_real)0.7 && s.ctl.terms.i == 0 && s.ctl.i.last_raw == 0, "off");
    /* the chain sits between controller and saturation; subtract_nm after it */
    double half[1][5] = {{0.5, 0, 0, 0, 0}};
    gl_rows rh = gl_rows_array(1, (const double(*)[5])half);
    gl_speed_init(&s, 2.0, 1000.0, 30.0, 1.0, 0.0, 0, true, &ri, &none, NULL);
    gl_chain_set(&s.chain, &rh, NULL);
    t = gl_speed_tick(&s, 1.0, 0.0, 0.25, false, &o);
    CHECK(close_to(t, 0.5 * 1.0 - 0.25, T(1e-12)), "chain and subtraction: %g", (double)t);
}

/* ============================================================================================
 * The plant
 * ========================================================================================== */

/* The host's alias sum (1 - e^-jwT) sum_m G(j w_m) / (j w_m T) (AxisModel::
 * sampled_frequency_response) for G = L (1/(J s)) B e^(-s tau): the resonance fr, zr with the
 * anti-resonance fa, za as a host bi-quad (fa 0: poles only), the torque loop ft, zt. */
static void alias_frf(const gl_plant_config *pc, double tau, double f, long M, double *re,
                      double *im)
{
    double T = 1e-3, w = TAU * f, ws = TAU / T, wr = TAU * pc->res_hz, wa = TAU * pc->anti_hz;
    double wt = TAU * pc->tl_hz;
    double sr = 0, si = 0;
    for (long m = -M; m <= M; m++) {
        double wm = w + ws * (double)m;
        /* G(jwm) / (jwm T) = e^(-j wm tau) L B / (J (j wm)^2 T) */
        double gr = -1.0 / (pc->J * wm * wm * T), gi = 0.0;
        if (pc->res_hz > 0) {
            double nr = wr * wr, ni = 0.0;
            if (pc->anti_hz > 0) {
                nr = (wa * wa - wm * wm) * wr * wr / (wa * wa);
                ni = 2.0 * pc->anti_zeta * wa * wm * wr * wr / (wa * wa);
            }
            double dr = wr * wr - wm * wm, di = 2.0 * pc->res_zeta * wr * wm;
            double d2 = dr * dr + di * di;
            double br = (nr * dr + ni * di) / d2, bi = (ni * dr - nr * di) / d2;
            double tr = gr * br - gi * bi, ti = gr * bi + gi * br;
            gr = tr;
            gi = ti;
        }
        if (pc->tl_hz > 0) {
            double dr = wt * wt - wm * wm, di = 2.0 * pc->tl_zeta * wt * wm;
            double d2 = dr * dr + di * di;
            double lr = wt * wt * dr / d2, li = -wt * wt * di / d2;
            double tr = gr * lr - gi * li, ti = gr * li + gi * lr;
            gr = tr;
            gi = ti;
        }
        double c = cos(-wm * tau), s = sin(-wm * tau);
        sr += gr * c - gi * s;
        si += gr * s + gi * c;
    }
    double hr = 1.0 - cos(-w * T), hi = -sin(-w * T);
    *re = sr * hr - si * hi;
    *im = sr * hi + si * hr;
}

static gl_plant_config plant_cfg(double J, double delay, double fr, double zr, double fa,
                                 double za, double ft, double zt)
{
    gl_plant_config c;
    c.J = J;
    c.delay_s = delay;
    c.res_hz = fr;
    c.res_zeta = zr;
    c.anti_hz = fa;
    c.anti_zeta = za;
    c.tl_hz = ft;
    c.tl_zeta = zt;
    return c;
}

static int plant_init(gl_plant *p, double J, double delay, double fr, double zr)
{
    gl_plant_config c = plant_cfg(J, delay, fr, zr, 0, 0, 0, 0);
    return gl_plant_init(p, &c);
}

/* Least-squares fit of y[k] = a cos + b sin + c + d k over a window: the complex amplitude. */
static void fit_sine(const double *y, int n, double th, int k0, double *re, double *im)
{
    double A[4][5];
    memset(A, 0, sizeof A);
    for (int k = 0; k < n; k++) {
        double kk = (double)(k0 + k);
        double phi[4] = {cos(th * kk), sin(th * kk), 1.0, (double)k / n};
        for (int i = 0; i < 4; i++) {
            for (int j = 0; j < 4; j++) {
                A[i][j] += phi[i] * phi[j];
            }
            A[i][4] += phi[i] * y[k];
        }
    }
    for (int c = 0; c < 4; c++) {
        for (int r = c + 1; r < 4; r++) {
            double f = A[r][c] / A[c][c];
            for (int j = c; j < 5; j++) {
                A[r][j] -= f * A[c][j];
            }
        }
    }
    double x[4];
    for (int r = 3; r >= 0; r--) {
        double s = A[r][4];
        for (int j = r + 1; j < 4; j++) {
            s -= A[r][j] * x[j];
        }
        x[r] = s / A[r][r];
    }
    /* y = Re(G e^(j th k)) = Gr cos - Gi sin */
    *re = x[0];
    *im = -x[1];
}

static double plant_y[20000];

static void test_plant(void)
{
    /* J, delay, resonance, anti-resonance, torque loop */
    gl_plant_config cases[] = {
        plant_cfg(0.52, 2.7e-3, 120.0, 0.05, 0, 0, 0, 0),
        plant_cfg(0.05, 1.0e-3, 60.0, 0.02, 0, 0, 0, 0),
        plant_cfg(1.3, 0.35e-3, 0, 0, 0, 0, 0, 0),
        plant_cfg(0.8, 4.0e-3, 0, 0, 0, 0, 0, 0),
        plant_cfg(0.05, 4.0e-3, 45.0, 0.03, 40.0, 0.05, 250.0, 0.7),
        plant_cfg(0.0567, 5.902e-3, 125.0, 0.03, 122.0, 0.03, 250.0, 0.7),
        plant_cfg(0.2, 0.5e-3, 0, 0, 0, 0, 250.0, 0.7), /* delay below 2 zt / wt: T = 0 */
    };
    double freqs[] = {3.0, 17.5, 55.0, 119.0, 240.0, 430.0};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        gl_plant p;
        const gl_plant_config *pc = &cases[c];
        /* the delay is a model file's delay_s: the torque loop's 2 zt / wt is inside it */
        double tau = pc->delay_s;
        if (pc->tl_hz > 0) {
            tau = fmax(0.0, tau - 2.0 * pc->tl_zeta / (TAU * pc->tl_hz));
        }
        CHECK(gl_plant_init(&p, pc) == 0, "plant init");
        CHECK(fabs(p.transport_s - tau) < 1e-15, "plant %zu transport delay %g, want %g", c,
              p.transport_s, tau);
        for (size_t i = 0; i < sizeof freqs / sizeof freqs[0]; i++) {
            double gr, gi, ar, ai;
            gl_plant_frf(&p, freqs[i], &gr, &gi);
            if (pc->res_hz > 0 || pc->tl_hz > 0) {
                alias_frf(pc, tau, freqs[i], pc->tl_hz > 0 ? 400 : 4000, &ar, &ai);
            } else {
                /* rigid body: (T/J)(e z^(-d-2) + (1 - e) z^(-d-1)) / (1 - z^-1) */
                double T = 1e-3, t = tau / T;
                int d = (int)floor(t + 1e-12);
                double e = t - d, th = TAU * freqs[i] * T;
                double nr = e * cos(-th * (d + 2)) + (1 - e) * cos(-th * (d + 1));
                double ni = e * sin(-th * (d + 2)) + (1 - e) * sin(-th * (d + 1));
                double dr = 1 - cos(-th), di = -sin(-th), d2 = dr * dr + di * di;
                ar = T / pc->J * (nr * dr + ni * di) / d2;
                ai = T / pc->J * (ni * dr - nr * di) / d2;
            }
            double err = hypot(gr - ar, gi - ai) / hypot(ar, ai);
            CHECK(err < 1e-6, "plant %zu FRF at %g Hz: relative error %.3g", c, freqs[i], err);
        }
        /* the time response to a sine equals the FRF (after the resonance settled) */
        double f = 17.5, th = TAU * f * 1e-3;
        int n0 = 3000, n = 8000;
        for (int k = 0; k < n0 + n; k++) {
            double y = gl_plant_step(&p, cos(th * k));
            if (k >= n0) {
                plant_y[k - n0] = y;
            }
        }
        /* y returned by step k is the rate at tick k + 1 */
        double fr, fi, gr, gi;
        fit_sine(plant_y, n, th, n0 + 1, &fr, &fi);
        gl_plant_frf(&p, f, &gr, &gi);
        double err = hypot(fr - gr, fi - gi) / hypot(gr, gi);
        CHECK(err < 1e-6, "plant %zu time response vs FRF: %.3g", c, err);
    }
    /* a held torque: the torque loop settles to it, the mode's DC gain is 1 */
    {
        gl_plant p;
        gl_plant_init(&p, &cases[4]);
        for (int k = 0; k < 2000; k++) {
            gl_plant_step(&p, 0.5);
        }
        CHECK(close_to(gl_plant_torque(&p), 0.5, 1e-9), "torque feedback %g",
              gl_plant_torque(&p));
        double body = p.x[0];
        CHECK(close_to(gl_plant_rate(&p), body, 1e-3 * body), "gyro %g vs body %g",
              gl_plant_rate(&p), body);
    }
    /* the angle integrates the body rate; the noise is seeded and only on the output */
    gl_plant p, q;
    plant_init(&p, 1.0, 0.0, 0.0, 0.0);
    for (int k = 0; k < 1000; k++) {
        gl_plant_step(&p, 1.0);
    }
    CHECK(close_to(gl_plant_rate(&p), 1.0, 1e-12) && close_to(gl_plant_angle(&p), 0.5, 1e-12),
          "rigid body: rate %g angle %g", gl_plant_rate(&p), gl_plant_angle(&p));
    plant_init(&p, 0.5, 1e-3, 100, 0.1);
    plant_init(&q, 0.5, 1e-3, 100, 0.1);
    gl_plant_set_noise(&q, 1e-3, 42);
    double s2 = 0;
    for (int k = 0; k < 4000; k++) {
        double a = gl_plant_step(&p, sin(0.01 * k)), b = gl_plant_step(&q, sin(0.01 * k));
        s2 += (a - b) * (a - b);
    }
    double sd = sqrt(s2 / 4000);
    CHECK(sd > 0.9e-3 && sd < 1.1e-3 && gl_plant_rate(&p) == gl_plant_rate(&q),
          "noise sd %g, state untouched", sd);
    CHECK(plant_init(&p, -1, 0, 0, 0) == -1 && plant_init(&p, 1, 0.2, 0, 0) == -1,
          "plant refuses out-of-range values");
}

/* ============================================================================================
 * Golden vectors
 * ========================================================================================== */

enum {
    K_SWEEP, K_SWEEP_SAMPLE, K_MS, K_MS_SAMPLE, K_BAD_MS, K_CTL, K_CTL_STEP, K_CTL_CHANGE,
    K_CHAIN, K_CHAIN_STEP, K_CHAIN_CHANGE, K_BAD_SECTIONS, K_COUNT
};
static const char *const kinds[K_COUNT] = {
    "sweep",      "sweep_sample",    "multisine",         "multisine_sample",
    "bad_multisine", "controller",   "controller_step",   "controller_change",
    "chain",      "chain_step",      "chain_change",      "bad_sections"};
static long kind_count[K_COUNT];
static int gold_fail;

#define GCHECK(r, cond, ...)                                                                   \
    do {                                                                                       \
        checks++;                                                                              \
        if (!(cond)) {                                                                         \
            failures++;                                                                        \
            gold_fail++;                                                                       \
            if (gold_fail <= 40) {                                                             \
                printf("GOLDEN MISMATCH line %ld (%s): ", (r)->line, (r)->kind);               \
                printf(__VA_ARGS__);                                                           \
                printf("\n");                                                                  \
            }                                                                                  \
        }                                                                                      \
    } while (0)

static int need(golden_rec *r, int ok)
{
    if (!ok) {
        GCHECK(r, 0, "malformed record: %s", golden_error(r));
    }
    return ok;
}

/* A list of 5 x n values as rows. */
static int rows_of(golden_rec *r, const char *key, double rows[16][5], unsigned *n)
{
    double v[80];
    size_t cnt = 0;
    if (!need(r, golden_list(r, key, v, 80, &cnt))) {
        return 0;
    }
    if (cnt % 5) {
        GCHECK(r, 0, "%s: %zu values, not rows of 5", key, cnt);
        return 0;
    }
    *n = (unsigned)(cnt / 5);
    memcpy(rows, v, cnt * sizeof(double));
    return 1;
}

/* ---- stepped sines ---- */
static gl_excitation g_sweep;
static uint64_t g_sweep_k;
static int g_sweep_ok;

/* ---- multisines: samples buffered, checked in both formats when the plan's group ends ---- */
static gl_multisine_plan g_ms;
static int g_ms_open;
static long g_ms_line;
static uint64_t g_ms_k[20000];
static double g_ms_v[20000];
static size_t g_ms_n;

static void ms_flush(void)
{
    if (!g_ms_open) {
        return;
    }
    g_ms_open = 0;
    for (int pass = 0; pass < 2; pass++) {
        static gl_excitation ex;
        gl_excite_init(&ex, 0);
        gl_multisine_info info;
        gl_multisine_check(&g_ms, NULL, &info);
        if (pass == 1 && !info.exact) {
            break; /* already int16: nothing more to check */
        }
        gl_excite_force_int16(pass == 1);
        gl_dsp_error err;
        uint8_t st = gl_excite_start_multisine(&ex, &g_ms, 0, &err);
        gl_excite_force_int16(false);
        golden_rec r;
        memset(&r, 0, sizeof r);
        r.kind = "multisine";
        r.line = g_ms_line;
        GCHECK(&r, st == GL_DSP_OK, "refused (%s)", err.field ? err.field : "?");
        if (st) {
            return;
        }
        while (gl_excite_prepare(&ex, 0)) {
        }
        double bound = gl_multisine_bound(&ex);
        double worst = 0;
        int bad = 0;
        for (size_t i = 0; i < g_ms_n; i++) {
            double got = gl_multisine_value_at(&ex, g_ms_k[i]);
            double want = g_ms_v[i];
            double e = fabs(got - want);
            worst = fmax(worst, e);
            double tol = bound + TOL * fmax(1.0, fabs(want));
            if (sizeof(gl_real) != sizeof(double) && bound == 0) {
                tol = 1e-6 * g_ms.amplitude;
            }
            if (!(e <= tol) && bad++ < 5) {
                char b1[17], b2[17];
                GCHECK(&r, 0, "%s period, multisine_sample k=%llu: expected %.17g (f:%s), got "
                              "%.17g (f:%s), bound %.3g",
                       bound > 0 ? "int16" : "exact", (unsigned long long)g_ms_k[i], want,
                       golden_bits(want, b1), got, golden_bits(got, b2), tol);
            } else {
                checks++;
            }
        }
        /* the samples played tick by tick are the same */
        gl_excite_sample s;
        size_t i = 0;
        for (uint64_t k = 0; i < g_ms_n && k < ex.total; k++) {
            double at = gl_multisine_value_at(&ex, k);
            gl_excite_tick(&ex, &s);
            if (g_ms_k[i] == k) {
                if (s.value != at && bad++ < 5) {
                    GCHECK(&r, 0, "tick %llu differs from value_at", (unsigned long long)k);
                }
                i++;
            }
        }
        printf("  golden multisine line %ld (%s): %zu samples, worst |err| %.3g\n", g_ms_line,
               bound > 0 ? "int16" : "exact", g_ms_n, worst);
        gl_excite_abort(&ex);
    }
}

/* ---- controllers and chains ---- */
static gl_controller g_ctl;
static int g_ctl_ok;
static gl_chain g_chain;
static int g_chain_ok;

static void golden_record(golden_rec *r)
{
    int kind = -1;
    for (int i = 0; i < K_COUNT; i++) {
        if (golden_is(r, kinds[i])) {
            kind = i;
        }
    }
    if (kind != K_MS_SAMPLE) {
        ms_flush();
    }
    if (kind < 0) {
        return; /* a protocol record: protocol_test's */
    }
    kind_count[kind]++;
    switch (kind) {
    case K_SWEEP: {
        double a, b, c, d;
        int64_t cycles, samples;
        if (!need(r, golden_f64(r, "start_hz", &a) && golden_f64(r, "end_hz", &b) &&
                         golden_f64(r, "step_hz", &c) && golden_int(r, "cycles", &cycles) &&
                         golden_f64(r, "amplitude", &d) && golden_int(r, "samples", &samples))) {
            g_sweep_ok = 0;
            return;
        }
        gl_sweep_plan p = {a, b, c, (uint16_t)cycles, d};
        gl_excite_init(&g_sweep, 0);
        gl_dsp_error err;
        uint8_t st = gl_excite_start_sweep(&g_sweep, &p, 0, &err);
        GCHECK(r, st == GL_DSP_OK, "sweep refused (%s)", err.field ? err.field : "?");
        g_sweep_ok = st == GL_DSP_OK;
        if (g_sweep_ok) {
            GCHECK(r, g_sweep.total == (uint64_t)samples, "samples: expected %lld, got %llu",
                   (long long)samples, (unsigned long long)g_sweep.total);
            GCHECK(r, gl_excite_duration_s(&g_sweep) == (double)samples * 1e-3, "duration");
        }
        g_sweep_k = 0;
        break;
    }
    case K_SWEEP_SAMPLE: {
        int64_t k;
        double f, v;
        if (!g_sweep_ok || !need(r, golden_int(r, "k", &k) && golden_f64(r, "f_hz", &f) &&
                                        golden_f64(r, "value", &v))) {
            return;
        }
        if ((uint64_t)k < g_sweep_k) {
            GCHECK(r, 0, "samples out of order");
            return;
        }
        gl_excite_sample s;
        memset(&s, 0, sizeof s);
        while (g_sweep_k <= (uint64_t)k) {
            gl_excite_tick(&g_sweep, &s);
            g_sweep_k++;
        }
        char b1[17], b2[17];
        GCHECK(r, s.playing && close_to(s.value, v, TOL) && s.f_hz == f,
               "sweep_sample k=%lld: expected value %.17g (f:%s) at %.17g Hz, got %.17g (f:%s) at "
               "%.17g Hz",
               (long long)k, v, golden_bits(v, b1), f, s.value, golden_bits(s.value, b2), s.f_hz);
        break;
    }
    case K_MS: {
        double a, b, c, d;
        int64_t periods, transient, samples, period;
        if (!need(r, golden_f64(r, "start_hz", &a) && golden_f64(r, "end_hz", &b) &&
                         golden_f64(r, "step_hz", &c) && golden_f64(r, "amplitude", &d) &&
                         golden_int(r, "periods", &periods) &&
                         golden_int(r, "transient", &transient) &&
                         golden_int(r, "samples", &samples) && golden_int(r, "period", &period))) {
            return;
        }
        g_ms = msplan(a, b, c, d, (int)periods, (int)transient);
        gl_multisine_info info;
        gl_dsp_error err;
        uint8_t st = gl_multisine_check(&g_ms, &err, &info);
        GCHECK(r, st == GL_DSP_OK, "multisine refused (%s)", err.field ? err.field : "?");
        if (st) {
            return;
        }
        GCHECK(r, info.total == (uint64_t)samples && info.period == (uint32_t)period,
               "expected samples %lld period %lld, got %llu %u", (long long)samples,
               (long long)period, (unsigned long long)info.total, info.period);
        g_ms_open = 1;
        g_ms_line = r->line;
        g_ms_n = 0;
        break;
    }
    case K_MS_SAMPLE: {
        int64_t k;
        double v;
        if (!g_ms_open || !need(r, golden_int(r, "k", &k) && golden_f64(r, "value", &v))) {
            return;
        }
        if (g_ms_n < sizeof g_ms_k / sizeof g_ms_k[0]) {
            g_ms_k[g_ms_n] = (uint64_t)k;
            g_ms_v[g_ms_n] = v;
            g_ms_n++;
        }
        break;
    }
    case K_BAD_MS: {
        double a, b, c, d;
        int64_t periods, transient;
        char field[64];
        if (!need(r, golden_f64(r, "start_hz", &a) && golden_f64(r, "end_hz", &b) &&
                         golden_f64(r, "step_hz", &c) && golden_f64(r, "amplitude", &d) &&
                         golden_int(r, "periods", &periods) &&
                         golden_int(r, "transient", &transient) &&
                         golden_word(r, "field", field, sizeof field))) {
            return;
        }
        gl_multisine_plan p = msplan(a, b, c, d, (int)periods, (int)transient);
        gl_dsp_error err;
        memset(&err, 0, sizeof err);
        uint8_t st = gl_multisine_check(&p, &err, NULL);
        GCHECK(r, st == GL_DSP_OUT_OF_RANGE && err.field && strcmp(err.field, field) == 0,
               "expected refusal naming %s, got status %u naming %s", field, st,
               err.field ? err.field : "nothing");
        break;
    }
    case K_CTL: {
        double kp, ki, kd, limit, ri[16][5], rd[16][5];
        int64_t aw;
        unsigned ni, nd;
        g_ctl_ok = 0;
        if (!need(r, golden_f64(r, "kp", &kp) && golden_f64(r, "ki", &ki) &&
                         golden_f64(r, "kd", &kd) && golden_f64(r, "limit", &limit) &&
                         golden_int(r, "anti_windup", &aw)) ||
            !rows_of(r, "integral", ri, &ni) || !rows_of(r, "derivative", rd, &nd)) {
            return;
        }
        gl_rows gi = gl_rows_array(ni, (const double(*)[5])ri);
        gl_rows gd = gl_rows_array(nd, (const double(*)[5])rd);
        gl_dsp_error err;
        uint8_t st = gl_controller_init(&g_ctl, kp, ki, kd, limit, aw != 0, &gi, &gd, &err);
        GCHECK(r, st == GL_DSP_OK, "controller refused: %s section %u %s", err.field ? err.field : "?",
               err.section, err.coeff ? err.coeff : "");
        g_ctl_ok = st == GL_DSP_OK;
        break;
    }
    case K_CTL_STEP: {
        double e, u, p, i, d;
        int64_t sat;
        if (!g_ctl_ok || !need(r, golden_f64(r, "e", &e) && golden_int(r, "sat", &sat) &&
                                      golden_f64(r, "u", &u) && golden_f64(r, "p", &p) &&
                                      golden_f64(r, "i", &i) && golden_f64(r, "d", &d))) {
            return;
        }
        gl_real got = gl_controller_step(&g_ctl, (gl_real)e, sat != 0);
        const gl_terms *t = &g_ctl.terms;
        worst_loop_rel = fmax(worst_loop_rel, fabs((double)got - u) / fmax(1.0, fabs(u)));
        char b1[17], b2[17];
        GCHECK(r, close_to(got, u, TOL_LOOP), "u: expected %.17g (f:%s), got %.17g (f:%s)", u,
               golden_bits(u, b1), (double)got, golden_bits((double)got, b2));
        GCHECK(r, close_to(t->p, p, TOL_LOOP), "p: expected %.17g, got %.17g", p, (double)t->p);
        GCHECK(r, close_to(t->i, i, TOL_LOOP), "i: expected %.17g (f:%s), got %.17g (f:%s)", i,
               golden_bits(i, b1), (double)t->i, golden_bits((double)t->i, b2));
        GCHECK(r, close_to(t->d, d, TOL_LOOP), "d: expected %.17g (f:%s), got %.17g (f:%s)", d,
               golden_bits(d, b1), (double)t->d, golden_bits((double)t->d, b2));
        break;
    }
    case K_CTL_CHANGE: {
        double kp, ki, kd, ri[16][5], rd[16][5];
        unsigned ni, nd;
        if (!g_ctl_ok ||
            !need(r, golden_f64(r, "kp", &kp) && golden_f64(r, "ki", &ki) &&
                         golden_f64(r, "kd", &kd)) ||
            !rows_of(r, "integral", ri, &ni) || !rows_of(r, "derivative", rd, &nd)) {
            return;
        }
        /* as the host: the gains (SetParam), then the sections (SetControllerSos) */
        gl_controller_set_gains(&g_ctl, kp, ki, kd);
        gl_rows gi = gl_rows_array(ni, (const double(*)[5])ri);
        gl_rows gd = gl_rows_array(nd, (const double(*)[5])rd);
        gl_dsp_error err;
        uint8_t st = gl_controller_set_sections(&g_ctl, &gi, &gd, &err);
        GCHECK(r, st == GL_DSP_OK, "change refused (%s)", err.field ? err.field : "?");
        break;
    }
    case K_CHAIN:
    case K_CHAIN_CHANGE: {
        double rows[16][5];
        unsigned n;
        if (kind == K_CHAIN) {
            gl_chain_init(&g_chain);
            g_chain_ok = 0;
        }
        if (!rows_of(r, "sections", rows, &n)) {
            return;
        }
        gl_rows gr = gl_rows_array(n, (const double(*)[5])rows);
        gl_dsp_error err;
        uint8_t st = gl_chain_set(&g_chain, &gr, &err);
        GCHECK(r, st == GL_DSP_OK, "chain refused (%s)", err.field ? err.field : "?");
        g_chain_ok = st == GL_DSP_OK;
        break;
    }
    case K_CHAIN_STEP: {
        double x, y;
        if (!g_chain_ok || !need(r, golden_f64(r, "x", &x) && golden_f64(r, "y", &y))) {
            return;
        }
        gl_real got = gl_chain_process(&g_chain, (gl_real)x);
        worst_loop_rel = fmax(worst_loop_rel, fabs((double)got - y) / fmax(1.0, fabs(y)));
        char b1[17], b2[17];
        GCHECK(r, close_to(got, y, TOL_LOOP), "y: expected %.17g (f:%s), got %.17g (f:%s)", y,
               golden_bits(y, b1), (double)got, golden_bits((double)got, b2));
        break;
    }
    case K_BAD_SECTIONS: {
        char which[32], field[64];
        double rows[16][5];
        unsigned n;
        if (!need(r, golden_word(r, "which", which, sizeof which) &&
                         golden_word(r, "field", field, sizeof field)) ||
            !rows_of(r, "sections", rows, &n)) {
            return;
        }
        enum gl_cascade c = strcmp(which, "integral") == 0     ? GL_CASCADE_INTEGRAL
                            : strcmp(which, "derivative") == 0 ? GL_CASCADE_DERIVATIVE
                                                               : GL_CASCADE_CHAIN;
        gl_rows gr = gl_rows_array(n, (const double(*)[5])rows);
        gl_dsp_error err;
        memset(&err, 0, sizeof err);
        uint8_t st = gl_sections_check(&gr, c, &err);
        GCHECK(r, st != GL_DSP_OK && err.field && strcmp(err.field, field) == 0,
               "expected refusal naming %s, got status %u naming %s", field, st,
               err.field ? err.field : "nothing");
        break;
    }
    default:
        break;
    }
}

static void test_golden(void)
{
    golden_file g;
    if (!golden_open_default(&g)) {
        failures++;
        printf("FAIL: the golden vectors (test/golden/vectors.txt) are missing: the numeric "
               "records cannot be checked (regenerate them with GOLDEN_UPDATE=1 cargo test "
               "--test integration device_kit_golden)\n");
        return;
    }
    printf("golden vectors: %s\n", g.path);
    golden_rec r;
    while (golden_next(&g, &r)) {
        golden_record(&r);
    }
    ms_flush();
    golden_close(&g);
    for (int i = 0; i < K_COUNT; i++) {
        checks++;
        if (kind_count[i] == 0) {
            failures++;
            printf("FAIL: the golden vectors hold no '%s' record\n", kinds[i]);
        }
    }
    printf("  golden numeric records: ");
    for (int i = 0; i < K_COUNT; i++) {
        printf("%s %ld%s", kinds[i], kind_count[i], i + 1 < K_COUNT ? ", " : "\n");
    }
    printf("  golden controller/chain outputs: worst |got - ref| / max(1, |ref|) = %.3g\n",
           worst_loop_rel);
    printf("  golden mismatches: %d\n", gold_fail);
}

int main(void)
{
    printf("dsp_test (%s build)\n", sizeof(gl_real) == sizeof(double) ? "double" : "float");
    test_sweep();
    test_multisine();
    test_sections();
    test_controller();
    test_chain();
    test_speed();
    test_plant();
    test_golden();
    printf("dsp_test: %d checks, %d failures\n", checks, failures);
    return failures ? 1 : 0;
}
