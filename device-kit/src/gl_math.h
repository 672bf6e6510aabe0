/*
 * gl_math.h — floor, ceil and round (half away from zero) exactly as C99's, and isfinite and
 * isnan, shared by the kit's files (src/gl_math.c): from the bits, so that no libm function
 * is linked at all (~0.4 KB on a Cortex-M) and no soft-double comparison is needed. Internal.
 */
#ifndef GL_MATH_H
#define GL_MATH_H

#include <stdint.h>
#include <string.h>

double gli_floor(double x);
double gli_round(double x);

/* isfinite and isnan from the bits: no soft-double comparison on a float unit. */
static inline uint32_t gli_exp_bits(double x)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    return (uint32_t)(bits >> 52) & 0x7FFu;
}

static inline int gli_finite(double x)
{
    return gli_exp_bits(x) != 0x7FFu;
}

static inline int gli_isnan(double x)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    return (bits << 1) > (0x7FF0000000000000ull << 1);
}

static inline double gli_ceil(double x)
{
    return -gli_floor(-x);
}

#endif /* GL_MATH_H */
