/*
 * gl_put.c — the payload writer (little-endian, bounded, overflow remembered) and every
 * device message of docs/protocol.md §4: ACK of each tag, NACK, telemetry and the events,
 * byte for byte as src/link/message.rs writes them. Frame them with gl_frame_encode.
 */
#include "gl_wire.h"

#include <string.h>

/* ---- little-endian loads and the writer -------------------------------------------------- */

uint16_t gl_get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

uint32_t gl_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

double gl_get_f64(const uint8_t *p)
{
    /* memcpy of the assembled bits: no aliasing or alignment assumptions. */
    uint64_t bits = (uint64_t)gl_get_u32(p) | ((uint64_t)gl_get_u32(p + 4) << 32);
    double v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

float gl_get_f32(const uint8_t *p)
{
    uint32_t bits = gl_get_u32(p);
    float v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

void gl_w_init(gl_writer *w, uint8_t *buf, size_t cap)
{
    w->buf = buf;
    w->cap = cap;
    w->len = 0;
    w->overflow = 0;
}

void gl_w_bytes(gl_writer *w, const uint8_t *p, size_t n)
{
    if (w->overflow || n > w->cap - w->len) {
        w->overflow = 1;
        return;
    }
    if (n > 0) {
        memcpy(w->buf + w->len, p, n);
    }
    w->len += n;
}

void gl_w_u8(gl_writer *w, uint8_t v)
{
    gl_w_bytes(w, &v, 1);
}

void gl_w_u16(gl_writer *w, uint16_t v)
{
    uint8_t b[2];
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    gl_w_bytes(w, b, 2);
}

void gl_w_u32(gl_writer *w, uint32_t v)
{
    uint8_t b[4];
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
    gl_w_bytes(w, b, 4);
}

void gl_w_f32(gl_writer *w, float v)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    gl_w_u32(w, bits);
}

void gl_w_f64(gl_writer *w, double v)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    gl_w_u32(w, (uint32_t)bits);
    gl_w_u32(w, (uint32_t)(bits >> 32));
}

void gl_w_str(gl_writer *w, const char *s, size_t max_len)
{
    size_t n = 0;
    if (max_len > 255) {
        max_len = 255;
    }
    while (n <= max_len && s[n] != '\0') { /* no further than needed */
        n++;
    }
    if (n > max_len) {
        n = max_len;
        while (n > 0 && ((unsigned char)s[n] & 0xC0u) == 0x80u) {
            n--; /* never cut inside a UTF-8 character */
        }
    }
    gl_w_u8(w, (uint8_t)n);
    gl_w_bytes(w, (const uint8_t *)s, n);
}

/* ---- device messages ------------------------------------------------------------------- */

static void ack_head(gl_writer *w, uint32_t cmd_id, uint8_t tag)
{
    gl_w_u32(w, cmd_id);
    gl_w_u8(w, tag);
}

void gl_put_ack_none(gl_writer *w, uint32_t cmd_id)
{
    ack_head(w, cmd_id, GL_ACK_NONE);
}

void gl_put_ack_value(gl_writer *w, uint32_t cmd_id, double value)
{
    ack_head(w, cmd_id, GL_ACK_VALUE);
    gl_w_f64(w, value);
}

void gl_put_ack_param(gl_writer *w, uint32_t cmd_id, uint16_t id, double value)
{
    ack_head(w, cmd_id, GL_ACK_PARAM);
    gl_w_u16(w, id);
    gl_w_f64(w, value);
}

void gl_put_ack_hello(gl_writer *w, uint32_t cmd_id, uint8_t protocol, uint8_t kind,
                      uint32_t capabilities, const char *firmware)
{
    ack_head(w, cmd_id, GL_ACK_HELLO);
    gl_w_u8(w, protocol);
    gl_w_u8(w, kind);
    gl_w_u32(w, capabilities);
    gl_w_str(w, firmware, GL_MAX_FIRMWARE);
}

void gl_put_ack_params(gl_writer *w, uint32_t cmd_id, size_t n, const uint16_t *ids,
                       const double *values)
{
    size_t i;
    if (n > 255) {
        n = 255;
    }
    ack_head(w, cmd_id, GL_ACK_PARAMS);
    gl_w_u8(w, (uint8_t)n);
    for (i = 0; i < n; i++) {
        gl_w_u16(w, ids[i]);
        gl_w_f64(w, values[i]);
    }
}

static void put_config(gl_writer *w, uint16_t divider, size_t n, const uint8_t *ids)
{
    gl_w_u16(w, divider);
    gl_w_u8(w, (uint8_t)n);
    gl_w_bytes(w, ids, n);
}

void gl_put_ack_config(gl_writer *w, uint32_t cmd_id, uint8_t config_id, uint16_t divider,
                       size_t n, const uint8_t *ids)
{
    ack_head(w, cmd_id, GL_ACK_CONFIG);
    gl_w_u8(w, config_id);
    put_config(w, divider, n, ids);
}

void gl_put_sections(gl_writer *w, size_t n, const double *rows)
{
    size_t i;
    gl_w_u8(w, (uint8_t)n);
    for (i = 0; i < 5 * n; i++) {
        gl_w_f64(w, rows[i]);
    }
}

void gl_put_ack_sos(gl_writer *w, uint32_t cmd_id, uint8_t axis, uint8_t which, size_t na,
                    const double *a, size_t nb, const double *b)
{
    ack_head(w, cmd_id, GL_ACK_SOS);
    gl_w_u8(w, axis);
    gl_w_u8(w, which);
    gl_put_sections(w, na, a);
    if (which == 0) {
        gl_put_sections(w, nb, b);
    }
}

void gl_put_nack(gl_writer *w, uint32_t cmd_id, uint8_t code, const char *reason)
{
    gl_w_u32(w, cmd_id);
    gl_w_u8(w, code);
    gl_w_str(w, reason, GL_MAX_REASON);
}

void gl_put_telemetry(gl_writer *w, uint8_t config_id, uint32_t time_us, uint32_t status,
                      const uint8_t *data, size_t n)
{
    gl_w_u8(w, config_id);
    gl_w_u32(w, time_us);
    gl_w_u32(w, status);
    gl_w_bytes(w, data, n);
}

void gl_put_ev_sweep_progress(gl_writer *w, uint8_t axis, uint16_t index, uint16_t total,
                              float frequency_hz)
{
    gl_w_u8(w, GL_EV_SWEEP_PROGRESS);
    gl_w_u8(w, axis);
    gl_w_u16(w, index);
    gl_w_u16(w, total);
    gl_w_f32(w, frequency_hz);
}

void gl_put_ev_sweep_done(gl_writer *w, uint8_t axis, uint8_t completed)
{
    gl_w_u8(w, GL_EV_SWEEP_DONE);
    gl_w_u8(w, axis);
    gl_w_u8(w, completed);
}

void gl_put_ev_watchdog(gl_writer *w, uint8_t tripped)
{
    gl_w_u8(w, GL_EV_WATCHDOG);
    gl_w_u8(w, tripped);
}

void gl_put_ev_estop(gl_writer *w, uint8_t engaged)
{
    gl_w_u8(w, GL_EV_ESTOP);
    gl_w_u8(w, engaged);
}

void gl_put_ev_channel_config(gl_writer *w, uint8_t config_id, uint16_t divider, size_t n,
                              const uint8_t *ids)
{
    gl_w_u8(w, GL_EV_CHANNEL_CONFIG);
    gl_w_u8(w, config_id);
    put_config(w, divider, n, ids);
}

void gl_put_ev_multisine_progress(gl_writer *w, uint8_t axis, uint16_t period, uint16_t total,
                                  uint16_t transient)
{
    gl_w_u8(w, GL_EV_MULTISINE_PROGRESS);
    gl_w_u8(w, axis);
    gl_w_u16(w, period);
    gl_w_u16(w, total);
    gl_w_u16(w, transient);
}
