/*
 * gl_sos.c — second-order sections for the device kit (docs/protocol.md "Second-order
 * sections"): the check a device applies before running uploaded sections
 * (link::sos::WireSections::check), the TDF-II cascade (lti::SosFilter, the same difference
 * equations in the same order, so results agree with the host to rounding), the speed
 * controller running uploaded sections (control::Fopid: gains, clamp anti-windup, bumpless
 * changes) and the bumpless filter chain (shaping::FilterChain::set_sections).
 *
 * C99, no heap, no stdio. See include/gimbal_dsp.h for the API.
 */
#include "gimbal_dsp.h"

#include "gl_build.h"
#include "gl_math.h"

#include <math.h>
#include <string.h>

/* Tolerance of "a pole at z = 1" for the coefficients as stored: the host's 1e-12 in a double
 * build; a few float ulps in a float build (a section with a pole at 1 in double keeps it,
 * within rounding, in float). */
#ifdef GL_REAL_FLOAT
#define GL_INTEGRATOR_TOL_STORED 1e-6
#else
#define GL_INTEGRATOR_TOL_STORED GL_INTEGRATOR_TOL
#endif

static const char COEFF_NAMES[] = "b0\0b1\0b2\0a1\0a2";

static const char *cascade_name(enum gl_cascade which)
{
    switch (which) {
    case GL_CASCADE_INTEGRAL:
        return "integral";
    case GL_CASCADE_DERIVATIVE:
        return "derivative";
    default:
        return "chain";
    }
}

/* ------------------------------------------------------------------------------------------
 * Rows
 * ---------------------------------------------------------------------------------------- */

static void array_row(const void *ctx, unsigned k, double c[5])
{
    const double(*rows)[5] = (const double(*)[5])ctx;
    memcpy(c, rows[k], 5 * sizeof(double));
}

gl_rows gl_rows_array(unsigned n, const double (*rows)[5])
{
    gl_rows r;
    r.n = (uint8_t)(n > 255 ? 255 : n);
    r.get = array_row;
    r.ctx = (const void *)rows;
    return r;
}

static void get_row(const gl_rows *rows, unsigned k, double c[5])
{
    rows->get(rows->ctx, k, c);
}

/* ------------------------------------------------------------------------------------------
 * The check
 * ---------------------------------------------------------------------------------------- */

static void set_error(gl_dsp_error *err, uint8_t code, const char *field, uint8_t section,
                      const char *coeff, double value, const char *allowed)
{
    if (!err) {
        return;
    }
    err->code = code;
    err->section = section;
    err->field = field;
    err->coeff = coeff;
    err->value = value;
    err->value_text = NULL;
    err->allowed = allowed;
    err->args[0] = 0.0;
    err->args[1] = 0.0;
}

/* One pass over the rows; `stored` checks them as gl_real stores them. One exit for every
 * refusal (its fields are gathered on the way). */
static uint8_t check_rows(const gl_rows *rows, enum gl_cascade which, gl_dsp_error *err,
                          int stored)
{
    static const char *const COUNTS[3] = {"1 to 12 sections", "0 to 12 sections",
                                          "0 to 8 sections"};
    unsigned hi = which == GL_CASCADE_CHAIN ? GL_MAX_CHAIN_SECTIONS : GL_MAX_SECTIONS;
    unsigned n = rows->n, integrators = 0, i;
    double tol = stored ? GL_INTEGRATOR_TOL_STORED : GL_INTEGRATOR_TOL;
    uint8_t code = GL_DSP_OUT_OF_RANGE, section = 0;
    const char *coeff = "sections", *allowed = COUNTS[which];
    double value = (double)n;
    if (n > hi) {
        code = GL_DSP_MALFORMED;
        goto refused;
    }
    if (n < (which == GL_CASCADE_INTEGRAL ? 1u : 0u)) {
        goto refused;
    }
    for (i = 0; i < n; i++) {
        double r[5];
        int c;
        get_row(rows, i, r);
        section = (uint8_t)(i + 1);
        for (c = 0; c < 5; c++) {
            if (stored) {
                r[c] = (double)(gl_real)r[c];
            }
            if (!gli_finite(r[c])) {
                coeff = gli_nth(COEFF_NAMES, (unsigned)c);
                value = r[c];
                allowed = stored ? "a finite number in single precision" : "a finite number";
                goto refused;
            }
        }
        double a1 = r[3], a2 = r[4];
        /* Jury: both poles inside iff |a2| < 1 and |a1| < 1 + a2; a pole at 1: 1 + a1 + a2 = 0. */
        int at_one = fabs(1.0 + a1 + a2) <= tol * (1.0 + fabs(a1) + fabs(a2));
        int stable = fabs(a2) < 1.0 && fabs(a1) < 1.0 + a2;
        if (which == GL_CASCADE_INTEGRAL && at_one && fabs(a2) < 1.0) {
            if (++integrators > 1) {
                coeff = "a1";
                value = a1;
                allowed = "at most one pole at z = 1 in the integral cascade (one integrator)";
                goto refused;
            }
        } else if (!stable) {
            c = fabs(a2) >= 1.0 ? 4 : 3;
            coeff = gli_nth(COEFF_NAMES, (unsigned)c);
            value = r[c];
            allowed = which == GL_CASCADE_INTEGRAL
                          ? "a stable section (|a2| < 1, |a1| < 1 + a2) or one pole at z = 1 "
                            "exactly"
                          : (stored ? "a stable section (|a2| < 1, |a1| < 1 + a2) in single "
                                      "precision"
                                    : "a stable section (|a2| < 1, |a1| < 1 + a2)");
            goto refused;
        }
    }
    return GL_DSP_OK;
refused:
    set_error(err, code, cascade_name(which), section, coeff, value, allowed);
    return code;
}

uint8_t gl_sections_check(const gl_rows *rows, enum gl_cascade which, gl_dsp_error *err)
{
    uint8_t st = check_rows(rows, which, err, 0);
    if (st != GL_DSP_OK) {
        return st;
    }
    if (sizeof(gl_real) < sizeof(double)) {
        st = check_rows(rows, which, err, 1);
    }
    if (st == GL_DSP_OK && err) {
        set_error(err, GL_DSP_OK, NULL, 0, NULL, 0.0, NULL);
    }
    return st;
}

/* ------------------------------------------------------------------------------------------
 * The cascade, on raw arrays (shared by gl_sos, the controller's paths and the chain)
 * ---------------------------------------------------------------------------------------- */

static void cas_load(gl_real (*c)[5], gl_real (*s)[2], unsigned n, const gl_rows *rows)
{
    for (unsigned i = 0; i < n; i++) {
        double r[5];
        get_row(rows, i, r);
        for (int k = 0; k < 5; k++) {
            c[i][k] = (gl_real)r[k];
        }
        s[i][0] = 0;
        s[i][1] = 0;
    }
}

static void cas_reset(gl_real (*s)[2], unsigned n)
{
    for (unsigned i = 0; i < n; i++) {
        s[i][0] = 0;
        s[i][1] = 0;
    }
}

static gl_real cas_process(const gl_real (*c)[5], gl_real (*s)[2], unsigned n, gl_real x)
{
    gl_real v = x;
    for (unsigned i = 0; i < n; i++) {
        const gl_real *ci = c[i];
        gl_real *si = s[i];
        gl_real y = ci[0] * v + si[0];
        si[0] = ci[1] * v - ci[3] * y + si[1];
        si[1] = ci[2] * v - ci[4] * y;
        v = y;
    }
    return v;
}

static gl_real cas_peek(const gl_real (*c)[5], const gl_real (*s)[2], unsigned n, gl_real x)
{
    gl_real v = x;
    for (unsigned i = 0; i < n; i++) {
        v = c[i][0] * v + s[i][0];
    }
    return v;
}

/* peek(x) = p x + q, for an old cascade evaluated once more at a switch. */
static void cas_affine(const gl_real (*c)[5], const gl_real (*s)[2], unsigned n, gl_real *p,
                       gl_real *q)
{
    gl_real pp = 1, qq = 0;
    for (unsigned i = 0; i < n; i++) {
        pp = c[i][0] * pp;
        qq = c[i][0] * qq + s[i][0];
    }
    *p = pp;
    *q = qq;
}

static gl_real real_abs(gl_real v)
{
    return v < 0 ? -v : v;
}

/* In gl_real: a float unit has no double arithmetic to spare (the tolerance is 1e-6 there). */
static int cas_integrating(const gl_real *c)
{
    gl_real d = (gl_real)1 + c[3] + c[4];
    return real_abs(d) <= (gl_real)GL_INTEGRATOR_TOL_STORED *
                              ((gl_real)1 + real_abs(c[3]) + real_abs(c[4]));
}

static void cas_set_section(const gl_real (*c)[5], gl_real (*s)[2], unsigned i, gl_real v,
                            gl_real y)
{
    s[i][1] = c[i][2] * v - c[i][4] * y;
    s[i][0] = c[i][1] * v - c[i][3] * y + s[i][1];
}

GL_NOINLINE static gl_real dc_num(const gl_real *c)
{
    return c[0] + c[1] + c[2];
}

GL_NOINLINE static gl_real dc_den(const gl_real *c)
{
    return (gl_real)1 + c[3] + c[4];
}

static bool cas_steady_input(const gl_real (*c)[5], gl_real (*s)[2], unsigned n, gl_real x,
                             gl_real *out)
{
    gl_real v = x;
    for (unsigned i = 0; i < n; i++) {
        if (cas_integrating(c[i])) {
            if (v != 0) {
                cas_reset(s, n);
                return false;
            }
            cas_set_section(c, s, i, 0, 0);
            continue;
        }
        gl_real y = dc_num(c[i]) / dc_den(c[i]) * v;
        cas_set_section(c, s, i, v, y);
        v = y;
    }
    if (out) {
        *out = v;
    }
    return true;
}

static int finite_nonzero(gl_real v)
{
    return isfinite(v) && v != 0;
}

/* No integrator: the input whose steady output is y, y / (product of the DC gains), then
 * the cascade from it. One integrator k: held at output y / (the DC gain after it) with zero
 * input (the sections before it at rest), then the rest from that. More: none exists. */
static bool cas_steady_output(const gl_real (*c)[5], gl_real (*s)[2], unsigned n, gl_real y,
                              gl_real *xin)
{
    unsigned count = 0, k = 0, from, i;
    for (i = 0; i < n; i++) {
        if (cas_integrating(c[i])) {
            if (count == 0) {
                k = i;
            }
            count++;
        }
    }
    from = count ? k + 1 : 0;
    gl_real g = 1;
    for (i = from; i < n; i++) {
        g = g * (dc_num(c[i]) / dc_den(c[i]));
    }
    if (count > 1 || !finite_nonzero(g)) {
        cas_reset(s, n);
        return false;
    }
    gl_real v = y / g;
    if (xin) {
        *xin = count ? 0 : v;
    }
    if (count) {
        for (i = 0; i < k; i++) {
            cas_set_section(c, s, i, 0, 0);
        }
        cas_set_section(c, s, k, 0, v);
    }
    for (i = from; i < n; i++) {
        gl_real o = dc_num(c[i]) / dc_den(c[i]) * v;
        cas_set_section(c, s, i, v, o);
        v = o;
    }
    return true;
}

static void cas_in_force(const gl_real (*c)[5], unsigned n, gl_sections *out)
{
    memset(out, 0, sizeof *out);
    out->n = (uint8_t)n;
    for (unsigned i = 0; i < n; i++) {
        for (int k = 0; k < 5; k++) {
            out->c[i][k] = (double)c[i][k];
        }
    }
}

/* ------------------------------------------------------------------------------------------
 * gl_sos
 * ---------------------------------------------------------------------------------------- */

#define CC(f) ((const gl_real(*)[5])(f)->c)
#define CS(f) ((const gl_real(*)[2])(f)->s)

void gl_sos_load(gl_sos *f, const gl_rows *rows)
{
    unsigned n = rows->n > GL_MAX_SECTIONS ? GL_MAX_SECTIONS : rows->n;
    memset(f, 0, sizeof *f);
    f->n = (uint8_t)n;
    cas_load(f->c, f->s, n, rows);
}

void gl_sos_reset(gl_sos *f)
{
    cas_reset(f->s, f->n);
}

gl_real gl_sos_process(gl_sos *f, gl_real x)
{
    return cas_process(CC(f), f->s, f->n, x);
}

gl_real gl_sos_peek(const gl_sos *f, gl_real x)
{
    return cas_peek(CC(f), CS(f), f->n, x);
}

bool gl_sos_set_steady_input(gl_sos *f, gl_real x, gl_real *y)
{
    return cas_steady_input(CC(f), f->s, f->n, x, y);
}

bool gl_sos_set_steady_output(gl_sos *f, gl_real y, gl_real *x)
{
    return cas_steady_output(CC(f), f->s, f->n, y, x);
}

void gl_sos_in_force(const gl_sos *f, gl_sections *out)
{
    cas_in_force(CC(f), f->n, out);
}

/* ------------------------------------------------------------------------------------------
 * The controller's paths (control::fopid::Path)
 * ---------------------------------------------------------------------------------------- */

enum { OLD_SAME = 0, OLD_OTHER = 1, OLD_NONE = 2 };

static void path_init(gl_path *p, const gl_rows *rows, gl_real gain, int gain_before)
{
    memset(p, 0, sizeof *p);
    p->gain = gain;
    p->gain_before = (uint8_t)gain_before;
    if (rows && rows->n > 0) {
        gl_sos_load(&p->f, rows);
        p->has_filter = 1;
    }
}

static gl_real path_input(int gain_before, gl_real g, gl_real a)
{
    return gain_before ? g * a : a;
}

static gl_real path_scale(int gain_before, gl_real g, gl_real y)
{
    return gain_before ? y : g * y;
}

/* The old term's value at the switch sample (Path::old_raw / Path::value). */
static gl_real path_old(const gl_path *p, gl_real a)
{
    gl_real x = path_input(p->gain_before, p->old_gain, a);
    switch (p->old_kind) {
    case OLD_SAME:
        return p->has_filter ? path_scale(p->gain_before, p->old_gain, gl_sos_peek(&p->f, x))
                             : 0;
    case OLD_OTHER:
        return path_scale(p->gain_before, p->old_gain, p->old_p * x + p->old_q);
    default:
        return 0;
    }
}

static gl_real path_value(const gl_path *p, gl_real a, gl_real decay)
{
    gl_real raw;
    if (p->armed) {
        raw = path_old(p, a);
    } else {
        gl_real x = path_input(p->gain_before, p->gain, a);
        raw = p->has_filter ? path_scale(p->gain_before, p->gain, gl_sos_peek(&p->f, x)) : 0;
    }
    return raw + p->offset * decay;
}

static gl_real path_step(gl_path *p, gl_real a, gl_real decay)
{
    p->offset *= decay;
    int have_old = p->armed;
    gl_real old = have_old ? path_old(p, a) : 0;
    gl_real x = path_input(p->gain_before, p->gain, a);
    gl_real raw = p->has_filter ? gl_sos_process(&p->f, x) : 0;
    gl_real nw = path_scale(p->gain_before, p->gain, raw);
    if (have_old) {
        p->offset += old - nw;
        p->armed = 0;
    }
    p->last_raw = raw;
    p->last_input = a;
    return nw + p->offset;
}

/* Path::change with a gain only. */
GL_NOINLINE static void path_change_gain(gl_path *p, gl_real gain)
{
    if (gain == p->gain) {
        return;
    }
    if (!p->armed) {
        p->armed = 1;
        p->old_kind = OLD_SAME;
        p->old_gain = p->gain;
    }
    p->gain = gain;
}

/* Path::change with a new cascade (rows->n == 0: no cascade), the gain kept. */
static void path_change_filter(gl_path *p, const gl_rows *rows)
{
    /* What the cascade in force at the last tick gives at the switch: keep it as peek = p x + q. */
    if (!p->armed || p->old_kind == OLD_SAME) {
        if (!p->armed) {
            p->old_gain = p->gain;
        }
        if (p->has_filter) {
            cas_affine(CC(&p->f), CS(&p->f), p->f.n, &p->old_p, &p->old_q);
            p->old_kind = OLD_OTHER;
        } else {
            p->old_kind = OLD_NONE;
        }
        p->armed = 1;
    }
    if (rows && rows->n > 0) {
        gl_sos_load(&p->f, rows);
        p->has_filter = 1;
        /* Hold the current integral value, or assume the last input held forever. */
        bool ok = p->gain_before ? gl_sos_set_steady_output(&p->f, p->last_raw, NULL)
                                 : gl_sos_set_steady_input(&p->f, p->last_input, NULL);
        if (!ok) {
            gl_sos_reset(&p->f);
        }
    } else {
        memset(&p->f, 0, sizeof p->f);
        p->has_filter = 0;
    }
}

GL_NOINLINE static void path_reset(gl_path *p)
{
    if (p->has_filter) {
        gl_sos_reset(&p->f);
    }
    p->offset = 0;
    p->last_raw = 0;
    p->last_input = 0;
    p->armed = 0;
}

/* ------------------------------------------------------------------------------------------
 * The controller (control::Fopid running uploaded sections)
 * ---------------------------------------------------------------------------------------- */

static uint8_t check_pair(const gl_rows *integral, const gl_rows *derivative, gl_dsp_error *err)
{
    uint8_t st = gl_sections_check(integral, GL_CASCADE_INTEGRAL, err);
    if (st != GL_DSP_OK) {
        return st;
    }
    if (derivative) {
        st = gl_sections_check(derivative, GL_CASCADE_DERIVATIVE, err);
    }
    return st;
}

uint8_t gl_controller_init(gl_controller *c, double kp, double ki, double kd, double limit,
                           bool anti_windup, const gl_rows *integral,
                           const gl_rows *derivative, gl_dsp_error *err)
{
    uint8_t st = check_pair(integral, derivative, err);
    if (st != GL_DSP_OK) {
        return st;
    }
    memset(c, 0, sizeof *c);
    c->kp = (gl_real)kp;
    c->limit = (gl_real)limit;
    /* exp(-ts / transfer_time) = exp(-0.05), bit for bit the host's (no exp() linked) */
    c->decay = (gl_real)0x1.e7078b0a726a6p-1;
    c->anti_windup = anti_windup ? 1 : 0;
    path_init(&c->i, integral, (gl_real)ki, 1);
    path_init(&c->d, derivative, (gl_real)kd, 0);
    return GL_DSP_OK;
}

gl_real gl_controller_step(gl_controller *c, gl_real e, bool saturated_prev)
{
    gl_real p = c->kp * e;
    gl_real d = path_step(&c->d, e, c->decay);
    int clamped = 0;
    if (c->anti_windup) {
        if (saturated_prev) {
            clamped = 1;
        } else {
            gl_real u = p + path_value(&c->i, e, c->decay) + d;
            clamped = u > c->limit || u < -c->limit;
        }
    }
    gl_real i = clamped ? path_step(&c->i, 0, c->decay) : path_step(&c->i, e, c->decay);
    gl_real unsat = p + i + d;
    gl_real out = unsat;
    if (out < -c->limit) {
        out = -c->limit;
    }
    if (out > c->limit) {
        out = c->limit;
    }
    c->terms.p = p;
    c->terms.i = i;
    c->terms.d = d;
    c->terms.unsaturated = unsat;
    c->terms.output = out;
    c->terms.saturated = (uint8_t)(out != unsat || saturated_prev);
    return out;
}

void gl_controller_set_gains(gl_controller *c, double kp, double ki, double kd)
{
    path_change_gain(&c->i, (gl_real)ki);
    path_change_gain(&c->d, (gl_real)kd);
    c->kp = (gl_real)kp;
}

uint8_t gl_controller_set_sections(gl_controller *c, const gl_rows *integral,
                                   const gl_rows *derivative, gl_dsp_error *err)
{
    uint8_t st = check_pair(integral, derivative, err);
    if (st != GL_DSP_OK) {
        return st;
    }
    path_change_filter(&c->i, integral);
    path_change_filter(&c->d, derivative);
    return GL_DSP_OK;
}

void gl_controller_set_limit(gl_controller *c, double limit)
{
    c->limit = (gl_real)limit;
}

void gl_controller_set_anti_windup(gl_controller *c, bool on)
{
    c->anti_windup = on ? 1 : 0;
}

void gl_controller_reset(gl_controller *c)
{
    path_reset(&c->i);
    path_reset(&c->d);
    memset(&c->terms, 0, sizeof c->terms);
}

void gl_controller_in_force(const gl_controller *c, gl_sections *integral,
                            gl_sections *derivative)
{
    if (integral) {
        cas_in_force(CC(&c->i.f), c->i.has_filter ? c->i.f.n : 0, integral);
    }
    if (derivative) {
        cas_in_force(CC(&c->d.f), c->d.has_filter ? c->d.f.n : 0, derivative);
    }
}

/* ------------------------------------------------------------------------------------------
 * The chain (shaping::FilterChain with uploaded sections)
 * ---------------------------------------------------------------------------------------- */

void gl_chain_init(gl_chain *ch)
{
    memset(ch, 0, sizeof *ch);
}

uint8_t gl_chain_set(gl_chain *ch, const gl_rows *rows, gl_dsp_error *err)
{
    uint8_t st = gl_sections_check(rows, GL_CASCADE_CHAIN, err);
    if (st != GL_DSP_OK) {
        return st;
    }
    unsigned n = rows->n;
    cas_load(ch->c, ch->s, n, rows);
    ch->n = (uint8_t)n;
    if (n > 0 && !cas_steady_input((const gl_real(*)[5])ch->c, ch->s, n, ch->last_input, NULL)) {
        cas_reset(ch->s, n);
    }
    return GL_DSP_OK;
}

gl_real gl_chain_process(gl_chain *ch, gl_real x)
{
    ch->last_input = x;
    if (ch->n == 0) {
        return x;
    }
    return cas_process((const gl_real(*)[5])ch->c, ch->s, ch->n, x);
}

void gl_chain_reset(gl_chain *ch)
{
    ch->last_input = 0;
    cas_reset(ch->s, ch->n);
}

void gl_chain_in_force(const gl_chain *ch, gl_sections *out)
{
    cas_in_force((const gl_real(*)[5])ch->c, ch->n, out);
}
