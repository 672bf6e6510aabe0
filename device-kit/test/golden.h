/*
 * golden.h — reader of the golden vectors (test/golden/vectors.txt, format in
 * test/golden/FORMAT.md) for the kit's tests. Host-only test code: uses stdio, no heap.
 *
 * Usage:
 *   golden_file g;
 *   if (!golden_open_default(&g)) { fail loudly: the file is missing }
 *   golden_rec r;
 *   while (golden_next(&g, &r)) {
 *       if (golden_is(&r, "sweep")) { double v; golden_f64(&r, "start_hz", &v); ... }
 *   }
 *   golden_close(&g);
 *
 * A record is valid until the next golden_next (its strings point into the line buffer).
 * Every accessor returns 1 on success and 0 if the key is missing or malformed (and then
 * records the problem: golden_error(&r) names it), so a test can count failures.
 */
#ifndef GL_GOLDEN_H
#define GL_GOLDEN_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define GOLDEN_MAX_LINE (256 * 1024)
#define GOLDEN_MAX_KEYS 32

typedef struct golden_kv {
    const char *key;
    const char *val;
} golden_kv;

typedef struct golden_rec {
    const char *kind;
    int nkeys;
    golden_kv kv[GOLDEN_MAX_KEYS];
    long line;           /* line number in the file, from 1 */
    char error[160];     /* the last accessor failure, "" if none */
} golden_rec;

typedef struct golden_file {
    FILE *fp;
    long line;
    char path[512];
    char *buf;           /* GOLDEN_MAX_LINE bytes (static storage inside golden.c) */
} golden_file;

/** Opens `path`. Returns 1, or 0 (and prints why on stderr). */
int golden_open(golden_file *g, const char *path);

/**
 * Opens the vectors from, in order: $GOLDEN_VECTORS, GL_GOLDEN_PATH (a -D of the build),
 * test/golden/vectors.txt, device-kit/test/golden/vectors.txt, ../test/golden/vectors.txt,
 * and the path relative to this source file (__FILE__). Returns 1, or 0 after printing every
 * path tried on stderr.
 */
int golden_open_default(golden_file *g);

/** The next record (comments and empty lines skipped). Returns 1, or 0 at the end. */
int golden_next(golden_file *g, golden_rec *r);

void golden_close(golden_file *g);

/** Whether the record is of this kind. */
int golden_is(const golden_rec *r, const char *kind);

/** The raw text of a key's value, or NULL. */
const char *golden_get(const golden_rec *r, const char *key);

/** `f:<16 hex>`: the f64 with these bits. */
int golden_f64(golden_rec *r, const char *key, double *out);
/** A decimal integer (may be negative). */
int golden_int(golden_rec *r, const char *key, int64_t *out);
/** A bare word: copied into out (cap bytes with the terminator). */
int golden_word(golden_rec *r, const char *key, char *out, size_t cap);
/** `h:<hex>`: bytes into out (at most cap); *n gets the count. */
int golden_hex(golden_rec *r, const char *key, uint8_t *out, size_t cap, size_t *n);
/** `l:f:…,f:…` (or `l:` empty): f64 values into out (at most cap); *n gets the count. */
int golden_list(golden_rec *r, const char *key, double *out, size_t cap, size_t *n);
/** `N,N,…` (or empty): integers into out (at most cap); *n gets the count. */
int golden_ints(golden_rec *r, const char *key, int64_t *out, size_t cap, size_t *n);

/** The last accessor failure of the record ("" if none). */
const char *golden_error(const golden_rec *r);

/** The bits of a double as 16 hex digits (for messages): buf needs 17 bytes. */
const char *golden_bits(double v, char buf[17]);

#endif /* GL_GOLDEN_H */
