/*
 * gl_excite.c — the excitations a servo unit plays itself (docs/protocol.md §4 StartSweep,
 * StartMultisine, "The multisine"): the stepped sine of analysis::sweep and the Schroeder
 * multisine of analysis::multisine, checked as the host's plans are and played sample for
 * sample as the host's schedules (value_at_sample).
 *
 * Stepped sine: O(1) per tick, amplitude * sin(2 pi f (j ts)) from the in-step index, as
 * SweepSchedule::value_in_step (no phase accumulation).
 *
 * Multisine: one period is prepared at start into the unit's store (see gimbal_dsp.h for the
 * formats, limits and costs) and read back one sample per tick. The host computes
 *     unit[n] = sum_k cos(2 pi m_k n / N + phi_k),   phi_k = -pi k (k - 1) / K,
 *     peak = max |unit[n]|,  n0 = argmin_n |S(n) - mean(S)|,  S(n) = sum_{j<n} unit[j],
 *     table[j] = amplitude / peak * unit[(j + n0) mod N]
 * directly (O(K N) with O(N) buffers). Here, with a few kB:
 *   - unit[n] = Re sum_m a_m W^(m n) (W = e^(i 2 pi / N), a = e^(i phi)) is a DFT of the line
 *     coefficients, evaluated in two stages: N = N1 N2, n = n1 + N1 n2, m = j2 + N2 j1:
 *         unit[n1 + N1 n2] = Re sum_j2 W_N2^(j2 n2) [W_N^(j2 n1) sum_j1 a_m W_N1^(j1 n1)],
 *     one "column" n1 at a time (its N2 outputs), with tables of W_N1, W_N2 and W_N^r (r < N2);
 *   - S(n) - mean(S) = Re sum_m b_m W^(m n) with b_m = a_m / (W^m - 1) = a_m (-1/2 - i/2
 *     cot(pi m / N)) (a geometric sum; no line at DC, so the mean is -Re sum b_m): a second
 *     multisine evaluated in the same columns, so the start sample needs no O(N) buffer;
 *   - pass 1 finds the peak and n0, pass 2 writes table[(n - n0) mod N].
 * In the single-precision kernel (int16 periods) the start candidates within the float
 * evaluation's error bound of the best are re-evaluated in double ("refine") so that n0 is
 * the host's (up to the host's own rounding, ~1e-12).
 *
 * C99, no heap, no stdio.
 */
#include "gimbal_dsp.h"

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

static uint8_t refuse(gl_dsp_error *err, uint8_t code, const char *field, double value,
                      const char *allowed, double a0, double a1)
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

static void ok(gl_dsp_error *err)
{
    if (err) {
        memset(err, 0, sizeof *err);
    }
}

static int positive(double v)
{
    return isfinite(v) && v > 0.0;
}

/* analysis::sweep::check_band at ts = 1e-3. */
static uint8_t check_band(double start, double end, double step, gl_dsp_error *err)
{
    if (!positive(start)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "start_hz", start, "a finite number > 0", 0, 0);
    }
    if (!(isfinite(end) && end > start)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "end_hz", end,
                      "a finite frequency above start_hz = %", start, 0);
    }
    if (end >= 0.5 / GL_TS_S) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "end_hz", end,
                      "below the Nyquist frequency 500 Hz of the 1000 Hz rate", 0, 0);
    }
    if (!positive(step)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", step, "a finite number > 0", 0, 0);
    }
    return GL_DSP_OK;
}

/* ==========================================================================================
 * Stepped sine
 * ======================================================================================== */

/* Samples covering at least `cycles` periods of f (SweepPlan's samples_for), saturating. */
static uint64_t samples_for(uint32_t cycles, double f_hz)
{
    double v = ceil((double)cycles / (f_hz * GL_TS_S) - GRID_TOL);
    if (!(v > 0.0)) {
        return 0;
    }
    if (v >= 18446744073709551615.0) {
        return UINT64_MAX;
    }
    return (uint64_t)v;
}

uint8_t gl_sweep_check(const gl_sweep_plan *p, gl_dsp_error *err, uint64_t *total,
                       uint32_t *steps_out)
{
    uint8_t st = check_band(p->start_hz, p->end_hz, p->step_hz, err);
    if (st) {
        return st;
    }
    double steps = (p->end_hz - p->start_hz) / p->step_hz;
    if (steps + 1.0 > (double)GL_MAX_SWEEP_STEPS) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a step giving at most 100000 frequencies between % and % Hz",
                      p->start_hz, p->end_hz);
    }
    if (p->cycles < 1) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "cycles", 0.0, "a whole number \xe2\x89\xa5 1",
                      0, 0);
    }
    uint32_t cycles = p->cycles;
    uint32_t settle = cycles / 5 < cycles - 1 ? cycles / 5 : cycles - 1;
    if (!positive(p->amplitude)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "amplitude", p->amplitude,
                      "a finite number > 0", 0, 0);
    }
    double window = (double)(cycles - settle) / (p->end_hz * GL_TS_S);
    if (window < (double)MIN_WINDOW_SAMPLES) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "cycles", (double)cycles,
                      "enough cycles after settling for 12 samples at end_hz = % Hz "
                      "(at least %)",
                      p->end_hz,
                      ceil((double)MIN_WINDOW_SAMPLES * p->end_hz * GL_TS_S) + (double)settle);
    }
    uint32_t n = (uint32_t)floor((p->end_hz - p->start_hz) / p->step_hz + GRID_TOL) + 1u;
    uint64_t sum = 0;
    for (uint32_t i = 0; i < n; i++) {
        double f = p->start_hz + (double)i * p->step_hz;
        uint64_t s = samples_for(cycles, f);
        if (s > GL_MAX_SWEEP_SAMPLES - sum) {
            if (err) {
                refuse(err, GL_DSP_OUT_OF_RANGE, "sweep length", 0.0,
                       "at most that many (lower cycles or raise start_hz)", 0, 0);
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
    for (int k = 7; k >= 0; k--) {
        ps = 1.0 - y2 * SIN_D[k] * ps;
    }
    for (int k = 8; k >= 0; k--) {
        pc = 1.0 - y2 * COS_D[k] * pc;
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
    double peak;
    double sum_abs_b;    /* sum |b'_m| = sum 1 / sin(pi m / N): the candidates' margin */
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

static int force_int16;

void gl_excite_force_int16(bool on)
{
    force_int16 = on ? 1 : 0;
}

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

uint8_t gl_multisine_check(const gl_multisine_plan *p, gl_dsp_error *err,
                           gl_multisine_info *info)
{
    uint8_t st = check_band(p->start_hz, p->end_hz, p->step_hz, err);
    if (st) {
        return st;
    }
    double n_exact = 1.0 / (p->step_hz * GL_TS_S);
    double n = round(n_exact);
    if (!(fabs(n_exact - n) <= WHOLE_TOL * n_exact && n >= 2.0)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a line spacing 1000 Hz / N for a whole N of samples per period "
                      "(e.g. 0.25 Hz: 4000 samples, 4 s)",
                      0, 0);
    }
    if (n > (double)GL_MS_HOST_MAX_PERIOD) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a period of at most 1048576 samples (step_hz \xe2\x89\xa5 0.000954 Hz)",
                      0, 0);
    }
    double first_exact = p->start_hz / p->step_hz;
    double first = round(first_exact);
    if (fabs(first_exact - first) > WHOLE_TOL * first_exact || first < 1.0) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "start_hz", p->start_hz,
                      "a whole multiple of step_hz = % (every line a harmonic of the period)",
                      p->step_hz, n * GL_TS_S);
    }
    uint64_t N = (uint64_t)n;
    uint64_t f = (uint64_t)first;
    double last_d = floor((p->end_hz / p->step_hz) * (1.0 + WHOLE_TOL));
    uint64_t last = last_d > 0.0 ? (uint64_t)last_d : 0;
    if (last > (N - 1) / 2) {
        last = (N - 1) / 2;
    }
    if (last < f) {
        /* cannot happen for end_hz > start_hz; refuse rather than wrap */
        return refuse(err, GL_DSP_OUT_OF_RANGE, "end_hz", p->end_hz,
                      "a line between start_hz = % and end_hz", p->start_hz, 0);
    }
    uint64_t K = last - f + 1;
    if (K * N > GL_MS_HOST_MAX_LINE_SAMPLES) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "lines \xc3\x97 samples per period",
                      (double)(K * N),
                      "at most 268435456: narrow the band or widen step_hz",
                      0, 0);
    }
    if (!positive(p->amplitude)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "amplitude", p->amplitude,
                      "a finite number > 0", 0, 0);
    }
    if (p->periods < 2) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "periods", (double)p->periods,
                      "a whole number in [2, 65535]",
                      0, 0);
    }
    /* transient_periods <= 65535 always (u16); total <= 131070 * 2^20 < 2^40 always. */
    uint64_t total = ((uint64_t)p->periods + p->transient) * N;
    /* this kit's limits */
    if (N > GL_MS_MAX_PERIOD) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a period of at most 4000 samples on this unit (step_hz \xe2\x89\xa5 0.25 Hz)",
                      0, 0);
    }
    if (K > GL_MS_MAX_LINES) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "end_hz", p->end_hz,
                      "at most 1000 lines on this unit (end_hz \xe2\x89\xa4 %)",
                      p->start_hz + 999.0 * p->step_hz, 0);
    }
    layout L;
    if (!plan_layout((uint32_t)N, (uint32_t)K, &L)) {
        return refuse(err, GL_DSP_OUT_OF_RANGE, "step_hz", p->step_hz,
                      "a period of N = 1000/step_hz samples with a factor of at most 40 "
                      "leaving at most ~700 (0.25 Hz: 4000 = 125 \xc3\x97 32), not N = %",
                      n, 0);
    }
    if (info) {
        info->period = (uint32_t)N;
        info->lines = (uint32_t)K;
        info->first = (uint32_t)f;
        info->total = total;
        info->duration_s = (double)total * GL_TS_S;
        info->exact = L.exact;
        info->n1 = (uint16_t)L.n1;
        info->n2 = (uint16_t)L.n2;
        info->work = L.work;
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

static float qscale; /* int16: 32767 / peak */

/* Pass 2's output at its slot: amplitude / peak * x (exact) or round(32767 x / peak). */
static void store_sample(uint32_t slot, double x)
{
    if (prep.L.exact) {
#ifdef GL_REAL_FLOAT
        ms.f[slot] = (float)(prep.amplitude / prep.peak * x);
#else
        ms.d[slot] = prep.amplitude / prep.peak * x;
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
                double ax = fabs((double)x);                                                   \
                if (ax > prep.peak) {                                                          \
                    prep.peak = ax;                                                            \
                }                                                                              \
                cand_push((float)fabs((double)d), n1 + N1 * n2);                               \
            } else {                                                                           \
                store_sample(n1 * N2 + n2, (double)x);                                         \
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
        for (uint32_t t = 0; t < N1; t++) {                                                    \
            TURN(t, N1, &mem[prep.o_ta + 2u * t], &mem[prep.o_ta + 2u * t + 1u]);              \
        }                                                                                      \
        for (uint32_t t = 0; t < N2; t++) {                                                    \
            TURN(t, N2, &mem[prep.o_tb + 2u * t], &mem[prep.o_tb + 2u * t + 1u]);              \
            TURN(t, N, &mem[prep.o_tc + 2u * t], &mem[prep.o_tc + 2u * t + 1u]);               \
        }                                                                                      \
        for (uint32_t u = 0; u < NH; u++) { /* e^(-i pi u B / K) */                            \
            TURN(u * B, 2u * K, &mem[prep.o_th + 2u * u], &mem[prep.o_th + 2u * u + 1u]);      \
            mem[prep.o_th + 2u * u + 1u] = -mem[prep.o_th + 2u * u + 1u];                      \
        }                                                                                      \
        for (uint32_t v = 0; v < B; v++) { /* e^(-i pi v / K) */                               \
            TURN(v, 2u * K, &mem[prep.o_tl + 2u * v], &mem[prep.o_tl + 2u * v + 1u]);          \
            mem[prep.o_tl + 2u * v + 1u] = -mem[prep.o_tl + 2u * v + 1u];                      \
        }                                                                                      \
        double sum = 0;                                                                        \
        for (uint32_t i = 0; i < K; i++) { /* cot(pi m / N), |1 + i cot| = 1 / sin */          \
            T c, s;                                                                            \
            TURN(prep.first + i, 2u * N, &c, &s);                                              \
            mem[i] = c / s;                                                                    \
            sum += 1.0 / (double)s;                                                            \
        }                                                                                      \
        prep.sum_abs_b = sum;                                                                  \
    }

#if !defined(GL_REAL_FLOAT) && GL_MS_REAL_MAX_PERIOD > 0
GL_DEFINE_SETUP(double, d, ms.d, turn_d)
#endif
GL_DEFINE_SETUP(float, f, ms.f, turn_f)

static void setup(void)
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

static void run_column(int pass)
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
    /* candidates within twice the float evaluation's error bound of the best (|D'| units) */
    double margin = 2.0 * ((double)prep.K / prep.L.n2 + prep.L.n2 + 16.0) * 5.9604644775390625e-8 *
                    prep.sum_abs_b;
    uint32_t c = 1;
    while (c < prep.nbest && (double)prep.best[c].d <= (double)prep.best[0].d + 2.0 * margin) {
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

/* Lines [rline, rline + count) of the refinement; returns 1 when all lines are done. */
static int refine_lines(uint32_t count)
{
    const uint32_t K = prep.K;
    refine_state *r = rs();
    uint32_t end = prep.rline + count > K ? K : prep.rline + count;
    for (uint32_t i = prep.rline; i < end; i++) {
        double ar, ai;
        turn_d(prep.col, 2u * K, &ar, &ai);
        ai = -ai; /* a = e^(-i pi k (k - 1) / K), exactly reduced */
        prep.col = (prep.col + 2u * (i + 1u)) % (2u * K);
        /* b' = a (1 + i cot(pi m / N)), cot(x / 2) = (1 + cos x) / sin x with W^m = e^(i x) */
        double ct = (1.0 + r->wm[0]) / r->wm[1];
        double br = ar - ct * ai, bi = ai + ct * ar;
        for (uint32_t c = 0; c < prep.ncand; c++) {
            double wr = r->w[c][0], wi = r->w[c][1];
            r->acc[c] += br * wr - bi * wi;
            double sr = r->step[c][0], si = r->step[c][1];
            r->w[c][0] = wr * sr - wi * si;
            r->w[c][1] = wr * si + wi * sr;
        }
        double mr = r->wm[0], mi = r->wm[1];
        r->wm[0] = mr * r->w1[0] - mi * r->w1[1];
        r->wm[1] = mr * r->w1[1] + mi * r->w1[0];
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

static uint32_t refines_done; /* how many preparations needed the refinement (tests) */

uint32_t gl_excite_refinements(void)
{
    return refines_done;
}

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

uint8_t gl_excite_start_sweep(gl_excitation *ex, const gl_sweep_plan *p, uint8_t loop,
                              gl_dsp_error *err)
{
    if (ex->state != GL_EX_IDLE) {
        return refuse(err, GL_DSP_BUSY, "axis", (double)ex->axis,
                      "a sweep or multisine already runs on this axis: abort it first", 0, 0);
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
    ex->j = 0;
    ex->f_hz = p->start_hz;
    ex->n_step = samples_for(ex->cycles, ex->f_hz);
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
                      "a sweep or multisine already runs on this axis: abort it first", 0, 0);
    }
    gl_multisine_info info;
    uint8_t st = gl_multisine_check(p, err, &info);
    if (st) {
        return st;
    }
    if (prep.owner && prep.owner != ex) {
        return refuse(err, GL_DSP_BUSY, "axis", (double)ex->axis,
                      "the other axis's multisine holds the unit's multisine store (one at a "
                      "time): abort it first",
                      0, 0);
    }
    layout L;
    plan_layout(info.period, info.lines, &L);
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
    ex->jp = 0;
    ex->k = 0;
    ex->total = info.total;
    ex->transient = p->transient;
    ex->periods_all =
        (uint16_t)((uint32_t)p->periods + p->transient > 65535u ? 65535u
                                                                : (uint32_t)p->periods + p->transient);
    ex->exact = L.exact;
    ex->out_scale = p->amplitude / 32767.0;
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
                    refines_done++;
                    prep.phase = PH_REFINE;
                } else {
                    prep.n0 = prep.best[0].n;
                    qscale = (float)(32767.0 / prep.peak);
                    prep.phase = PH_PASS2;
                }
            }
            break;
        case PH_REFINE:
            spent += 64u * (5u + 2u * prep.ncand);
            if (refine_lines(64)) {
                refine_end();
                prep.col = 0;
                qscale = (float)(32767.0 / prep.peak);
                prep.phase = PH_PASS2;
            }
            break;
        case PH_PASS2:
            run_column(2);
            spent += col_work(&prep.L, prep.K, prep.col, 2);
            if (++prep.col >= prep.L.n1) {
                prep.phase = PH_DONE;
                ex->n0 = prep.n0;
                ex->c1 = (uint16_t)(prep.n0 % prep.L.n1);
                ex->c2 = (uint16_t)(prep.n0 / prep.L.n1);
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

/* The stored sample at slot s, at full amplitude. */
static double ms_slot(const gl_excitation *ex, uint32_t s)
{
    if (ex->exact) {
#ifdef GL_REAL_FLOAT
        return (double)ms.f[s];
#else
        return ms.d[s];
#endif
    }
    return (double)ms.q[s] * ex->out_scale;
}

/* MultisineSchedule's fade_in: 1/2 (1 - cos(pi (j + 1) / F)) for j + 1 < F = max(N/2, 1). */
static double fade_in(uint32_t j, uint32_t n)
{
    uint32_t f = n / 2 > 1 ? n / 2 : 1;
    if (j + 1 >= f) {
        return 1.0;
    }
#ifdef GL_REAL_FLOAT
    /* cos(pi (j + 1) / F) = cos(2 pi (j + 1) / 2F), exactly reduced */
    float c, s;
    turn_f(j + 1, 2u * f, &c, &s);
    return (double)(0.5f * (1.0f - c));
#else
    return 0.5 * (1.0 - cos(GL_PI * (double)(j + 1) / (double)f));
#endif
}

double gl_multisine_value_at(const gl_excitation *ex, uint64_t k)
{
    if (ex->state != GL_EX_MULTISINE || k >= ex->total || ex->period == 0) {
        return 0.0;
    }
    /* a multisine has fewer than 2^32 samples: 131070 periods of at most 4000 */
    uint32_t j = (uint32_t)k % ex->period;
    uint32_t n = (j + ex->n0) % ex->period;
    double v = ms_slot(ex, (n % ex->cols) * ex->rows + n / ex->cols);
    if (k < ex->period && ex->transient > 0) {
        return fade_in(j, ex->period) * v;
    }
    return v;
}

double gl_multisine_bound(const gl_excitation *ex)
{
    return ex->exact ? 0.0 : GL_MS_Q_BOUND(ex->amplitude);
}

/* Single precision: the phase in whole turns in double, then sin on the reduced fraction. */
#ifdef GL_REAL_FLOAT
static float sin_turns_f(double turns)
{
    double fr = turns - floor(turns);            /* [0, 1) */
    uint32_t t = (uint32_t)(fr * 16777216.0);    /* 2^24 steps of a turn */
    float c, s;
    turn_f(t, 16777216u, &c, &s);
    /* the remainder below a step (< 3.7e-7 rad): first order */
    float e = (float)((fr * 16777216.0 - (double)t) * (GL_TAU / 16777216.0));
    return s + c * e;
}
#endif

static double sweep_value(const gl_excitation *ex)
{
#ifdef GL_REAL_FLOAT
    return (double)((float)ex->amplitude * sin_turns_f(ex->f_hz * ((double)ex->j * GL_TS_S)));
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
            ex->j = 0;
            if (ex->step < ex->steps) {
                ex->f_hz = ex->start_hz + (double)ex->step * ex->step_hz;
                ex->n_step = samples_for(ex->cycles, ex->f_hz);
            }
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
        double v = ms_slot(ex, (uint32_t)ex->c1 * ex->rows + ex->c2);
        if (ex->k < ex->period && ex->transient > 0) {
            v *= fade_in(ex->jp, ex->period);
        }
        out->value = v;
        uint32_t period = (uint32_t)ex->k / ex->period;
        out->index = (uint16_t)(period > 65535u ? 65535u : period);
        out->total = ex->periods_all;
        out->transient = ex->transient;
        if (ex->jp == 0) {
            out->events |= GL_EXEV_PERIOD;
        }
        ex->k++;
        if (++ex->jp >= ex->period) {
            ex->jp = 0;
        }
        /* the next sample n + 1 of the (rotated) period: column and row */
        if (++ex->c1 >= ex->cols) {
            ex->c1 = 0;
            if (++ex->c2 >= ex->rows) {
                ex->c2 = 0;
            }
        }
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
