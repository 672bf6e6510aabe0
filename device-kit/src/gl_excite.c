/*
 * gl_excite.c — the excitations a servo unit plays itself (docs/protocol.md §4 StartSweep,
 * StartMultisine, "The multisine"): the stepped sine of analysis::sweep and the Schroeder
 * multisine of analysis::multisine, checked as the host's plans are and played sample for
 * sample as the host's schedules (value_at_sample).
 *
 * Stepped sine: O(1) per tick, amplitude * sin(2 pi f (j ts)) from the in-step index, as
 * SweepSchedule::value_in_step (no phase accumulation); a float build takes the phase in
 * 64-bit fixed-point turns, j (f ts 2^64), so its tick needs no soft double.
 *
 * Multisine: one period is prepared at start into the unit's store (see gimbal_dsp.h for the
 * formats, limits and costs) and read back one sample per tick. The host computes
 *     unit[n] = sum_k cos(2 pi m_k n / N + phi_k),   phi_k = -pi k (k - 1) / K,
 *     peak = max |unit[n]|,  n0 = argmin_n |S(n) - mean(S)|,  S(n) = sum_{j<n} unit[j],
 *     table[j] = amplitude / peak * unit[(j + n0) mod N]
 * directly (O(K N) with O(N) buffers). Here, in the 8000-byte store:
 *   - unit[n] = Re sum_m a_m W^(m n) (W = e^(i 2 pi / N), a = e^(i phi)) is a DFT of the line
 *     coefficients, evaluated in two stages: N = N1 N2, n = n1 + N1 n2, m = j2 + N2 j1:
 *         unit[n1 + N1 n2] = Re sum_j2 W_N2^(j2 n2) [W_N^(j2 n1) sum_j1 a_m W_N1^(j1 n1)],
 *     one "column" n1 at a time: K multiply-adds into N2 buckets, a twiddle, then an N2-point
 *     DFT (radix-2 FFT when N2 is a power of two) giving the column's N2 samples;
 *   - S(n) - mean(S) = Re sum_m b_m W^(m n) with b_m = a_m / (W^m - 1) = a_m (-1/2 - i/2
 *     cot(pi m / N)) (a geometric sum; no line at DC, so the mean is -Re sum b_m): a second
 *     multisine evaluated in the same columns, so the start sample needs no O(N) buffer;
 *   - pass 1 finds the peak and n0; in the single-precision kernel the start candidates within
 *     the float evaluation's error bound of the best are re-evaluated in double ("refine"),
 *     so that n0 is the host's (up to the host's own rounding, ~1e-12);
 *   - pass 2 writes the samples column by column: slot(n) = (n mod N1) N2 + n div N1, which
 *     the playback computes for each sample (ms_value). The preparation's tables sit at the end
 *     of the store; the last columns, whose samples overwrite them, recompute on the fly only
 *     the tables already overwritten (the tail holds them cheapest first);
 *   - every angle is 2 pi t / m for integers: sin and cos come from an exact reduction to the
 *     first octant and a Taylor polynomial (turn_d, turn_f), no libm argument reduction.
 *
 * C99, no heap, no stdio.
 */
#include "gimbal_dsp.h"

#include "gl_build.h"
#include "gl_math.h"

#include <math.h>
#include <string.h>

#define GL_PI 3.14159265358979323846
#define GL_TAU 6.283185307179586
#define GRID_TOL 1e-9
#define WHOLE_TOL 1e-9
#define MIN_WINDOW_SAMPLES 12
#define MAX_CANDIDATES 8

/* ==========================================================================================
 * Errors
 * ======================================================================================== */

GL_NOINLINE static uint8_t refuse_args(gl_dsp_error *err, uint8_t code, const char *field,
                                       double value, const char *allowed, double a0, double a1)
{
    if (err) {
        err->code = code;
        err->section = 0;
        err->field = field;
        err->coeff = NULL;
        err->value = value;
        err->value_text = NULL;
        err->allowed = allowed;
        err->args[0] = a0;
        err->args[1] = a1;
    }
    return code;
}

/* Most refusals have no %n argument. */
GL_NOINLINE static uint8_t refuse(gl_dsp_error *err, uint8_t code, const char *field,
                                  double value, const char *allowed)
{
    return refuse_args(err, code, field, value, allowed, 0.0, 0.0);
}

static void ok(gl_dsp_error *err)
{
    if (err) {
        memset(err, 0, sizeof *err);
    }
}

GL_NOINLINE static int positive(double v)
{
    return gli_finite(v) && v > 0.0;
}

/* analysis::sweep::check_band at ts = 1e-3. */
static uint8_t check_band(double start, double end, double step, gl_dsp_error *err)
{
    if (!positive(start)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "start_hz", start, "a finite number > 0");
    }
    if (!(gli_finite(end) && end > start)) {
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "end_hz", end,
                      "a finite frequency above start_hz = %n", start, 0);
    }
    if (end >= 0.5 / GL_TS_S) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "end_hz", end,
                      "below the Nyquist frequency 500 Hz of the 1000 Hz rate");
    }
    if (!positive(step)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", step, "a finite number > 0");
    }
    return GL_DSP_OK;
}

/* ==========================================================================================
 * Stepped sine
 * ======================================================================================== */

/* Samples covering at least `cycles` periods of f (SweepPlan's samples_for), saturating. */
static uint64_t samples_for(uint32_t cycles, double f_hz)
{
    double v = gli_ceil((double)cycles / (f_hz * GL_TS_S) - GRID_TOL);
    if (!(v > 0.0)) {
        return 0;
    }
    if (v >= 18446744073709551615.0) {
        return UINT64_MAX;
    }
    return (uint64_t)v;
}

#ifdef GL_REAL_FLOAT
/* The stepped sine's phase step as a fraction of a turn in 64-bit fixed point, f ts 2^64
 * (f ts < 1/2): the phase of sample j is j dphase mod 2^64, exact integer arithmetic. */
static uint64_t turn_step(double f_hz)
{
    return (uint64_t)(f_hz * GL_TS_S * 18446744073709551616.0);
}
#endif

uint8_t gl_sweep_check(const gl_sweep_plan *p, gl_dsp_error *err, uint64_t *total,
                       uint32_t *steps_out)
{
    uint8_t st = check_band(p->start_hz, p->end_hz, p->step_hz, err);
    if (st) {
        return st;
    }
    double steps = (p->end_hz - p->start_hz) / p->step_hz;
    if (steps + 1.0 > (double)GL_MAX_SWEEP_STEPS) {
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a step giving at most 100000 frequencies between %n and %n Hz",
                      p->start_hz, p->end_hz);
    }
    if (p->cycles < 1) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "cycles", 0.0, "a whole number \xe2\x89\xa5 1");
    }
    uint32_t cycles = p->cycles;
    uint32_t settle = cycles / 5 < cycles - 1 ? cycles / 5 : cycles - 1;
    if (!positive(p->amplitude)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "amplitude", p->amplitude,
                      "a finite number > 0");
    }
    double window = (double)(cycles - settle) / (p->end_hz * GL_TS_S);
    if (window < (double)MIN_WINDOW_SAMPLES) {
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "cycles", (double)cycles,
                      "enough cycles after settling for 12 samples at end_hz = %n Hz "
                      "(at least %n)",
                      p->end_hz,
                      gli_ceil((double)MIN_WINDOW_SAMPLES * p->end_hz * GL_TS_S) + (double)settle);
    }
    uint32_t n = (uint32_t)gli_floor((p->end_hz - p->start_hz) / p->step_hz + GRID_TOL) + 1u;
    uint64_t sum = 0;
    for (uint32_t i = 0; i < n; i++) {
        double f = p->start_hz + (double)i * p->step_hz;
        uint64_t s = samples_for(cycles, f);
        if (s > GL_MAX_SWEEP_SAMPLES - sum) {
            if (err) {
                refuse(err, GL_DSP_OUT_OF_RANGE, "sweep length", 0.0,
                       "at most that many (lower cycles or raise start_hz)");
                err->value_text = "over 1099511627776 samples";
            }
            return GL_DSP_OUT_OF_RANGE;
        }
        sum += s;
    }
    if (total) {
        *total = sum;
    }
    if (steps_out) {
        *steps_out = n;
    }
    ok(err);
    return GL_DSP_OK;
}

/* ==========================================================================================
 * sin and cos of exact fractions of a turn (no libm: every angle the multisine needs is
 * 2 pi t / m for integers, reduced exactly to the first octant, then a Taylor polynomial)
 * ======================================================================================== */

#define HALF_PI 1.57079632679489661923

/* 1 / ((2k)(2k+1)) and 1 / ((2k-1)(2k)) */
static const double SIN_D[8] = {1.0 / 6, 1.0 / 20, 1.0 / 42, 1.0 / 72, 1.0 / 110, 1.0 / 156,
                                1.0 / 210, 1.0 / 272};
static const double COS_D[9] = {1.0 / 2,   1.0 / 12,  1.0 / 30,  1.0 / 56, 1.0 / 90,
                                1.0 / 132, 1.0 / 182, 1.0 / 240, 1.0 / 306};
static const float SIN_F[5] = {1.0f / 6, 1.0f / 20, 1.0f / 42, 1.0f / 72, 1.0f / 110};
static const float COS_F[6] = {1.0f / 2, 1.0f / 12, 1.0f / 30, 1.0f / 56, 1.0f / 90, 1.0f / 132};

/* Quadrant q and the octant's angle as r / m of a right angle; swap: y = pi/2 - that. */
static void turn_reduce(uint32_t t, uint32_t m, uint32_t *q, uint32_t *r, int *swap)
{
    /* m <= 2^24 (every caller), so 4 t and 2 r fit 32 bits */
    uint32_t t4 = 4u * (t % m);
    *q = t4 / m;
    *r = t4 % m;
    *swap = 2u * *r > m;
    if (*swap) {
        *r = m - *r;
    }
}

#define TURN_FINISH(T)                                                                         \
    T c0, s0;                                                                                  \
    if (swap) {                                                                                \
        c0 = sy;                                                                               \
        s0 = cy;                                                                               \
    } else {                                                                                   \
        c0 = cy;                                                                               \
        s0 = sy;                                                                               \
    }                                                                                          \
    switch (q & 3u) {                                                                          \
    case 0:                                                                                    \
        *c = c0;                                                                               \
        *s = s0;                                                                               \
        break;                                                                                 \
    case 1:                                                                                    \
        *c = -s0;                                                                              \
        *s = c0;                                                                               \
        break;                                                                                 \
    case 2:                                                                                    \
        *c = -c0;                                                                              \
        *s = -s0;                                                                              \
        break;                                                                                 \
    default:                                                                                   \
        *c = s0;                                                                               \
        *s = -c0;                                                                              \
        break;                                                                                 \
    }

/* cos and sin of 2 pi t / m, double (a few ulps). */
static void turn_d(uint32_t t, uint32_t m, double *c, double *s)
{
    uint32_t q, r;
    int swap;
    turn_reduce(t, m, &q, &r, &swap);
    double y = HALF_PI * (double)r / (double)m, y2 = y * y;
    double ps = 1.0, pc = 1.0;
    for (int k = 8; k >= 0; k--) { /* both Horner chains, each in its own order */
        pc = 1.0 - y2 * COS_D[k] * pc;
        if (k < 8) {
            ps = 1.0 - y2 * SIN_D[k] * ps;
        }
    }
    double sy = y * ps, cy = pc;
    TURN_FINISH(double)
}

/* cos and sin of 2 pi t / m, float (about an ulp). */
static void turn_f(uint32_t t, uint32_t m, float *c, float *s)
{
    uint32_t q, r;
    int swap;
    turn_reduce(t, m, &q, &r, &swap);
    float y = (float)HALF_PI * ((float)r / (float)m), y2 = y * y;
    float ps = 1.0f, pc = 1.0f;
    for (int k = 4; k >= 0; k--) {
        ps = 1.0f - y2 * SIN_F[k] * ps;
    }
    for (int k = 5; k >= 0; k--) {
        pc = 1.0f - y2 * COS_F[k] * pc;
    }
    float sy = y * ps, cy = pc;
    TURN_FINISH(float)
}

/* ==========================================================================================
 * The unit's multisine store and the preparation's state (one multisine at a time)
 *
 * The period sits in `ms` column by column: slot(n) = (n mod N1) N2 + n div N1, so that the
 * N2 samples of one column of the factorized evaluation are contiguous. The preparation's
 * tables (W_N1, W_N2, W_N^r, the Schroeder phase tables) sit at the end of `ms`, where the
 * last columns go: those columns are computed last, without the tables (sin/cos on the fly,
 * turn_f), once every column that needs them is done. Pass 1 keeps cot(pi m / N) and its
 * second accumulator at the start of `ms` (nothing is written there before pass 2), the
 * refinement its few doubles too. `acc` holds the column's accumulator.
 * ======================================================================================== */

#define GL_MS_ACC_BYTES 320u

static union {
    double d[GL_MS_STORE_BYTES / sizeof(double)];
    float f[GL_MS_STORE_BYTES / sizeof(float)];
    int16_t q[GL_MS_STORE_BYTES / sizeof(int16_t)];
} ms;

static union {
    double d[GL_MS_ACC_BYTES / sizeof(double)];
    float f[GL_MS_ACC_BYTES / sizeof(float)];
} acc;

enum { PH_IDLE = 0, PH_SETUP, PH_PASS1, PH_REFINE, PH_PASS2, PH_DONE };

typedef struct cand {
    uint32_t n;
    float d; /* |S(n) - mean| (x 2), as the pass evaluated it */
} cand;

typedef struct layout {
    uint8_t exact;       /* period stored as gl_real (else int16) */
    uint8_t dkernel;     /* double kernel with the host's phases (else float kernel) */
    uint8_t esize;       /* bytes per stored sample */
    uint16_t n1, n2;
    uint16_t B, NH;      /* float kernel: Schroeder phases e^(-i pi (u B + v) / K) */
    uint16_t first_sf;   /* first column computed without tables */
    uint32_t tail;       /* bytes of tables at the end of the store */
    uint32_t work;
} layout;

static struct prep {
    const gl_excitation *owner;
    uint8_t phase;
    layout L;
    uint32_t N, K, first;
    uint32_t o_ta, o_tb, o_tc, o_th, o_tl, o_yb; /* in units of the kernel's real type */
    uint32_t col;
    uint32_t n0;
    double amplitude;
    gl_real peak;        /* in gl_real: no soft double per sample on a float unit */
    float sum_abs_b;     /* sum |b'_m| = sum 1 / sin(pi m / N): the candidates' margin */
    cand best[MAX_CANDIDATES];
    uint8_t nbest, ncand;
    uint32_t rline;      /* refinement: next line */
} prep;

/* The refinement's state, at the start of the store between the passes. */
typedef struct refine_state {
    double acc[MAX_CANDIDATES];
    double w[MAX_CANDIDATES][2];    /* W^(m n_c) */
    double step[MAX_CANDIDATES][2]; /* W^(n_c) */
    double wm[2];                   /* W^m */
    double w1[2];                   /* W */
} refine_state;

#ifndef GL_NO_TEST_HOOKS
static int force_int16;

void gl_excite_force_int16(bool on)
{
    force_int16 = on ? 1 : 0;
}
#else
#define force_int16 0
#endif

/* ---- layout and factorization ---- */

static uint32_t isqrt_ceil(uint32_t v)
{
    uint32_t r = 0;
    while (r * r < v) {
        r++;
    }
    return r;
}

static int pow2(uint32_t n)
{
    return n >= 4u && (n & (n - 1u)) == 0;
}

static uint32_t log2u(uint32_t n)
{
    uint32_t l = 0;
    while ((1u << l) < n) {
        l++;
    }
    return l;
}

/* Work units of column c of a pass (a sin/cos computed on the fly ~ 5 units). */
static uint32_t col_work(const layout *L, uint32_t K, uint32_t c, int pass)
{
    uint32_t n1 = L->n1, n2 = L->n2, sz = L->dkernel ? 8u : 4u;
    /* the outer stage: a DFT of n2 points (an FFT for a power of two), 1 or 2 of them */
    uint32_t outer = pow2(n2) ? n2 * log2u(n2) : n2 * n2;
    uint32_t w = pass == 1 ? 3u * K + 2u * outer + 4u * n2 : 2u * K + outer + 2u * n2;
    if (pass == 2 && c >= L->first_sf) {
        uint32_t lim = (c + 1u) * n2 * L->esize, o = GL_MS_STORE_BYTES - L->tail;
        uint32_t o_tc = o + 2u * sz * n1, o_tb = o_tc + 2u * sz * n2, o_th = o_tb + 2u * sz * n2;
        w += 5u * (K / n2 + 1u);           /* TA gone */
        w += o_tc < lim ? 5u * n2 : 0u;    /* TC */
        w += o_tb < lim ? 5u * (pow2(n2) ? n2 : n2 * n2) : 0u; /* TB */
        w += o_th < lim && !L->dkernel ? 5u * K : 0u; /* TH, TL */
    }
    return w;
}

/* Work units (about a complex multiply-add) of a layout; 0 if it does not fit. */
static uint32_t layout_try(uint32_t N, uint32_t K, uint32_t n1, uint32_t n2, int dkernel,
                           uint32_t esize, layout *L)
{
    uint32_t sz = dkernel ? 8u : 4u; /* the kernel's real type */
    uint32_t B = 0, NH = 0;
    L->dkernel = (uint8_t)dkernel;
    if (!dkernel) {
        B = isqrt_ceil(2u * K);
        NH = (2u * K + B - 1u) / B;
    }
    if (2u * sz * n2 > GL_MS_ACC_BYTES || n1 > 65535u || n2 > 65535u) {
        return 0;
    }
    uint32_t tail = 2u * sz * (n1 + 2u * n2 + NH + B);
    uint32_t head = sz * K + 2u * sz * n2; /* pass 1: cot table and second accumulator */
    if (head < sizeof(refine_state)) {
        head = sizeof(refine_state);
    }
    if (tail + head > GL_MS_STORE_BYTES || esize * N > GL_MS_STORE_BYTES) {
        return 0;
    }
    uint32_t col_bytes = esize * n2;
    uint32_t first_sf = (GL_MS_STORE_BYTES - tail) / col_bytes;
    if (first_sf > n1) {
        first_sf = n1;
    }
    L->n1 = (uint16_t)n1;
    L->n2 = (uint16_t)n2;
    L->B = (uint16_t)B;
    L->NH = (uint16_t)NH;
    L->esize = (uint8_t)esize;
    L->tail = tail;
    L->first_sf = (uint16_t)first_sf;
    uint64_t w = 5ull * (n1 + 2u * n2 + NH + B) * 2u + 5ull * K; /* setup */
    for (uint32_t c = 0; c < n1; c++) {
        w += col_work(L, K, c, 1) + col_work(L, K, c, 2);
    }
    if (w > UINT32_MAX) {
        return 0;
    }
    L->work = (uint32_t)w;
    return (uint32_t)w;
}

static int layout_best(uint32_t N, uint32_t K, int dkernel, uint32_t esize, layout *out)
{
    uint32_t best = UINT32_MAX;
    for (uint32_t n2 = 1; n2 <= N && n2 <= GL_MS_ACC_BYTES / 8u; n2++) {
        if (N % n2) {
            continue;
        }
        layout L;
        memset(&L, 0, sizeof L);
        uint32_t w = layout_try(N, K, N / n2, n2, dkernel, esize, &L);
        if (w && w < best) {
            best = w;
            *out = L;
        }
    }
    return best != UINT32_MAX;
}

static int plan_layout(uint32_t N, uint32_t K, layout *L)
{
    memset(L, 0, sizeof *L);
    if (!force_int16 && N <= GL_MS_REAL_MAX_PERIOD) {
#if defined(GL_REAL_FLOAT) || GL_MS_REAL_MAX_PERIOD == 0
        int dk = 0;
#else
        int dk = 1;
#endif
        if (layout_best(N, K, dk, (uint32_t)sizeof(gl_real), L)) {
            L->exact = 1;
            return 1;
        }
    }
    if (N > GL_MS_MAX_PERIOD || K > GL_MS_MAX_LINES) {
        return 0;
    }
    if (layout_best(N, K, 0, 2u, L)) {
        L->exact = 0;
        return 1;
    }
    return 0;
}
/* ==========================================================================================
 * Multisine check (MultisinePlan::grid at ts = 1e-3, then this kit's limits)
 * ======================================================================================== */

static uint8_t ms_check(const gl_multisine_plan *p, gl_dsp_error *err, gl_multisine_info *info,
                        layout *L);

uint8_t gl_multisine_check(const gl_multisine_plan *p, gl_dsp_error *err,
                           gl_multisine_info *info)
{
    layout L;
    return ms_check(p, err, info, &L);
}

/* gl_multisine_check, also giving the layout (*L) it found. */
static uint8_t ms_check(const gl_multisine_plan *p, gl_dsp_error *err, gl_multisine_info *info,
                        layout *L)
{
    uint8_t st = check_band(p->start_hz, p->end_hz, p->step_hz, err);
    if (st) {
        return st;
    }
    double n_exact = 1.0 / (p->step_hz * GL_TS_S);
    double n = gli_round(n_exact);
    if (!(fabs(n_exact - n) <= WHOLE_TOL * n_exact && n >= 2.0)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a line spacing 1000 Hz / N for a whole N of samples per period "
                      "(e.g. 0.25 Hz: 4000 samples, 4 s)");
    }
    /* This kit's period limit where the host checks its own (1048576, larger): the field is
     * the host's, the reason says what this unit takes. */
    if (n > (double)GL_MS_MAX_PERIOD) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a period of at most 4000 samples on this unit "
                      "(step_hz \xe2\x89\xa5 0.25 Hz)");
    }
    double first_exact = p->start_hz / p->step_hz;
    double first = gli_round(first_exact);
    if (fabs(first_exact - first) > WHOLE_TOL * first_exact || first < 1.0) {
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "start_hz", p->start_hz,
                      "a whole multiple of step_hz = %n (every line a harmonic of the period)",
                      p->step_hz, n * GL_TS_S);
    }
    /* N <= 4000, so first, last <= 2000 (start, end < 500 Hz, step >= 0.25 Hz) */
    uint32_t N = (uint32_t)n;
    uint32_t f = (uint32_t)first;
    double last_d = gli_floor((p->end_hz / p->step_hz) * (1.0 + WHOLE_TOL));
    uint32_t last = last_d > 0.0 ? (uint32_t)last_d : 0;
    if (last > (N - 1) / 2) {
        last = (N - 1) / 2;
    }
    if (last < f) {
        /* cannot happen for end_hz > start_hz; refuse rather than wrap */
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "end_hz", p->end_hz,
                      "a line between start_hz = %n and end_hz", p->start_hz, 0);
    }
    uint32_t K = last - f + 1;
    /* This kit's line limit where the host checks lines x samples (2^28, which 1000 x 4000
     * never reaches). */
    if (K > GL_MS_MAX_LINES) {
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "end_hz", p->end_hz,
                      "at most 1000 lines on this unit (end_hz \xe2\x89\xa4 %n)",
                      p->start_hz + 999.0 * p->step_hz, 0);
    }
    if (!positive(p->amplitude)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "amplitude", p->amplitude,
                      "a finite number > 0");
    }
    if (p->periods < 2) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "periods", (double)p->periods,
                      "a whole number in [2, 65535]");
    }
    /* transient_periods <= 65535 always (u16); total <= 131070 * 4000 < 2^32 always. */
    uint32_t total = ((uint32_t)p->periods + p->transient) * N;
    if (!plan_layout(N, K, L)) {
        return refuse_args(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                           "a period of N = 1000/step_hz samples with a factor of at most 40 "
                           "leaving at most ~700 (0.25 Hz: 4000 = 125 \xc3\x97 32), not N = %n",
                           n, 0);
    }
    if (info) {
        info->period = N;
        info->lines = K;
        info->first = f;
        info->total = total;
        info->duration_s = (double)total * GL_TS_S;
        info->exact = L->exact;
        info->n1 = (uint16_t)L->n1;
        info->n2 = (uint16_t)L->n2;
        info->work = L->work;
    }
    ok(err);
    return GL_DSP_OK;
}

/* ==========================================================================================
 * Preparation
 * ======================================================================================== */

/* Keeps the MAX_CANDIDATES smallest (d, n), ordered by d then n (the host takes the first
 * minimum). */
static void cand_push(float d, uint32_t n)
{
    uint32_t c = prep.nbest;
    if (c == MAX_CANDIDATES) {
        const cand *w = &prep.best[c - 1];
        if (d > w->d || (d == w->d && n > w->n)) {
            return;
        }
        c--;
    } else {
        prep.nbest++;
    }
    while (c > 0 && (prep.best[c - 1].d > d || (prep.best[c - 1].d == d && prep.best[c - 1].n > n))) {
        prep.best[c] = prep.best[c - 1];
        c--;
    }
    prep.best[c].d = d;
    prep.best[c].n = n;
}

static float qscale;   /* int16: 32767 / peak */
static gl_real oscale; /* exact: amplitude / peak */

static void pass2_begin(void)
{
    qscale = (float)(32767.0 / (double)prep.peak);
    oscale = (gl_real)(prep.amplitude / (double)prep.peak);
    prep.col = 0;
    prep.phase = PH_PASS2;
}

/* Pass 2's output at its slot: amplitude / peak * x (exact) or round(32767 x / peak). */
static void store_sample(uint32_t slot, gl_real x)
{
    if (prep.L.exact) {
#ifdef GL_REAL_FLOAT
        ms.f[slot] = oscale * x;
#else
        ms.d[slot] = oscale * x;
#endif
    } else {
        float v = (float)x * qscale;
        int32_t q = (int32_t)(v >= 0.0f ? v + 0.5f : v - 0.5f);
        if (q > 32767) {
            q = 32767;
        }
        if (q < -32767) {
            q = -32767;
        }
        ms.q[slot] = (int16_t)q;
    }
}

/*
 * One column n1 of a pass: the N2 samples n = n1 + N1 n2 (PASS 1: the peak and the start
 * candidates; PASS 2: the period's samples). Generated for the double kernel (the host's
 * phases, libm) and the float kernel (phases from TH x TL). Pass 2's last columns (n1 >=
 * first_sf) run without the tables, which their samples overwrite.
 */
#define GL_DEFINE_COLUMN(T, SUF, MEM, ACC, TURN, HOSTPHASE)                                    \
    static void column_##SUF(uint32_t n1, int pass)                                            \
    {                                                                                          \
        const uint32_t N = prep.N, K = prep.K, N1 = prep.L.n1, N2 = prep.L.n2;                 \
        /* a table is usable unless pass 2 has reached its bytes (this column's included) */   \
        const uint32_t lim = pass == 2 ? (n1 + 1u) * N2 * prep.L.esize : 0u;                   \
        const int has_ta = prep.o_ta * (uint32_t)sizeof(T) >= lim;                             \
        const int has_tc = prep.o_tc * (uint32_t)sizeof(T) >= lim;                             \
        const int has_tb = prep.o_tb * (uint32_t)sizeof(T) >= lim;                             \
        const int has_th = prep.o_th * (uint32_t)sizeof(T) >= lim;                             \
        T *mem = MEM;                                                                          \
        const T *ta = mem + prep.o_ta, *tb = mem + prep.o_tb, *tc = mem + prep.o_tc;           \
        const T *th = mem + prep.o_th, *tl = mem + prep.o_tl;                                  \
        const T *cot = mem;                                                                    \
        T *yb = mem + prep.o_yb;                                                               \
        T *ya = ACC;                                                                           \
        (void)th;                                                                              \
        (void)tl;                                                                              \
        for (uint32_t j = 0; j < 2u * N2; j++) {                                               \
            ya[j] = 0;                                                                         \
            if (pass == 1) {                                                                   \
                yb[j] = 0;                                                                     \
            }                                                                                  \
        }                                                                                      \
        uint32_t m = prep.first;                                                               \
        uint32_t j2 = m % N2, j1 = m / N2;                                                     \
        uint32_t t = (j1 * n1) % N1; /* j1, n1 < N1 <= 4000 */                                 \
        T wr, wi;                                                                              \
        if (!has_ta) {                                                                         \
            TURN(t, N1, &wr, &wi);                                                             \
        } else {                                                                               \
            wr = ta[2u * t];                                                                   \
            wi = ta[2u * t + 1u];                                                              \
        }                                                                                      \
        uint32_t tk = 0; /* k (k - 1) mod 2K, k = i + 1 */                                     \
        for (uint32_t i = 0; i < K; i++) {                                                     \
            T ar, ai;                                                                          \
            if (HOSTPHASE) {                                                                   \
                uint64_t k = (uint64_t)i + 1u;                                                 \
                double phi = -GL_PI * (double)(k * (k - 1u)) / (double)K;                      \
                ar = (T)cos(phi);                                                              \
                ai = (T)sin(phi);                                                              \
            } else if (!has_th) {                                                              \
                TURN(tk, 2u * K, &ar, &ai);                                                    \
                ai = -ai;                                                                      \
            } else {                                                                           \
                uint32_t u = tk / prep.L.B, v = tk % prep.L.B;                                 \
                T hr = th[2u * u], hi = th[2u * u + 1u], lr = tl[2u * v], li = tl[2u * v + 1u]; \
                ar = hr * lr - hi * li;                                                        \
                ai = hr * li + hi * lr;                                                        \
            }                                                                                  \
            tk += 2u * (i + 1u); /* < 4K: one subtraction reduces it */                        \
            if (tk >= 2u * K) {                                                                \
                tk -= 2u * K;                                                                  \
            }                                                                                  \
            ya[2u * j2] += ar * wr - ai * wi;                                                  \
            ya[2u * j2 + 1u] += ar * wi + ai * wr;                                             \
            if (pass == 1) {                                                                   \
                /* b' = a (1 + i cot(pi m / N)) = -2 a / (W^m - 1) */                          \
                T ct = cot[i];                                                                 \
                T br = ar - ct * ai, bi = ai + ct * ar;                                        \
                yb[2u * j2] += br * wr - bi * wi;                                              \
                yb[2u * j2 + 1u] += br * wi + bi * wr;                                         \
            }                                                                                  \
            if (++j2 == N2) {                                                                  \
                j2 = 0;                                                                        \
                t += n1 % N1;                                                                  \
                if (t >= N1) {                                                                 \
                    t -= N1;                                                                   \
                }                                                                              \
                if (!has_ta) {                                                                 \
                    TURN(t, N1, &wr, &wi);                                                     \
                } else {                                                                       \
                    wr = ta[2u * t];                                                           \
                    wi = ta[2u * t + 1u];                                                      \
                }                                                                              \
            }                                                                                  \
        }                                                                                      \
        /* times W_N^(j2 n1) = W_N1^q W_N^r, j2 n1 = q N2 + r */                               \
        {                                                                                      \
            uint32_t q = 0, r = 0, dq = n1 / N2, dr = n1 % N2;                                 \
            for (uint32_t j = 0; j < N2; j++) {                                                \
                T xr, xi;                                                                      \
                if (!has_ta || !has_tc) {                                                      \
                    TURN(j * n1, N, &xr, &xi);                                                 \
                } else {                                                                       \
                    xr = ta[2u * q] * tc[2u * r] - ta[2u * q + 1u] * tc[2u * r + 1u];          \
                    xi = ta[2u * q] * tc[2u * r + 1u] + ta[2u * q + 1u] * tc[2u * r];          \
                }                                                                              \
                T yr = ya[2u * j], yi = ya[2u * j + 1u];                                       \
                ya[2u * j] = yr * xr - yi * xi;                                                \
                ya[2u * j + 1u] = yr * xi + yi * xr;                                           \
                if (pass == 1) {                                                               \
                    yr = yb[2u * j];                                                           \
                    yi = yb[2u * j + 1u];                                                      \
                    yb[2u * j] = yr * xr - yi * xi;                                            \
                    yb[2u * j + 1u] = yr * xi + yi * xr;                                       \
                }                                                                              \
                q += dq;                                                                       \
                r += dr;                                                                       \
                if (r >= N2) {                                                                 \
                    r -= N2;                                                                   \
                    q++;                                                                       \
                }                                                                              \
            }                                                                                  \
        }                                                                                      \
        if (pow2(N2)) {                                                                        \
            fft_##SUF(ya, N2, tb, has_tb);                                                     \
            if (pass == 1) {                                                                   \
                fft_##SUF(yb, N2, tb, has_tb);                                                 \
            }                                                                                  \
        }                                                                                      \
        for (uint32_t n2 = 0; n2 < N2; n2++) {                                                 \
            T x = 0, d = 0;                                                                    \
            if (pow2(N2)) {                                                                    \
                x = ya[2u * n2];                                                               \
                d = pass == 1 ? yb[2u * n2] : 0;                                               \
            } else {                                                                           \
                uint32_t u = 0;                                                                \
                for (uint32_t j = 0; j < N2; j++) {                                            \
                    T br, bi;                                                                  \
                    if (!has_tb) {                                                             \
                        TURN(u, N2, &br, &bi);                                                 \
                    } else {                                                                   \
                        br = tb[2u * u];                                                       \
                        bi = tb[2u * u + 1u];                                                  \
                    }                                                                          \
                    x += ya[2u * j] * br - ya[2u * j + 1u] * bi;                               \
                    if (pass == 1) {                                                           \
                        d += yb[2u * j] * br - yb[2u * j + 1u] * bi;                           \
                    }                                                                          \
                    u += n2;                                                                   \
                    if (u >= N2) {                                                             \
                        u -= N2;                                                               \
                    }                                                                          \
                }                                                                              \
            }                                                                                  \
            if (pass == 1) {                                                                   \
                gl_real ax = (gl_real)(x < 0 ? -x : x);                                        \
                if (ax > prep.peak) {                                                          \
                    prep.peak = ax;                                                            \
                }                                                                              \
                cand_push((float)(d < 0 ? -d : d), n1 + N1 * n2);                              \
            } else {                                                                           \
                store_sample(n1 * N2 + n2, (gl_real)x);                                        \
            }                                                                                  \
        }                                                                                      \
    }

/*
 * In place: y[n] = sum_j y[j] W_n^(j n), W_n = e^(+i 2 pi / n), n a power of two (radix 2,
 * decimation in time). tw: W_n^t for t < n (the column's TB), or NULL-equivalent when
 * `have` is 0 (computed on the fly).
 */
#define GL_DEFINE_FFT(T, SUF, TURN)                                                            \
    static void fft_##SUF(T *y, uint32_t n, const T *tw, int have)                             \
    {                                                                                          \
        for (uint32_t i = 1, j = 0; i < n; i++) {                                              \
            uint32_t bit = n >> 1;                                                             \
            for (; j & bit; bit >>= 1) {                                                       \
                j ^= bit;                                                                      \
            }                                                                                  \
            j ^= bit;                                                                          \
            if (i < j) {                                                                       \
                T tr = y[2u * i], ti = y[2u * i + 1u];                                         \
                y[2u * i] = y[2u * j];                                                         \
                y[2u * i + 1u] = y[2u * j + 1u];                                               \
                y[2u * j] = tr;                                                                \
                y[2u * j + 1u] = ti;                                                           \
            }                                                                                  \
        }                                                                                      \
        for (uint32_t len = 2; len <= n; len <<= 1) {                                          \
            uint32_t half = len >> 1, stride = n / len;                                        \
            for (uint32_t k = 0; k < half; k++) {                                              \
                T wr, wi;                                                                      \
                if (have) {                                                                    \
                    wr = tw[2u * k * stride];                                                  \
                    wi = tw[2u * k * stride + 1u];                                             \
                } else {                                                                       \
                    TURN(k * stride, n, &wr, &wi);                                             \
                }                                                                              \
                for (uint32_t i = k; i < n; i += len) {                                        \
                    uint32_t a = 2u * i, b = 2u * (i + half);                                  \
                    T vr = y[b] * wr - y[b + 1u] * wi, vi = y[b] * wi + y[b + 1u] * wr;        \
                    T ur = y[a], ui = y[a + 1u];                                               \
                    y[a] = ur + vr;                                                            \
                    y[a + 1u] = ui + vi;                                                       \
                    y[b] = ur - vr;                                                            \
                    y[b + 1u] = ui - vi;                                                       \
                }                                                                              \
            }                                                                                  \
        }                                                                                      \
    }

#if !defined(GL_REAL_FLOAT) && GL_MS_REAL_MAX_PERIOD > 0
GL_DEFINE_FFT(double, d, turn_d)
#endif
GL_DEFINE_FFT(float, f, turn_f)

#if !defined(GL_REAL_FLOAT) && GL_MS_REAL_MAX_PERIOD > 0
GL_DEFINE_COLUMN(double, d, ms.d, acc.d, turn_d, 1)
#endif
GL_DEFINE_COLUMN(float, f, ms.f, acc.f, turn_f, 0)

/* ---- setup: the tables at the end of the store, cot at its start ---- */

#define GL_DEFINE_SETUP(T, SUF, MEM, TURN)                                                     \
    /* at[t] = e^(+-i 2 pi t step / m) for t < count (conj: the minus sign) */                 \
    static void fill_##SUF(T *at, uint32_t count, uint32_t step, uint32_t m, int conj)         \
    {                                                                                          \
        for (uint32_t t = 0; t < count; t++) {                                                 \
            TURN(t * step, m, &at[2u * t], &at[2u * t + 1u]);                                  \
            if (conj) {                                                                        \
                at[2u * t + 1u] = -at[2u * t + 1u];                                            \
            }                                                                                  \
        }                                                                                      \
    }                                                                                          \
    static void setup_##SUF(void)                                                              \
    {                                                                                          \
        const uint32_t N = prep.N, K = prep.K, N1 = prep.L.n1, N2 = prep.L.n2;                 \
        const uint32_t NH = prep.L.NH, B = prep.L.B;                                           \
        T *mem = MEM;                                                                          \
        uint32_t o = (GL_MS_STORE_BYTES - prep.L.tail) / (uint32_t)sizeof(T);                  \
        /* cheapest to recompute first: pass 2 overwrites the tail from its start */           \
        prep.o_ta = o;                                                                         \
        prep.o_tc = o += 2u * N1;                                                              \
        prep.o_tb = o += 2u * N2;                                                              \
        prep.o_th = o += 2u * N2;                                                              \
        prep.o_tl = o += 2u * NH;                                                              \
        prep.o_yb = (K + 1u) & ~1u;                                                            \
        fill_##SUF(mem + prep.o_ta, N1, 1, N1, 0);                                             \
        fill_##SUF(mem + prep.o_tb, N2, 1, N2, 0);                                             \
        fill_##SUF(mem + prep.o_tc, N2, 1, N, 0);                                              \
        fill_##SUF(mem + prep.o_th, NH, B, 2u * K, 1); /* e^(-i pi u B / K) */                 \
        fill_##SUF(mem + prep.o_tl, B, 1, 2u * K, 1);  /* e^(-i pi v / K) */                   \
        float sum = 0;                                                                         \
        for (uint32_t i = 0; i < K; i++) { /* cot(pi m / N), |1 + i cot| = 1 / sin */          \
            T c, s;                                                                            \
            TURN(prep.first + i, 2u * N, &c, &s);                                              \
            mem[i] = c / s;                                                                    \
            sum += 1.0f / (float)s;                                                            \
        }                                                                                      \
        prep.sum_abs_b = sum;                                                                  \
    }

#if !defined(GL_REAL_FLOAT) && GL_MS_REAL_MAX_PERIOD > 0
GL_DEFINE_SETUP(double, d, ms.d, turn_d)
#endif
GL_DEFINE_SETUP(float, f, ms.f, turn_f)

GL_NOINLINE static void setup(void)
{
#if !defined(GL_REAL_FLOAT) && GL_MS_REAL_MAX_PERIOD > 0
    if (prep.L.dkernel) {
        setup_d();
    } else
#endif
    {
        setup_f();
    }
    prep.peak = 0;
    prep.nbest = 0;
    prep.n0 = 0;
    prep.col = 0;
}

GL_NOINLINE static void run_column(int pass)
{
#if !defined(GL_REAL_FLOAT) && GL_MS_REAL_MAX_PERIOD > 0
    if (prep.L.dkernel) {
        column_d(prep.col, pass);
        return;
    }
#endif
    column_f(prep.col, pass);
}

/* ---- refine: the close start candidates of the float kernel, again in double ---- */

static refine_state *rs(void)
{
    return (refine_state *)(void *)ms.d;
}

static int refine_begin(void)
{
    const uint32_t N = prep.N;
    /* candidates within twice the float evaluation's error bound of the best (|D'| units);
     * a bound, so single precision does (no soft double here) */
    float margin = 2.0f * ((float)prep.K / prep.L.n2 + prep.L.n2 + 16.0f) *
                   5.9604644775390625e-8f * prep.sum_abs_b;
    uint32_t c = 1;
    while (c < prep.nbest && prep.best[c].d <= prep.best[0].d + 2.0f * margin) {
        c++;
    }
    prep.ncand = (uint8_t)c;
    if (c < 2) {
        return 0;
    }
    refine_state *r = rs();
    memset(r, 0, sizeof *r);
    for (uint32_t i = 0; i < c; i++) {
        uint32_t nc = prep.best[i].n;
        turn_d((prep.first * nc) % N, N, &r->w[i][0], &r->w[i][1]); /* < 4000^2 */
        turn_d(nc, N, &r->step[i][0], &r->step[i][1]);
    }
    turn_d(prep.first, N, &r->wm[0], &r->wm[1]);
    turn_d(1, N, &r->w1[0], &r->w1[1]);
    prep.rline = 0;
    prep.col = 0; /* k (k - 1) mod 2K of the refinement's line */
    return 1;
}

/* z *= w in double (one call site per product: soft double is bulky on a float unit). */
GL_NOINLINE static void cmul_d(double z[2], const double w[2])
{
    double zr = z[0], zi = z[1];
    z[0] = zr * w[0] - zi * w[1];
    z[1] = zr * w[1] + zi * w[0];
}

/* Re(b w) in double. */
GL_NOINLINE static double cre_d(const double b[2], const double w[2])
{
    return b[0] * w[0] - b[1] * w[1];
}

/* Lines [rline, rline + count) of the refinement; returns 1 when all lines are done. */
static int refine_lines(uint32_t count)
{
    const uint32_t K = prep.K;
    refine_state *r = rs();
    uint32_t end = prep.rline + count > K ? K : prep.rline + count;
    for (uint32_t i = prep.rline; i < end; i++) {
        double b[2], ct[2];
        turn_d(prep.col, 2u * K, &b[0], &b[1]);
        b[1] = -b[1]; /* a = e^(-i pi k (k - 1) / K), exactly reduced */
        prep.col = (prep.col + 2u * (i + 1u)) % (2u * K);
        /* b' = a (1 + i cot(pi m / N)), cot(x / 2) = (1 + cos x) / sin x with W^m = e^(i x) */
        ct[0] = 1.0;
        ct[1] = (1.0 + r->wm[0]) / r->wm[1];
        cmul_d(b, ct);
        for (uint32_t c = 0; c < prep.ncand; c++) {
            r->acc[c] += cre_d(b, r->w[c]);
            cmul_d(r->w[c], r->step[c]);
        }
        cmul_d(r->wm, r->w1);
    }
    prep.rline = end;
    return end >= K;
}

static void refine_end(void)
{
    const refine_state *r = rs();
    uint32_t best = 0;
    for (uint32_t c = 1; c < prep.ncand; c++) {
        double a = fabs(r->acc[c]), b = fabs(r->acc[best]);
        if (a < b || (a == b && prep.best[c].n < prep.best[best].n)) {
            best = c;
        }
    }
    prep.n0 = prep.best[best].n;
}

#ifndef GL_NO_TEST_HOOKS
static uint32_t refines_done; /* how many preparations needed the refinement (tests) */

uint32_t gl_excite_refinements(void)
{
    return refines_done;
}
#define REFINED() refines_done++
#else
#define REFINED() ((void)0)
#endif

/* ==========================================================================================
 * Excitation API
 * ======================================================================================== */

void gl_excite_init(gl_excitation *ex, uint8_t axis)
{
    memset(ex, 0, sizeof *ex);
    ex->axis = axis;
}

static void release(gl_excitation *ex)
{
    if (ex->owns_store && prep.owner == ex) {
        prep.owner = NULL;
        prep.phase = PH_IDLE;
    }
    ex->owns_store = 0;
}

bool gl_excite_active(const gl_excitation *ex)
{
    return ex->state != GL_EX_IDLE;
}

double gl_excite_duration_s(const gl_excitation *ex)
{
    return (double)ex->total * GL_TS_S;
}

/* The stepped sine enters step ex->step: its frequency (as SweepSchedule: start + i step)
 * and length. */
static void enter_step(gl_excitation *ex)
{
    ex->j = 0;
    ex->f_hz = ex->start_hz + (double)ex->step * ex->step_hz;
    ex->n_step = samples_for(ex->cycles, ex->f_hz);
#ifdef GL_REAL_FLOAT
    ex->dphase = turn_step(ex->f_hz);
#endif
}

uint8_t gl_excite_start_sweep(gl_excitation *ex, const gl_sweep_plan *p, uint8_t loop,
                              gl_dsp_error *err)
{
    if (ex->state != GL_EX_IDLE) {
        return refuse(err, GL_DSP_BUSY, "axis", (double)ex->axis,
                      "a sweep already runs on this axis: abort it first");
    }
    uint64_t total = 0;
    uint32_t steps = 0;
    uint8_t st = gl_sweep_check(p, err, &total, &steps);
    if (st) {
        return st;
    }
    ex->loop = loop;
    ex->start_hz = p->start_hz;
    ex->step_hz = p->step_hz;
    ex->amplitude = p->amplitude;
    ex->cycles = p->cycles;
    ex->steps = steps;
    ex->step = 0;
    enter_step(ex);
#ifdef GL_REAL_FLOAT
    ex->amp_f = (float)p->amplitude;
#endif
    ex->k = 0;
    ex->total = total;
    ex->state = GL_EX_SWEEP;
    ok(err);
    return GL_DSP_OK;
}

uint8_t gl_excite_start_multisine(gl_excitation *ex, const gl_multisine_plan *p, uint8_t loop,
                                  gl_dsp_error *err)
{
    if (ex->state != GL_EX_IDLE) {
        return refuse(err, GL_DSP_BUSY, "axis", (double)ex->axis,
                      "a sweep already runs on this axis: abort it first");
    }
    gl_multisine_info info;
    layout L;
    uint8_t st = ms_check(p, err, &info, &L);
    if (st) {
        return st;
    }
    if (prep.owner && prep.owner != ex) {
        return refuse(err, GL_DSP_BUSY, "axis", (double)ex->axis,
                      "the other axis's multisine holds the unit's multisine store (one at a "
                      "time): abort it first");
    }
    memset(&prep, 0, sizeof prep);
    prep.owner = ex;
    prep.phase = PH_SETUP;
    prep.L = L;
    prep.N = info.period;
    prep.K = info.lines;
    prep.first = info.first;
    prep.amplitude = p->amplitude;
    ex->owns_store = 1;
    ex->loop = loop;
    ex->amplitude = p->amplitude;
    ex->period = info.period;
    ex->cols = L.n1;
    ex->rows = L.n2;
    ex->k = 0;
    ex->total = info.total;
    ex->transient = p->transient;
    ex->periods_all =
        (uint16_t)((uint32_t)p->periods + p->transient > 65535u ? 65535u
                                                                : (uint32_t)p->periods + p->transient);
    ex->exact = L.exact;
    ex->out_scale = (gl_real)(p->amplitude / 32767.0);
    ex->f_hz = 1.0 / ((double)info.period * GL_TS_S);
    ex->state = GL_EX_PREPARING;
    ok(err);
    return GL_DSP_OK;
}

int gl_excite_prepare(gl_excitation *ex, uint32_t budget)
{
    if (ex->state != GL_EX_PREPARING || prep.owner != ex) {
        return 0;
    }
    uint32_t spent = 0;
    for (;;) {
        switch (prep.phase) {
        case PH_SETUP:
            setup();
            spent += 15u * ((uint32_t)prep.L.n1 + 2u * prep.L.n2 + prep.L.NH + prep.L.B) +
                     5u * prep.K;
            prep.phase = PH_PASS1;
            break;
        case PH_PASS1:
            run_column(1);
            spent += col_work(&prep.L, prep.K, prep.col, 1);
            if (++prep.col >= prep.L.n1) {
                prep.col = 0;
                if (!prep.L.dkernel && refine_begin()) {
                    REFINED();
                    prep.phase = PH_REFINE;
                } else {
                    prep.n0 = prep.best[0].n;
                    pass2_begin();
                }
            }
            break;
        case PH_REFINE:
            spent += 64u * (5u + 2u * prep.ncand);
            if (refine_lines(64)) {
                refine_end();
                pass2_begin();
            }
            break;
        case PH_PASS2:
            run_column(2);
            spent += col_work(&prep.L, prep.K, prep.col, 2);
            if (++prep.col >= prep.L.n1) {
                prep.phase = PH_DONE;
                ex->n0 = prep.n0;
                ex->state = GL_EX_MULTISINE;
                return 0;
            }
            break;
        default:
            return 0;
        }
        if (budget && spent >= budget) {
            return 1;
        }
    }
}

void gl_excite_abort(gl_excitation *ex)
{
    release(ex);
    ex->state = GL_EX_IDLE;
    ex->k = 0;
    ex->total = 0;
}

/* The stored sample at slot s, at full amplitude (in gl_real: no soft double per tick on a
 * single-precision unit; within GL_MS_Q_BOUND's 2^-20 margin). */
static gl_real ms_slot(const gl_excitation *ex, uint32_t s)
{
    if (ex->exact) {
#ifdef GL_REAL_FLOAT
        return ms.f[s];
#else
        return ms.d[s];
#endif
    }
    return (gl_real)ms.q[s] * ex->out_scale;
}

/* MultisineSchedule's fade_in: 1/2 (1 - cos(pi (j + 1) / F)) for j + 1 < F = max(N/2, 1). */
static gl_real fade_in(uint32_t j, uint32_t n)
{
    uint32_t f = n / 2 > 1 ? n / 2 : 1;
    if (j + 1 >= f) {
        return 1;
    }
#ifdef GL_REAL_FLOAT
    /* cos(pi (j + 1) / F) = cos(2 pi (j + 1) / 2F), exactly reduced */
    float c, s;
    turn_f(j + 1, 2u * f, &c, &s);
    return 0.5f * (1.0f - c);
#else
    return 0.5 * (1.0 - cos(GL_PI * (double)(j + 1) / (double)f));
#endif
}

/* Sample k (< 2^32: 131070 periods of at most 4000) of a prepared multisine: sample
 * (k + n0) mod N of the period, at its slot (n mod N1) N2 + n div N1, faded in over the
 * first period when there is a transient. The tick plays it too (three divisions a tick). */
static gl_real ms_value(const gl_excitation *ex, uint32_t k)
{
    uint32_t j = k % ex->period;
    uint32_t n = (j + ex->n0) % ex->period;
    gl_real v = ms_slot(ex, (n % ex->cols) * ex->rows + n / ex->cols);
    if (k < ex->period && ex->transient > 0) {
        v *= fade_in(j, ex->period);
    }
    return v;
}

double gl_multisine_value_at(const gl_excitation *ex, uint64_t k)
{
    if (ex->state != GL_EX_MULTISINE || k >= ex->total || ex->period == 0) {
        return 0.0;
    }
    return (double)ms_value(ex, (uint32_t)k);
}

double gl_multisine_bound(const gl_excitation *ex)
{
    return ex->exact ? 0.0 : GL_MS_Q_BOUND(ex->amplitude);
}

static double sweep_value(const gl_excitation *ex)
{
#ifdef GL_REAL_FLOAT
    /* Single precision without soft double: the top 24 bits of the phase through turn_f, the
     * rest (< 3.7e-7 rad) to first order. */
    uint64_t phase = ex->j * ex->dphase;
    float c, s;
    turn_f((uint32_t)(phase >> 40), 16777216u, &c, &s);
    float e = (float)(uint32_t)((phase >> 8) & 0xFFFFFFFFu) * (float)(GL_TAU / 72057594037927936.0);
    return (double)(ex->amp_f * (s + c * e));
#else
    double phase = GL_TAU * ex->f_hz * ((double)ex->j * GL_TS_S);
    return ex->amplitude * sin(phase);
#endif
}

void gl_excite_tick(gl_excitation *ex, gl_excite_sample *out)
{
    memset(out, 0, sizeof *out);
    out->loop = ex->loop;
    switch (ex->state) {
    case GL_EX_SWEEP:
        out->playing = 1;
        out->f_hz = ex->f_hz;
        out->value = sweep_value(ex);
        out->index = (uint16_t)(ex->step > 65535u ? 65535u : ex->step);
        out->total = (uint16_t)(ex->steps > 65535u ? 65535u : ex->steps);
        if (ex->j == 0) {
            out->events |= GL_EXEV_STEP;
        }
        ex->j++;
        ex->k++;
        if (ex->j >= ex->n_step) {
            ex->step++;
            if (ex->step < ex->steps) {
                enter_step(ex);
            }
            ex->j = 0;
        }
        if (ex->k >= ex->total) {
            out->events |= GL_EXEV_DONE;
            ex->state = GL_EX_IDLE;
        }
        break;
    case GL_EX_PREPARING:
        break;
    case GL_EX_MULTISINE: {
        out->playing = 1;
        out->f_hz = ex->f_hz;
        uint32_t k = (uint32_t)ex->k;
        out->value = (double)ms_value(ex, k);
        uint32_t period = k / ex->period;
        out->index = (uint16_t)(period > 65535u ? 65535u : period);
        out->total = ex->periods_all;
        out->transient = ex->transient;
        if (k % ex->period == 0) {
            out->events |= GL_EXEV_PERIOD;
        }
        ex->k++;
        if (ex->k >= ex->total) {
            out->events |= GL_EXEV_DONE;
            ex->state = GL_EX_IDLE;
            release(ex);
        }
        break;
    }
    default:
        break;
    }
    out->active = ex->state != GL_EX_IDLE;
}
