/*
 * plant.c — the reference gimbal axis of examples/plant.h: a rigid body with one structural
 * resonance and a pure delay, exactly discretized at 1 kHz (matrix exponential of the
 * augmented state space; the delay as whole ticks plus an exactly split fraction). Host-only
 * code, no heap.
 */
#include "plant.h"

#include <math.h>
#include <string.h>

#define TS 1e-3
#define PI_ 3.14159265358979323846
#define NS 4 /* states */
#define RING (GL_PLANT_MAX_DELAY_TICKS + 2)

/* ---- small dense helpers (5 x 5 augmented matrices) ---- */

#define NA (NS + 1)

static void mat_mul(double r[NA][NA], double a[NA][NA], double b[NA][NA])
{
    double t[NA][NA];
    for (int i = 0; i < NA; i++) {
        for (int j = 0; j < NA; j++) {
            double s = 0;
            for (int k = 0; k < NA; k++) {
                s += a[i][k] * b[k][j];
            }
            t[i][j] = s;
        }
    }
    memcpy(r, t, sizeof t);
}

/* e^(M t) by scaling and squaring with a 20-term Taylor series. */
static void expm(double m[NA][NA], double t, double out[NA][NA])
{
    double norm = 0;
    for (int j = 0; j < NA; j++) {
        double c = 0;
        for (int i = 0; i < NA; i++) {
            c += fabs(m[i][j] * t);
        }
        norm = c > norm ? c : norm;
    }
    int s = 0;
    while (norm > 0.25 && s < 60) {
        norm *= 0.5;
        s++;
    }
    double scale = t / ldexp(1.0, s);
    double a[NA][NA], term[NA][NA], sum[NA][NA];
    for (int i = 0; i < NA; i++) {
        for (int j = 0; j < NA; j++) {
            a[i][j] = m[i][j] * scale;
            term[i][j] = i == j ? 1.0 : 0.0;
            sum[i][j] = term[i][j];
        }
    }
    for (int n = 1; n <= 20; n++) {
        mat_mul(term, term, a);
        for (int i = 0; i < NA; i++) {
            for (int j = 0; j < NA; j++) {
                term[i][j] /= n;
                sum[i][j] += term[i][j];
            }
        }
    }
    for (int k = 0; k < s; k++) {
        mat_mul(sum, sum, sum);
    }
    memcpy(out, sum, sizeof sum);
}

/* Phi(t) and Gamma(t) = integral_0^t e^(A s) ds B of the plant's state space. */
static void discretize(const gl_plant *p, double t, double phi[NS][NS], double gam[NS])
{
    double m[NA][NA];
    memset(m, 0, sizeof m);
    double w = 2.0 * PI_ * p->res_hz;
    /* state: 0 body rate, 1 gyro x_f, 2 gyro v_f, 3 body angle; input torque */
    m[0][NS] = 1.0 / p->J;
    if (p->resonance) {
        m[1][2] = 1.0;
        m[2][0] = w * w;
        m[2][1] = -w * w;
        m[2][2] = -2.0 * p->res_zeta * w;
    }
    m[3][0] = 1.0;
    double e[NA][NA];
    if (t <= 0.0) {
        memset(e, 0, sizeof e);
        for (int i = 0; i < NA; i++) {
            e[i][i] = 1.0;
        }
    } else {
        expm(m, t, e);
    }
    for (int i = 0; i < NS; i++) {
        for (int j = 0; j < NS; j++) {
            phi[i][j] = e[i][j];
        }
        gam[i] = e[i][NS];
    }
}

static int output_index(const gl_plant *p)
{
    return p->resonance ? 1 : 0;
}

int gl_plant_init(gl_plant *p, double J, double delay_s, double res_hz, double res_zeta)
{
    int bad = !(isfinite(J) && J > 0.0) ||
              !(isfinite(delay_s) && delay_s >= 0.0 &&
                delay_s <= GL_PLANT_MAX_DELAY_TICKS * TS) ||
              !isfinite(res_hz) || (res_hz > 0.0 && !(isfinite(res_zeta) && res_zeta > 0.0));
    memset(p, 0, sizeof *p);
    if (bad) {
        J = 1.0;
        delay_s = 0.0;
        res_hz = 0.0;
        res_zeta = 0.0;
    }
    p->J = J;
    p->delay_s = delay_s;
    p->res_hz = res_hz;
    p->res_zeta = res_zeta;
    p->resonance = res_hz > 0.0;
    double ticks = delay_s / TS;
    p->d = (int)floor(ticks + 1e-12);
    p->e = ticks - p->d;
    if (p->e < 1e-12) {
        p->e = 0.0;
    }
    if (p->d > GL_PLANT_MAX_DELAY_TICKS) {
        p->d = GL_PLANT_MAX_DELAY_TICKS;
    }
    /* over a tick: first e ts the older command, then (1 - e) ts the newer one */
    double phi_new[NS][NS], g_new[NS], phi_old[NS][NS], g_old[NS];
    discretize(p, TS, p->phi, g_new);
    discretize(p, (1.0 - p->e) * TS, phi_new, p->gb);
    discretize(p, p->e * TS, phi_old, g_old);
    (void)g_new;
    (void)phi_old;
    for (int i = 0; i < NS; i++) {
        double s = 0;
        for (int j = 0; j < NS; j++) {
            s += phi_new[i][j] * g_old[j];
        }
        p->ga[i] = s;
    }
    return bad ? -1 : 0;
}

void gl_plant_set_noise(gl_plant *p, double sigma, uint64_t seed)
{
    p->noise_sigma = seed ? sigma : 0.0;
    p->rng = seed ? seed : 1u;
    p->have_spare = 0;
}

static double uniform01(gl_plant *p)
{
    uint64_t x = p->rng;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    p->rng = x;
    uint64_t r = x * 2685821657736338717ull;
    return ((double)(r >> 11) + 1.0) * (1.0 / 9007199254740992.0); /* (0, 1] */
}

static double gaussian(gl_plant *p)
{
    if (p->have_spare) {
        p->have_spare = 0;
        return p->spare;
    }
    double u1 = uniform01(p), u2 = uniform01(p);
    double r = sqrt(-2.0 * log(u1));
    p->spare = r * sin(2.0 * PI_ * u2);
    p->have_spare = 1;
    return r * cos(2.0 * PI_ * u2);
}

double gl_plant_step(gl_plant *p, double torque_nm)
{
    p->head = (p->head + 1) % RING;
    p->ring[p->head] = torque_nm;
    double u_new = p->ring[(p->head + RING - (unsigned)p->d) % RING];
    double u_old = p->ring[(p->head + RING - (unsigned)p->d - 1u) % RING];
    double x[NS];
    for (int i = 0; i < NS; i++) {
        double s = 0;
        for (int j = 0; j < NS; j++) {
            s += p->phi[i][j] * p->x[j];
        }
        x[i] = s + p->ga[i] * u_old + p->gb[i] * u_new;
    }
    memcpy(p->x, x, sizeof x);
    p->k++;
    double y = p->x[output_index(p)];
    if (p->noise_sigma > 0.0) {
        y += p->noise_sigma * gaussian(p);
    }
    return y;
}

double gl_plant_rate(const gl_plant *p)
{
    return p->x[output_index(p)];
}

double gl_plant_angle(const gl_plant *p)
{
    return p->x[3];
}

/* ---- the analytic sampled response: C (zI - Phi)^-1 (gb z^-d + ga z^(-d-1)) ---- */

typedef struct cplx {
    double re, im;
} cplx;

static cplx cmul(cplx a, cplx b)
{
    cplx r = {a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re};
    return r;
}

static cplx cdiv(cplx a, cplx b)
{
    double d = b.re * b.re + b.im * b.im;
    cplx r = {(a.re * b.re + a.im * b.im) / d, (a.im * b.re - a.re * b.im) / d};
    return r;
}

static cplx csub(cplx a, cplx b)
{
    cplx r = {a.re - b.re, a.im - b.im};
    return r;
}

void gl_plant_frf(const gl_plant *p, double f_hz, double *re, double *im)
{
    double th = 2.0 * PI_ * f_hz * TS;
    cplx z = {cos(th), sin(th)};
    cplx zi = {cos(-th), sin(-th)};
    cplx zd = {cos(-th * p->d), sin(-th * p->d)};
    cplx zd1 = cmul(zd, zi);
    cplx a[NS][NS + 1];
    for (int i = 0; i < NS; i++) {
        for (int j = 0; j < NS; j++) {
            a[i][j].re = (i == j ? z.re : 0.0) - p->phi[i][j];
            a[i][j].im = i == j ? z.im : 0.0;
        }
        cplx gb = {p->gb[i], 0}, ga = {p->ga[i], 0};
        cplx rhs = cmul(gb, zd);
        cplx t = cmul(ga, zd1);
        a[i][NS].re = rhs.re + t.re;
        a[i][NS].im = rhs.im + t.im;
    }
    /* Gaussian elimination with partial pivoting */
    for (int c = 0; c < NS; c++) {
        int piv = c;
        double best = 0;
        for (int r = c; r < NS; r++) {
            double m = hypot(a[r][c].re, a[r][c].im);
            if (m > best) {
                best = m;
                piv = r;
            }
        }
        if (piv != c) {
            for (int j = 0; j <= NS; j++) {
                cplx t = a[c][j];
                a[c][j] = a[piv][j];
                a[piv][j] = t;
            }
        }
        for (int r = c + 1; r < NS; r++) {
            cplx f = cdiv(a[r][c], a[c][c]);
            for (int j = c; j <= NS; j++) {
                a[r][j] = csub(a[r][j], cmul(f, a[c][j]));
            }
        }
    }
    cplx x[NS];
    for (int r = NS - 1; r >= 0; r--) {
        cplx s = a[r][NS];
        for (int j = r + 1; j < NS; j++) {
            s = csub(s, cmul(a[r][j], x[j]));
        }
        x[r] = cdiv(s, a[r][r]);
    }
    cplx y = x[output_index(p)];
    *re = y.re;
    *im = y.im;
}
