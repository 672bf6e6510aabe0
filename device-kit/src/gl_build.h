/*
 * gl_build.h — what the kit's sources share for their size (internal): GL_NOINLINE keeps a
 * small helper with many call sites out of line (gcc -Os otherwise copies it into every
 * caller, soft-double calls included, which cost a float unit's flash far more than the
 * call); gli_nth reads names packed in one string.
 */
#ifndef GL_BUILD_H
#define GL_BUILD_H

#if defined(__GNUC__)
#define GL_NOINLINE __attribute__((noinline))
#else
#define GL_NOINLINE
#endif

/* The i-th of the strings packed one after the other in `packed` ("a\0b\0c"): name tables
 * without a table of pointers (src/gl_math.c). */
const char *gli_nth(const char *packed, unsigned i);

#endif /* GL_BUILD_H */
