/*
 * plant.c — the reference gimbal axis of examples/plant.h: a torque loop, a rigid body with
 * one structural mode (a resonance, optionally with its anti-resonance) and a pure delay,
 * exactly discretized at 1 kHz (matrix exponential of the augmented state space; the delay
 * as whole ticks plus an exactly split fraction). Host-only code, no heap.
 */
#include "plant.h"

#include <math.h>
#include <string.h>

#define TS 1e-3
#define PI_ 3.14159265358979323846
#define NS GL_PLANT_STATES
#define RING (GL_PLANT_MAX_DELAY_TICKS + 2)

/* ---- small dense helpers (augmented matrices) ---- */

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
    double wp = 2.0 * PI_ * p->c.res_hz, wt = 2.0 * PI_ * p->c.tl_hz;
    /* state: 0 body rate, 1 z, 2 z' (z = wp^2 / (s^2 + 2 zp wp s + wp^2) of the body rate),
     * 3 body angle, 4 torque, 5 its derivative; input: the delayed command */
    if (p->c.tl_hz > 0.0) {
        m[0][4] = 1.0 / p->c.J;
        m[4][5] = 1.0;
        m[5][4] = -wt * wt;
        m[5][5] = -2.0 * p->c.tl_zeta * wt;
        m[5][NS] = wt * wt;
    } else {
        m[0][NS] = 1.0 / p->c.J;
    }
    if (p->c.res_hz > 0.0) {
        m[1][2] = 1.0;
        m[2][0] = wp * wp;
        m[2][1] = -wp * wp;
        m[2][2] = -2.0 * p->c.res_zeta * wp;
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

/* The gyro's rate as out . x: the body rate, z, or B's numerator over z (the bi-quad
 * (wp^2/wz^2) N/D = (wp^2 v + (2 zz wz - 2 zp wp) z' + (wz^2 - wp^2) z) / wz^2 with
 * z'' = wp^2 (v - z) - 2 zp wp z'). */
static void output_row(gl_plant *p)
{
    memset(p->out, 0, sizeof p->out);
    if (p->c.res_hz <= 0.0) {
        p->out[0] = 1.0;
    } else if (p->c.anti_hz <= 0.0) {
        p->out[1] = 1.0;
    } else {
        double wp = 2.0 * PI_ * p->c.res_hz, wz = 2.0 * PI_ * p->c.anti_hz;
        p->out[0] = wp * wp / (wz * wz);
        p->out[1] = (wz * wz - wp * wp) / (wz * wz);
        p->out[2] = (2.0 * p->c.anti_zeta * wz - 2.0 * p->c.res_zeta * wp) / (wz * wz);
    }
}

static int part_ok(double hz, double zeta)
{
    return isfinite(hz) && (hz <= 0.0 || (isfinite(zeta) && zeta > 0.0));
}

int gl_plant_init(gl_plant *p, const gl_plant_config *c)
{
    int bad = !(isfinite(c->J) && c->J > 0.0) ||
              !(isfinite(c->delay_s) && c->delay_s >= 0.0 &&
                c->delay_s <= GL_PLANT_MAX_DELAY_TICKS * TS) ||
              !part_ok(c->res_hz, c->res_zeta) || !part_ok(c->anti_hz, c->anti_zeta) ||
              !part_ok(c->tl_hz, c->tl_zeta);
    memset(p, 0, sizeof *p);
    p->c = *c;
    if (bad) {
        memset(&p->c, 0, sizeof p->c);
        p->c.J = 1.0;
    }
    output_row(p);
    /* delay_s as a model file's: the torque loop's low-frequency lag is part of it
     * (AxisModel::transport_delay_s) */
    p->transport_s = p->c.delay_s;
    if (p->c.tl_hz > 0.0) {
        p->transport_s -= 2.0 * p->c.tl_zeta / (2.0 * PI_ * p->c.tl_hz);
        if (p->transport_s < 0.0) {
            p->transport_s = 0.0;
        }
    }
    double ticks = p->transport_s / TS;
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
    double y = gl_plant_rate(p);
    if (p->noise_sigma > 0.0) {
        y += p->noise_sigma * gaussian(p);
    }
    return y;
}

double gl_plant_rate(const gl_plant *p)
{
    double y = 0.0;
    for (int i = 0; i < NS; i++) {
        y += p->out[i] * p->x[i];
    }
    return y;
}

double gl_plant_angle(const gl_plant *p)
{
    return p->x[3];
}

double gl_plant_torque(const gl_plant *p)
{
    if (p->c.tl_hz > 0.0) {
        return p->x[4];
    }
    /* the command acting at the end of the last tick: u[k - d] */
    return p->ring[(p->head + RING - (unsigned)p->d) % RING];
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
    *re = 0.0;
    *im = 0.0;
    for (int i = 0; i < NS; i++) {
        *re += p->out[i] * x[i].re;
        *im += p->out[i] * x[i].im;
    }
}
