/*
 * gl_frame.c — the frame layer of docs/protocol.md §2: CRC-32/ISO-HDLC (a 16-entry table in
 * flash), COBS, the frame encoder and the streaming decoder that resynchronizes at
 * every 0x00 and keeps the host's counters (CRC, framing and version errors, lost frames).
 */
#include "gl_wire.h"

#include "gl_build.h"

#include <string.h>

/* Reflected CRC-32 (polynomial 0xEDB88320), half a byte at a time: 64 bytes of flash
 * instead of a 1 KiB byte table, for about 5 more cycles per byte on a Cortex-M4 (~6 us per ms
 * at the line's full 2 x 92 bytes per ms). */
static const uint32_t CRC_NIBBLE[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};

uint32_t gl_crc32_update(uint32_t state, const uint8_t *data, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        state ^= data[i];
        state = CRC_NIBBLE[state & 0xFu] ^ (state >> 4);
        state = CRC_NIBBLE[state & 0xFu] ^ (state >> 4);
    }
    return state;
}

uint32_t gl_crc32(const uint8_t *data, size_t n)
{
    return gl_crc32_update(0xFFFFFFFFu, data, n) ^ 0xFFFFFFFFu;
}

/* ---- COBS ------------------------------------------------------------------------------ */

/* Streaming COBS encoder: lets the frame encoder stuff header, payload and CRC straight into
 * the output without assembling the body in a second buffer. */
typedef struct cobs_enc {
    uint8_t *dst;
    size_t code_at;
    size_t out;
    uint8_t code;
} cobs_enc;

static void cobs_begin(cobs_enc *c, uint8_t *dst)
{
    c->dst = dst;
    c->code_at = 0;
    c->out = 1;
    c->code = 1;
}

static void cobs_put(cobs_enc *c, uint8_t b)
{
    if (b == 0) {
        c->dst[c->code_at] = c->code;
        c->code_at = c->out++;
        c->code = 1;
        return;
    }
    c->dst[c->out++] = b;
    c->code++;
    if (c->code == 0xFF) { /* a full block of 254 non-zero bytes */
        c->dst[c->code_at] = c->code;
        c->code_at = c->out++;
        c->code = 1;
    }
}

GL_NOINLINE static size_t cobs_end(cobs_enc *c)
{
    c->dst[c->code_at] = c->code;
    return c->out;
}

size_t gl_cobs_encode(const uint8_t *src, size_t n, uint8_t *dst)
{
    cobs_enc c;
    size_t i;
    cobs_begin(&c, dst);
    for (i = 0; i < n; i++) {
        cobs_put(&c, src[i]);
    }
    return cobs_end(&c);
}

int gl_cobs_decode(uint8_t *buf, size_t n, size_t *out_len)
{
    size_t r = 0;
    size_t w = 0;
    while (r < n) {
        size_t code = buf[r];
        size_t end;
        if (code == 0) {
            return -1;
        }
        r++;
        end = r + code - 1;
        if (end > n) {
            return -1;
        }
        /* The write position never passes the read position: a forward copy is safe (and
         * needs no memmove). */
        while (r < end) {
            buf[w++] = buf[r++];
        }
        if (code != 0xFF && r < n) {
            buf[w++] = 0;
        }
    }
    *out_len = w;
    return 0;
}

/* ---- frames ---------------------------------------------------------------------------- */

size_t gl_frame_encode(uint8_t version, uint8_t type, uint16_t seq, const uint8_t *payload,
                       size_t n, uint8_t *out, size_t cap)
{
    uint8_t head[GL_HEADER_LEN];
    uint8_t tail[GL_CRC_LEN];
    uint32_t crc;
    cobs_enc c;
    size_t i;
    size_t m;

    if (n > GL_MAX_PAYLOAD || cap < GL_COBS_MAX(n + GL_HEADER_LEN + GL_CRC_LEN) + 1) {
        return 0;
    }
    head[0] = version;
    head[1] = type;
    head[2] = (uint8_t)(seq & 0xFFu);
    head[3] = (uint8_t)(seq >> 8);
    crc = gl_crc32_update(0xFFFFFFFFu, head, sizeof head);
    crc = gl_crc32_update(crc, payload, n) ^ 0xFFFFFFFFu;
    for (i = 0; i < GL_CRC_LEN; i++) {
        tail[i] = (uint8_t)(crc >> (8 * i));
    }
    cobs_begin(&c, out);
    for (i = 0; i < sizeof head; i++) {
        cobs_put(&c, head[i]);
    }
    for (i = 0; i < n; i++) {
        cobs_put(&c, payload[i]);
    }
    for (i = 0; i < sizeof tail; i++) {
        cobs_put(&c, tail[i]);
    }
    m = cobs_end(&c);
    out[m] = 0;
    return m + 1;
}

void gl_decoder_init(gl_decoder *d, uint8_t *buf, size_t cap)
{
    memset(d, 0, sizeof *d);
    d->buf = buf;
    d->cap = (uint16_t)(cap > 65535u ? 65535u : cap);
}

/* A delimiter ended a block of d->len bytes: is it a frame? */
static int end_of_block(gl_decoder *d, gl_frame *out)
{
    size_t len = d->len;
    size_t n;
    uint32_t crc;
    uint16_t seq;

    d->len = 0;
    if (d->overflow) {
        d->overflow = 0;
        d->stats.framing_errors++;
        return 0;
    }
    if (len == 0) {
        return 0; /* idle fill */
    }
    if (gl_cobs_decode(d->buf, len, &n) != 0 || n < GL_HEADER_LEN + GL_CRC_LEN ||
        n > GL_MAX_BODY) {
        d->stats.framing_errors++;
        return 0;
    }
    crc = gl_get_u32(d->buf + n - GL_CRC_LEN);
    if (gl_crc32(d->buf, n - GL_CRC_LEN) != crc) {
        d->stats.crc_errors++;
        return 0;
    }
    if (d->buf[0] < GL_MIN_PROTOCOL_VERSION || d->buf[0] > GL_PROTOCOL_VERSION) {
        d->stats.version_errors++;
        return 0;
    }
    seq = gl_get_u16(d->buf + 2);
    if (d->have_seq) {
        uint16_t gap = (uint16_t)(seq - d->last_seq - 1u);
        if (gap < 0x8000u) {
            d->stats.lost_frames += gap;
        } else {
            d->stats.seq_resets++;
        }
    }
    d->have_seq = 1;
    d->last_seq = seq;
    d->stats.frames++;
    out->version = d->buf[0];
    out->type = d->buf[1];
    out->seq = seq;
    out->payload = d->buf + GL_HEADER_LEN;
    out->len = n - GL_HEADER_LEN - GL_CRC_LEN;
    return 1;
}

int gl_decoder_push(gl_decoder *d, uint8_t byte, gl_frame *out)
{
    d->stats.bytes++;
    if (byte == 0) {
        return end_of_block(d, out);
    }
    if (d->overflow) {
        return 0; /* swallow the rest of an over-long block up to its delimiter */
    }
    if (d->len >= d->cap) {
        d->overflow = 1;
        return 0;
    }
    d->buf[d->len++] = byte;
    return 0;
}
