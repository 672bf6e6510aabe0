/*
 * golden.c — reader of the golden vectors (test/golden/vectors.txt, test/golden/FORMAT.md):
 * one record per line, a kind word then `key=value` tokens. Host-only test code (stdio, no
 * heap: one static line buffer).
 */
#include "golden.h"

#include <stdlib.h>
#include <string.h>

static char golden_line[GOLDEN_MAX_LINE];

int golden_open(golden_file *g, const char *path)
{
    memset(g, 0, sizeof *g);
    g->fp = fopen(path, "r");
    if (!g->fp) {
        return 0;
    }
    strncpy(g->path, path, sizeof g->path - 1);
    g->buf = golden_line;
    return 1;
}

int golden_open_default(golden_file *g)
{
    const char *tried[8];
    int n = 0;
    const char *env = getenv("GOLDEN_VECTORS");
    static char here[600];
    if (env && *env) {
        tried[n++] = env;
    }
#ifdef GL_GOLDEN_PATH
    tried[n++] = GL_GOLDEN_PATH;
#endif
    tried[n++] = "test/golden/vectors.txt";
    tried[n++] = "device-kit/test/golden/vectors.txt";
    tried[n++] = "../test/golden/vectors.txt";
    {
        /* beside this source file: <dir of __FILE__>/golden/vectors.txt */
        const char *f = __FILE__;
        const char *slash = strrchr(f, '/');
        size_t d = slash ? (size_t)(slash - f + 1) : 0;
        if (d + 20 < sizeof here) {
            memcpy(here, f, d);
            strcpy(here + d, "golden/vectors.txt");
            tried[n++] = here;
        }
    }
    for (int i = 0; i < n; i++) {
        if (golden_open(g, tried[i])) {
            return 1;
        }
    }
    fprintf(stderr, "golden vectors not found; tried:\n");
    for (int i = 0; i < n; i++) {
        fprintf(stderr, "  %s\n", tried[i]);
    }
    return 0;
}

void golden_close(golden_file *g)
{
    if (g->fp) {
        fclose(g->fp);
    }
    g->fp = NULL;
}

int golden_next(golden_file *g, golden_rec *r)
{
    if (!g->fp) {
        return 0;
    }
    while (fgets(g->buf, GOLDEN_MAX_LINE, g->fp)) {
        g->line++;
        size_t len = strlen(g->buf);
        if (len == GOLDEN_MAX_LINE - 1 && g->buf[len - 1] != '\n') {
            fprintf(stderr, "%s:%ld: line longer than %d bytes\n", g->path, g->line,
                    GOLDEN_MAX_LINE);
            return 0;
        }
        while (len && (g->buf[len - 1] == '\n' || g->buf[len - 1] == '\r')) {
            g->buf[--len] = 0;
        }
        char *p = g->buf;
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (*p == 0 || *p == '#') {
            continue;
        }
        memset(r, 0, sizeof *r);
        r->line = g->line;
        r->kind = p;
        while (*p && *p != ' ') {
            p++;
        }
        while (*p == ' ') {
            *p++ = 0;
        }
        while (*p) {
            char *tok = p;
            while (*p && *p != ' ') {
                p++;
            }
            while (*p == ' ') {
                *p++ = 0;
            }
            char *eq = strchr(tok, '=');
            if (!eq || r->nkeys >= GOLDEN_MAX_KEYS) {
                snprintf(r->error, sizeof r->error, "bad token '%.60s'", tok);
                continue;
            }
            *eq = 0;
            r->kv[r->nkeys].key = tok;
            r->kv[r->nkeys].val = eq + 1;
            r->nkeys++;
        }
        return 1;
    }
    return 0;
}

int golden_is(const golden_rec *r, const char *kind)
{
    return strcmp(r->kind, kind) == 0;
}

const char *golden_get(const golden_rec *r, const char *key)
{
    for (int i = 0; i < r->nkeys; i++) {
        if (strcmp(r->kv[i].key, key) == 0) {
            return r->kv[i].val;
        }
    }
    return NULL;
}

static int fail(golden_rec *r, const char *key, const char *what)
{
    snprintf(r->error, sizeof r->error, "line %ld (%s): key %s: %s", r->line, r->kind, key,
             what);
    return 0;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* Parses "f:<16 hex>" at s; returns the end pointer or NULL. */
static const char *parse_f64(const char *s, double *out)
{
    if (s[0] != 'f' || s[1] != ':') {
        return NULL;
    }
    s += 2;
    uint64_t bits = 0;
    for (int i = 0; i < 16; i++) {
        int h = hexval(s[i]);
        if (h < 0) {
            return NULL;
        }
        bits = (bits << 4) | (uint64_t)h;
    }
    memcpy(out, &bits, sizeof bits);
    return s + 16;
}

int golden_f64(golden_rec *r, const char *key, double *out)
{
    const char *v = golden_get(r, key);
    if (!v) {
        return fail(r, key, "missing");
    }
    const char *e = parse_f64(v, out);
    if (!e || *e) {
        return fail(r, key, "not f:<16 hex>");
    }
    return 1;
}

int golden_int(golden_rec *r, const char *key, int64_t *out)
{
    const char *v = golden_get(r, key);
    if (!v) {
        return fail(r, key, "missing");
    }
    char *end = NULL;
    long long x = strtoll(v, &end, 10);
    if (end == v || *end) {
        return fail(r, key, "not an integer");
    }
    *out = (int64_t)x;
    return 1;
}

int golden_word(golden_rec *r, const char *key, char *out, size_t cap)
{
    const char *v = golden_get(r, key);
    if (!v) {
        return fail(r, key, "missing");
    }
    if (strlen(v) + 1 > cap) {
        return fail(r, key, "word too long");
    }
    strcpy(out, v);
    return 1;
}

int golden_hex(golden_rec *r, const char *key, uint8_t *out, size_t cap, size_t *n)
{
    const char *v = golden_get(r, key);
    if (!v) {
        return fail(r, key, "missing");
    }
    if (v[0] != 'h' || v[1] != ':') {
        return fail(r, key, "not h:<hex>");
    }
    v += 2;
    size_t len = strlen(v);
    if (len % 2) {
        return fail(r, key, "odd number of hex digits");
    }
    if (len / 2 > cap) {
        return fail(r, key, "more bytes than the buffer holds");
    }
    for (size_t i = 0; i < len / 2; i++) {
        int hi = hexval(v[2 * i]), lo = hexval(v[2 * i + 1]);
        if (hi < 0 || lo < 0) {
            return fail(r, key, "bad hex digit");
        }
        out[i] = (uint8_t)(hi * 16 + lo);
    }
    *n = len / 2;
    return 1;
}

int golden_list(golden_rec *r, const char *key, double *out, size_t cap, size_t *n)
{
    const char *v = golden_get(r, key);
    if (!v) {
        return fail(r, key, "missing");
    }
    if (v[0] != 'l' || v[1] != ':') {
        return fail(r, key, "not l:…");
    }
    v += 2;
    size_t k = 0;
    while (*v) {
        if (k >= cap) {
            return fail(r, key, "more values than the buffer holds");
        }
        const char *e = parse_f64(v, &out[k]);
        if (!e) {
            return fail(r, key, "bad list element");
        }
        k++;
        v = e;
        if (*v == ',') {
            v++;
            if (!*v) {
                return fail(r, key, "trailing comma");
            }
        } else if (*v) {
            return fail(r, key, "bad list separator");
        }
    }
    *n = k;
    return 1;
}

int golden_ints(golden_rec *r, const char *key, int64_t *out, size_t cap, size_t *n)
{
    const char *v = golden_get(r, key);
    if (!v) {
        return fail(r, key, "missing");
    }
    size_t k = 0;
    while (*v) {
        if (k >= cap) {
            return fail(r, key, "more values than the buffer holds");
        }
        char *end = NULL;
        long long x = strtoll(v, &end, 10);
        if (end == v) {
            return fail(r, key, "bad integer");
        }
        out[k++] = (int64_t)x;
        v = end;
        if (*v == ',') {
            v++;
        } else if (*v) {
            return fail(r, key, "bad separator");
        }
    }
    *n = k;
    return 1;
}

const char *golden_error(const golden_rec *r)
{
    return r->error;
}

const char *golden_bits(double v, char buf[17])
{
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    for (int i = 15; i >= 0; i--) {
        buf[i] = "0123456789abcdef"[b & 15];
        b >>= 4;
    }
    buf[16] = 0;
    return buf;
}
