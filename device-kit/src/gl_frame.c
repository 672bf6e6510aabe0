/*
 * gl_frame.c — the frame layer of docs/protocol.md §2: CRC-32/ISO-HDLC (table-driven, the
 * table in flash), COBS, the frame encoder and the streaming decoder that resynchronizes at
 * every 0x00 and keeps the host's counters (CRC, framing and version errors, lost frames).
 */
#include "gl_wire.h"

#include <string.h>

/* Reflected CRC-32 (polynomial 0xEDB88320), one entry per byte value. A const table (1 KiB
 * of flash) rather than a bitwise loop: the frame CRC runs for every byte at 1 kHz. */
static const uint32_t CRC_TABLE[256] = {
    0x00000000u, 0x77073096u, 0xEE0E612Cu, 0x990951BAu, 0x076DC419u, 0x706AF48Fu, 0xE963A535u,
    0x9E6495A3u, 0x0EDB8832u, 0x79DCB8A4u, 0xE0D5E91Eu, 0x97D2D988u, 0x09B64C2Bu, 0x7EB17CBDu,
    0xE7B82D07u, 0x90BF1D91u, 0x1DB71064u, 0x6AB020F2u, 0xF3B97148u, 0x84BE41DEu, 0x1ADAD47Du,
    0x6DDDE4EBu, 0xF4D4B551u, 0x83D385C7u, 0x136C9856u, 0x646BA8C0u, 0xFD62F97Au, 0x8A65C9ECu,
    0x14015C4Fu, 0x63066CD9u, 0xFA0F3D63u, 0x8D080DF5u, 0x3B6E20C8u, 0x4C69105Eu, 0xD56041E4u,
    0xA2677172u, 0x3C03E4D1u, 0x4B04D447u, 0xD20D85FDu, 0xA50AB56Bu, 0x35B5A8FAu, 0x42B2986Cu,
    0xDBBBC9D6u, 0xACBCF940u, 0x32D86CE3u, 0x45DF5C75u, 0xDCD60DCFu, 0xABD13D59u, 0x26D930ACu,
    0x51DE003Au, 0xC8D75180u, 0xBFD06116u, 0x21B4F4B5u, 0x56B3C423u, 0xCFBA9599u, 0xB8BDA50Fu,
    0x2802B89Eu, 0x5F058808u, 0xC60CD9B2u, 0xB10BE924u, 0x2F6F7C87u, 0x58684C11u, 0xC1611DABu,
    0xB6662D3Du, 0x76DC4190u, 0x01DB7106u, 0x98D220BCu, 0xEFD5102Au, 0x71B18589u, 0x06B6B51Fu,
    0x9FBFE4A5u, 0xE8B8D433u, 0x7807C9A2u, 0x0F00F934u, 0x9609A88Eu, 0xE10E9818u, 0x7F6A0DBBu,
    0x086D3D2Du, 0x91646C97u, 0xE6635C01u, 0x6B6B51F4u, 0x1C6C6162u, 0x856530D8u, 0xF262004Eu,
    0x6C0695EDu, 0x1B01A57Bu, 0x8208F4C1u, 0xF50FC457u, 0x65B0D9C6u, 0x12B7E950u, 0x8BBEB8EAu,
    0xFCB9887Cu, 0x62DD1DDFu, 0x15DA2D49u, 0x8CD37CF3u, 0xFBD44C65u, 0x4DB26158u, 0x3AB551CEu,
    0xA3BC0074u, 0xD4BB30E2u, 0x4ADFA541u, 0x3DD895D7u, 0xA4D1C46Du, 0xD3D6F4FBu, 0x4369E96Au,
    0x346ED9FCu, 0xAD678846u, 0xDA60B8D0u, 0x44042D73u, 0x33031DE5u, 0xAA0A4C5Fu, 0xDD0D7CC9u,
    0x5005713Cu, 0x270241AAu, 0xBE0B1010u, 0xC90C2086u, 0x5768B525u, 0x206F85B3u, 0xB966D409u,
    0xCE61E49Fu, 0x5EDEF90Eu, 0x29D9C998u, 0xB0D09822u, 0xC7D7A8B4u, 0x59B33D17u, 0x2EB40D81u,
    0xB7BD5C3Bu, 0xC0BA6CADu, 0xEDB88320u, 0x9ABFB3B6u, 0x03B6E20Cu, 0x74B1D29Au, 0xEAD54739u,
    0x9DD277AFu, 0x04DB2615u, 0x73DC1683u, 0xE3630B12u, 0x94643B84u, 0x0D6D6A3Eu, 0x7A6A5AA8u,
    0xE40ECF0Bu, 0x9309FF9Du, 0x0A00AE27u, 0x7D079EB1u, 0xF00F9344u, 0x8708A3D2u, 0x1E01F268u,
    0x6906C2FEu, 0xF762575Du, 0x806567CBu, 0x196C3671u, 0x6E6B06E7u, 0xFED41B76u, 0x89D32BE0u,
    0x10DA7A5Au, 0x67DD4ACCu, 0xF9B9DF6Fu, 0x8EBEEFF9u, 0x17B7BE43u, 0x60B08ED5u, 0xD6D6A3E8u,
    0xA1D1937Eu, 0x38D8C2C4u, 0x4FDFF252u, 0xD1BB67F1u, 0xA6BC5767u, 0x3FB506DDu, 0x48B2364Bu,
    0xD80D2BDAu, 0xAF0A1B4Cu, 0x36034AF6u, 0x41047A60u, 0xDF60EFC3u, 0xA867DF55u, 0x316E8EEFu,
    0x4669BE79u, 0xCB61B38Cu, 0xBC66831Au, 0x256FD2A0u, 0x5268E236u, 0xCC0C7795u, 0xBB0B4703u,
    0x220216B9u, 0x5505262Fu, 0xC5BA3BBEu, 0xB2BD0B28u, 0x2BB45A92u, 0x5CB36A04u, 0xC2D7FFA7u,
    0xB5D0CF31u, 0x2CD99E8Bu, 0x5BDEAE1Du, 0x9B64C2B0u, 0xEC63F226u, 0x756AA39Cu, 0x026D930Au,
    0x9C0906A9u, 0xEB0E363Fu, 0x72076785u, 0x05005713u, 0x95BF4A82u, 0xE2B87A14u, 0x7BB12BAEu,
    0x0CB61B38u, 0x92D28E9Bu, 0xE5D5BE0Du, 0x7CDCEFB7u, 0x0BDBDF21u, 0x86D3D2D4u, 0xF1D4E242u,
    0x68DDB3F8u, 0x1FDA836Eu, 0x81BE16CDu, 0xF6B9265Bu, 0x6FB077E1u, 0x18B74777u, 0x88085AE6u,
    0xFF0F6A70u, 0x66063BCAu, 0x11010B5Cu, 0x8F659EFFu, 0xF862AE69u, 0x616BFFD3u, 0x166CCF45u,
    0xA00AE278u, 0xD70DD2EEu, 0x4E048354u, 0x3903B3C2u, 0xA7672661u, 0xD06016F7u, 0x4969474Du,
    0x3E6E77DBu, 0xAED16A4Au, 0xD9D65ADCu, 0x40DF0B66u, 0x37D83BF0u, 0xA9BCAE53u, 0xDEBB9EC5u,
    0x47B2CF7Fu, 0x30B5FFE9u, 0xBDBDF21Cu, 0xCABAC28Au, 0x53B39330u, 0x24B4A3A6u, 0xBAD03605u,
    0xCDD70693u, 0x54DE5729u, 0x23D967BFu, 0xB3667A2Eu, 0xC4614AB8u, 0x5D681B02u, 0x2A6F2B94u,
    0xB40BBE37u, 0xC30C8EA1u, 0x5A05DF1Bu, 0x2D02EF8Du};

uint32_t gl_crc32_update(uint32_t state, const uint8_t *data, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        state = CRC_TABLE[(state ^ data[i]) & 0xFFu] ^ (state >> 8);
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

static size_t cobs_end(cobs_enc *c)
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
        /* The write position never passes the read position: memmove forward is safe. */
        memmove(buf + w, buf + r, code - 1);
        w += code - 1;
        r = end;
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
