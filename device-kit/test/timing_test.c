/*
 * timing_test.c — host measurement of the kit's numerics per 1 kHz tick (no timed
 * assertions: it prints microseconds, and fails only if a step stops working):
 *   - one axis's tick with the largest sections (integral 12, derivative 12, chain 8) while
 *     the thesis traverse multisine (5-200 Hz, 0.25 Hz: N 4000, 781 lines) plays in the speed
 *     loop: gl_excite_tick + gl_speed_tick, worst and median over 200 000 ticks;
 *   - the same with a stepped sine (one sin per tick);
 *   - the multisine's preparation: one shot, and the longest gl_excite_prepare call with a
 *     budget of 20 000 work units.
 * The Cortex-M4F estimates from operation counts are in include/gimbal_dsp.h ("Timing").
 */
#define _POSIX_C_SOURCE 199309L
#include "gimbal_dsp.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e6 + (double)ts.tv_nsec * 1e-3;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

#define TICKS 200000
#define REPS 3
static double dt[TICKS];

/* Stable sections with poles near z = 1, like an Oustaloup cascade. */
static void sections(double rows[][5], unsigned n, double r0, int integrator)
{
    for (unsigned k = 0; k < n; k++) {
        double p = r0 + (0.95 - r0) * k / (n > 1 ? n - 1 : 1), z = p - 0.02;
        rows[k][0] = 1.0;
        rows[k][1] = -(z + 0.3);
        rows[k][2] = 0.3 * z;
        rows[k][3] = -(p + 0.2);
        rows[k][4] = 0.2 * p;
    }
    if (integrator) {
        rows[0][0] = 0.5e-3;
        rows[0][1] = 0.5e-3;
        rows[0][2] = 0.0;
        rows[0][3] = -1.0;
        rows[0][4] = 0.0;
    }
}

static double sink;

static void report(const char *what, double *t, int n)
{
    qsort(t, (size_t)n, sizeof t[0], cmp_double);
    printf("  %-36s median %6.3f us, 99.9%% %6.3f us, worst %6.3f us (min of %d runs)\n", what,
           t[n / 2],
           t[(int)(n * 0.999)], t[n - 1], REPS);
}

/* The same TICKS ticks REPS times from the same state; each tick's time is its minimum over
 * the repetitions, which removes the host scheduler's interruptions (they rarely hit the same
 * tick every time). */
static double dmin[TICKS];

static int run(gl_excitation *ex, gl_speed *sp, const char *what)
{
    static gl_excitation ex0;
    static gl_speed sp0;
    ex0 = *ex;
    sp0 = *sp;
    for (int k = 0; k < TICKS; k++) {
        dmin[k] = 1e30;
    }
    for (int rep = 0; rep < REPS; rep++) {
        *ex = ex0;
        *sp = sp0;
        double rate = 0.0;
        for (int k = 0; k < TICKS; k++) {
            double t0 = now_us();
            gl_excite_sample s;
            gl_excite_tick(ex, &s);
            gl_speed_out o;
            gl_real torque = gl_speed_tick(sp, (gl_real)(0.2 + (s.loop ? s.value : 0.0)),
                                           (gl_real)rate, 0, false, &o);
            double t1 = now_us();
            dt[k] = t1 - t0;
            dmin[k] = dt[k] < dmin[k] ? dt[k] : dmin[k];
            /* a crude plant outside the timed part: a damped integrator */
            rate = 0.999 * rate + 1e-3 * (double)torque;
            sink += (double)torque;
        }
    }
    report(what, dmin, TICKS);
    return 0;
}

int main(void)
{
    static double ri[12][5], rd[12][5], rc[8][5];
    sections(ri, 12, 0.9999, 1);
    sections(rd, 12, 0.5, 0);
    sections(rc, 8, 0.3, 0);
    gl_rows gi = gl_rows_array(12, (const double(*)[5])ri);
    gl_rows gd = gl_rows_array(12, (const double(*)[5])rd);
    gl_rows gc = gl_rows_array(8, (const double(*)[5])rc);
    static gl_speed sp;
    gl_dsp_error err;
    int fail = 0;
    if (gl_speed_init(&sp, 5.0, 500.0, 20.0, 0.6, 12.0, 0.002, true, &gi, &gd, &err) ||
        gl_chain_set(&sp.chain, &gc, &err)) {
        printf("timing_test: sections refused: %s section %u %s\n", err.field, err.section,
               err.coeff ? err.coeff : "");
        return 1;
    }
    printf("timing_test (%s build): one axis, sections 12 + 12 + 8\n",
           sizeof(gl_real) == sizeof(double) ? "double" : "float");

    /* the multisine's preparation */
    gl_multisine_plan ms = {5.0, 200.0, 0.25, 1.0, 60, 1};
    static gl_excitation ex;
    gl_excite_init(&ex, 0);
    gl_multisine_info info;
    gl_multisine_check(&ms, NULL, &info);
    double best = 1e30;
    for (int rep = 0; rep < 5; rep++) {
        gl_excite_abort(&ex);
        if (gl_excite_start_multisine(&ex, &ms, 1u /* closed speed */, &err)) {
            printf("timing_test: multisine refused: %s\n", err.field);
            return 1;
        }
        double t0 = now_us();
        while (gl_excite_prepare(&ex, 0)) {
        }
        double t = now_us() - t0;
        best = t < best ? t : best;
    }
    printf("  multisine preparation (N %u = %u x %u, K %u, %s, %u units): one shot %.0f us "
           "(%.1f ns/unit)\n",
           info.period, info.n1, info.n2, info.lines, info.exact ? "exact" : "int16", info.work,
           best, 1e3 * best / info.work);
    /* incremental: per call the minimum over REPS preparations (the calls are the same) */
    static double call_us[4096];
    int calls = 0;
    for (int rep = 0; rep < REPS; rep++) {
        gl_excite_abort(&ex);
        gl_excite_start_multisine(&ex, &ms, 1u /* closed speed */, &err);
        int c = 0;
        for (;;) {
            double t0 = now_us();
            int more = gl_excite_prepare(&ex, 20000);
            double t = now_us() - t0;
            if (c < 4096) {
                call_us[c] = rep == 0 || t < call_us[c] ? t : call_us[c];
            }
            c++;
            if (!more) {
                break;
            }
        }
        calls = c;
    }
    double worst_call = 0.0;
    for (int c = 0; c < calls && c < 4096; c++) {
        worst_call = call_us[c] > worst_call ? call_us[c] : worst_call;
    }
    printf("  incremental preparation, budget 20000 units: %d calls, longest %.1f us (min of %d "
           "runs)\n",
           calls, worst_call, REPS);
    fail |= ex.state != GL_EX_MULTISINE;

    run(&ex, &sp, "tick: multisine + speed path");
    gl_excite_abort(&ex);

    gl_sweep_plan sw = {5.0, 200.0, 0.25, 25, 1.0};
    gl_excite_start_sweep(&ex, &sw, 1u /* closed speed */, &err);
    run(&ex, &sp, "tick: stepped sine + speed path");
    gl_excite_abort(&ex);
    run(&ex, &sp, "tick: speed path alone");
    printf("timing_test: %s (sink %g)\n", fail ? "FAILED" : "done", sink);
    return fail;
}
