/*
 * gl_math.c — what the kit's halves share: floor and round (gl_math.h) from the bits of an
 * IEEE-754 binary64, no libm; the reader of packed name strings (gl_build.h).
 */
#include "gl_build.h"
#include "gl_math.h"

#include <stdint.h>
#include <string.h>

const char *gli_nth(const char *packed, unsigned i)
{
    while (i-- > 0) {
        while (*packed++ != '\0') {
        }
    }
    return packed;
}

double gli_floor(double x)
{
    uint64_t bits, frac;
    int e;
    memcpy(&bits, &x, sizeof bits);
    e = (int)((bits >> 52) & 0x7FFu) - 1023;
    if (e >= 52) {
        return x; /* integral, infinite or NaN */
    }
    if (e < 0) { /* |x| < 1: +-0 stay, (0, 1) gives +0, (-1, 0) gives -1 */
        if ((bits << 1) == 0) {
            return x;
        }
        return (bits >> 63) ? -1.0 : 0.0;
    }
    frac = (((uint64_t)1) << (52 - e)) - 1u;
    if ((bits & frac) == 0) {
        return x;
    }
    if (bits >> 63) {
        bits += frac + 1u; /* towards -inf: one more in magnitude (may carry into the exponent) */
    }
    bits &= ~frac;
    memcpy(&x, &bits, sizeof x);
    return x;
}

/* x - floor(x) is exact (below 2^52 a double has a fraction; above, floor(x) == x), so the
 * comparison with 0.5 decides as round() does; the sign handles halves away from zero. */
double gli_round(double x)
{
    double a = x < 0.0 ? -x : x;
    double t = gli_floor(a);
    if (a - t >= 0.5) {
        t += 1.0;
    }
    return x < 0.0 ? -t : t;
}
