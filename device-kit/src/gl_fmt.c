/*
 * gl_fmt.c — text for NACK reasons without stdio: a bounded string builder and a number
 * formatter that prints integers without decimals and ordinary values readably (the host
 * shows these reasons to a person, e.g. "invalid traverse.kp = 12: allowed …").
 */
#include "gl_wire.h"

#include <math.h>
#include <string.h>

void gl_sb_init(gl_sb *sb, char *buf, size_t cap)
{
    sb->buf = buf;
    sb->cap = cap;
    sb->len = 0;
    if (cap > 0) {
        buf[0] = '\0';
    }
}

static void sb_char(gl_sb *sb, char c)
{
    if (sb->len + 1 < sb->cap) {
        sb->buf[sb->len++] = c;
        sb->buf[sb->len] = '\0';
    }
}

void gl_sb_str(gl_sb *sb, const char *s)
{
    while (*s != '\0') {
        sb_char(sb, *s++);
    }
}

/* Digits of v, most significant first, into out (at least 20 bytes); returns the count. */
static size_t u64_digits(uint64_t v, char *out)
{
    char tmp[20];
    size_t n = 0;
    size_t i;
    do {
        tmp[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0u);
    for (i = 0; i < n; i++) {
        out[i] = tmp[n - 1 - i];
    }
    return n;
}

void gl_sb_uint(gl_sb *sb, uint32_t v)
{
    char d[20];
    size_t n = u64_digits(v, d);
    size_t i;
    for (i = 0; i < n; i++) {
        sb_char(sb, d[i]);
    }
}

void gl_sb_int(gl_sb *sb, int32_t v)
{
    if (v < 0) {
        sb_char(sb, '-');
        /* Through int64 so that INT32_MIN negates safely. */
        gl_sb_uint(sb, (uint32_t)(-(int64_t)v));
    } else {
        gl_sb_uint(sb, (uint32_t)v);
    }
}

void gl_sb_hex4(gl_sb *sb, uint16_t v)
{
    static const char hex[] = "0123456789abcdef";
    int shift;
    gl_sb_str(sb, "0x");
    for (shift = 12; shift >= 0; shift -= 4) {
        sb_char(sb, hex[(v >> shift) & 0xFu]);
    }
}

void gl_sb_num(gl_sb *sb, double v)
{
    char tmp[40];
    gl_fmt_double(tmp, sizeof tmp, v);
    gl_sb_str(sb, tmp);
}

/* Exact powers of ten: every 10^k with k <= 22 is exactly representable in a double. */
static const double POW10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                 1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* a * 10^k for any k, with one rounding per factor of at most 10^22. */
static double scale10(double a, int k)
{
    while (k > 22) {
        a *= 1e22;
        k -= 22;
    }
    while (k < -22) {
        a /= 1e22;
        k += 22;
    }
    return k >= 0 ? a * POW10[k] : a / POW10[-k];
}

/* Decimal exponent of a > 0: the e with 10^e <= a < 10^(e+1) (to within rounding). */
static int decimal_exponent(double a)
{
    int e = 0;
    while (a >= 10.0 && e < 400) {
        /* Big steps first keep the loop short for large magnitudes. */
        if (a >= 1e16) {
            a /= 1e16;
            e += 16;
        } else {
            a /= 10.0;
            e += 1;
        }
    }
    while (a < 1.0 && e > -400) {
        if (a < 1e-16) {
            a *= 1e16;
            e -= 16;
        } else {
            a *= 10.0;
            e -= 1;
        }
    }
    return e;
}

/* The digits of a > 0 (not integral below 1e16) with sig significant digits: m in
 * [10^(sig-1), 10^sig) and the decimal exponent *e of its first digit. */
static uint64_t scaled_digits(double a, int sig, int *e)
{
    static const uint64_t TOP[18] = {1ull, 10ull, 100ull, 1000ull, 10000ull, 100000ull,
                                     1000000ull, 10000000ull, 100000000ull, 1000000000ull,
                                     10000000000ull, 100000000000ull, 1000000000000ull,
                                     10000000000000ull, 100000000000000ull,
                                     1000000000000000ull, 10000000000000000ull,
                                     100000000000000000ull};
    uint64_t m = (uint64_t)floor(scale10(a, sig - 1 - *e) + 0.5);
    if (m >= TOP[sig]) { /* exponent estimate one too low, or rounding carried a digit */
        *e += 1;
        m = (uint64_t)floor(scale10(a, sig - 1 - *e) + 0.5);
        if (m >= TOP[sig]) {
            m /= 10u; /* 9.99…95 rounded up to 10.00…0: the dropped digit is a zero */
        }
    } else if (m < TOP[sig - 1]) { /* the estimate was one too high */
        *e -= 1;
        m = (uint64_t)floor(scale10(a, sig - 1 - *e) + 0.5);
    }
    return m;
}

size_t gl_fmt_double(char *out, size_t cap, double v)
{
    gl_sb sb;
    char digits[20];
    size_t nd;
    int e;
    int sig;
    uint64_t m;
    double a;

    gl_sb_init(&sb, out, cap);
    if (isnan(v)) {
        gl_sb_str(&sb, "NaN");
        return sb.len;
    }
    if (signbit(v)) {
        sb_char(&sb, '-');
    }
    a = fabs(v);
    if (isinf(a)) {
        gl_sb_str(&sb, "inf");
        return sb.len;
    }
    if (a < 1e16 && floor(a) == a) {
        /* Integral: exact, no decimals (0 and -0 included). */
        nd = u64_digits((uint64_t)a, digits);
        for (m = 0; m < nd; m++) {
            sb_char(&sb, digits[m]);
        }
        return sb.len;
    }
    /* The fewest of 15, 16 or 17 significant digits that read back as the same double. With
     * 15 digits at most one decimal falls in a double's rounding interval, so a value the
     * user typed with up to 15 digits prints as typed; 17 always identify the double. */
    e = decimal_exponent(a);
    for (sig = 15;; sig++) {
        int k;
        double back;
        m = scaled_digits(a, sig, &e);
        k = e - (sig - 1);
        back = scale10((double)m, k);
        if (sig == 17 || back == a) {
            break;
        }
    }
    nd = u64_digits(m, digits);
    while (nd > 1 && digits[nd - 1] == '0') {
        nd--;
    }
    if (e >= -5 && e < 16) {
        /* Fixed notation: integer part, then the fraction. */
        int point = e + 1; /* digits before the point; <= 0 means leading zeros */
        int i;
        if (point <= 0) {
            sb_char(&sb, '0');
            sb_char(&sb, '.');
            for (i = point; i < 0; i++) {
                sb_char(&sb, '0');
            }
            for (i = 0; i < (int)nd; i++) {
                sb_char(&sb, digits[i]);
            }
        } else {
            for (i = 0; i < point; i++) {
                sb_char(&sb, i < (int)nd ? digits[i] : '0');
            }
            if ((int)nd > point) {
                sb_char(&sb, '.');
                for (i = point; i < (int)nd; i++) {
                    sb_char(&sb, digits[i]);
                }
            }
        }
    } else {
        size_t i;
        sb_char(&sb, digits[0]);
        if (nd > 1) {
            sb_char(&sb, '.');
            for (i = 1; i < nd; i++) {
                sb_char(&sb, digits[i]);
            }
        }
        sb_char(&sb, 'e');
        gl_sb_int(&sb, e);
    }
    return sb.len;
}

void gl_refuse(gl_refusal *why, uint8_t code, const char *reason)
{
    size_t n = strlen(reason);
    if (n > GL_MAX_REASON) {
        n = GL_MAX_REASON;
        /* Do not cut a UTF-8 character: back up over continuation bytes. */
        while (n > 0 && ((unsigned char)reason[n] & 0xC0u) == 0x80u) {
            n--;
        }
    }
    why->code = code;
    memcpy(why->reason, reason, n);
    why->reason[n] = '\0';
}
