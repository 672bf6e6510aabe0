/*
 * gl_fmt.c — text for NACK reasons without stdio: a bounded string builder and a number
 * formatter that prints integers without decimals and ordinary values readably (the host
 * shows these reasons to a person, e.g. "invalid traverse.kp = 12: allowed …").
 */
#include "gl_wire.h"

#include "gl_build.h"
#include "gl_math.h"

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

/* 10^k for 0 <= k <= 22, exactly: every such power is a double and so is each product on the
 * way (a loop of multiplications instead of a 184-byte table; reasons are not hot). */
GL_NOINLINE static double pow10i(int k)
{
    double p = 1.0;
    while (k-- > 0) {
        p *= 10.0;
    }
    return p;
}

/* 10^k as an integer (k <= 19). */
GL_NOINLINE static uint64_t top(int k)
{
    return (uint64_t)pow10i(k);
}

/* Digits of v, most significant first, into out (at least 20 bytes); returns the count. By
 * subtracting powers of ten: a 32-bit MCU then needs no 64-bit division routine. */
static size_t u64_digits(uint64_t v, char *out)
{
    size_t n = 0;
    int k;
    for (k = 19; k > 0 && v < top(k); k--) {
    }
    for (; k >= 0; k--) {
        char d = '0';
        uint64_t t = top(k);
        while (v >= t) {
            v -= t;
            d++;
        }
        out[n++] = d;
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
    return k >= 0 ? a * pow10i(k) : a / pow10i(-k);
}

/* Decimal exponent of a > 0 (finite): the e with 10^e <= a < 10^(e+1), to within one (which
 * scaled_digits corrects), from the binary exponent: floor(e2 log10 2) ~ e2 78913 / 2^18. */
static int decimal_exponent(double a)
{
    uint64_t bits;
    int e2, t;
    memcpy(&bits, &a, sizeof bits);
    e2 = (int)((bits >> 52) & 0x7FFu) - 1023;
    if (e2 == -1023) { /* subnormal: the leading bit lies lower */
        uint64_t m = bits & 0xFFFFFFFFFFFFFull;
        while (m < (1ull << 52)) {
            m <<= 1;
            e2--;
        }
        e2++;
    }
    t = e2 * 78913;
    return t >= 0 ? t >> 18 : -((-t + 262143) >> 18);
}

/* The digits of a > 0 (not integral below 1e16) with sig significant digits: m in
 * [10^(sig-1), 10^sig) and the decimal exponent *e of its first digit. */
static uint64_t scaled_digits(double a, int sig, int *e)
{
    uint64_t m = (uint64_t)gli_floor(scale10(a, sig - 1 - *e) + 0.5);
    if (m >= top(sig)) { /* exponent estimate one too low, or rounding carried a digit */
        *e += 1;
        m = (uint64_t)gli_floor(scale10(a, sig - 1 - *e) + 0.5);
        if (m >= top(sig)) {
            m = top(sig - 1); /* 9.99…95 rounded up to 10.00…0: one digit less, all zeros */
        }
    } else if (m < top(sig - 1)) { /* the estimate was one too high */
        *e -= 1;
        m = (uint64_t)gli_floor(scale10(a, sig - 1 - *e) + 0.5);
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
    if (gli_isnan(v)) {
        gl_sb_str(&sb, "NaN");
        return sb.len;
    }
    if (signbit(v)) {
        sb_char(&sb, '-');
    }
    a = fabs(v);
    if (!gli_finite(a)) {
        gl_sb_str(&sb, "inf");
        return sb.len;
    }
    if (a < 1e16 && gli_floor(a) == a) {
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

static void sb_vfmt(gl_sb *sb, const char *fmt, va_list ap)
{
    for (; *fmt != '\0'; fmt++) {
        if (*fmt != '%' || fmt[1] == '\0') {
            sb_char(sb, *fmt);
            continue;
        }
        switch (*++fmt) {
        case 's':
            gl_sb_str(sb, va_arg(ap, const char *));
            break;
        case 'n':
            gl_sb_num(sb, va_arg(ap, double));
            break;
        case 'u':
            gl_sb_uint(sb, va_arg(ap, unsigned));
            break;
        case 'x':
            gl_sb_hex4(sb, (uint16_t)va_arg(ap, unsigned));
            break;
        case 'p':
            gl_sb_param_name(sb, (uint16_t)va_arg(ap, unsigned));
            break;
        case 'g':
            gl_sb_signal_name(sb, (uint8_t)va_arg(ap, unsigned));
            break;
        default:
            sb_char(sb, *fmt);
            break;
        }
    }
}

void gl_sb_fmt(gl_sb *sb, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    sb_vfmt(sb, fmt, ap);
    va_end(ap);
}

int gl_refusef(gl_refusal *why, uint8_t code, const char *fmt, ...)
{
    va_list ap;
    gl_sb sb;
    gl_sb_init(&sb, why->reason, sizeof why->reason);
    va_start(ap, fmt);
    sb_vfmt(&sb, fmt, ap);
    va_end(ap);
    why->code = code;
    return code;
}

void gl_refuse(gl_refusal *why, uint8_t code, const char *reason)
{
    size_t n = 0;
    while (n <= GL_MAX_REASON && reason[n] != '\0') { /* no further than needed */
        n++;
    }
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
