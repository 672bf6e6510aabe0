/*
 * gl_dedup.c — the memory of the last GL_DEDUP_DEPTH replies by cmd_id (docs/protocol.md §3):
 * a retried command is answered with the remembered reply and not applied again. Replies are
 * kept end to end in a byte arena in age order (without their cmd_id); the oldest go first
 * when the depth or the arena is full. A read-only command (GetAllParams) is remembered
 * without its reply and simply executed again; an ACK Sos is remembered as axis/which and
 * rebuilt from the sections in force. Hello clears the memory (a new session).
 */
#include "gl_internal.h"

typedef char gl_check_dedup[GL_DEDUP_DEPTH >= 1 && GL_DEDUP_ARENA <= 65535 ? 1 : -1];


void gli_dedup_clear(gl_dedup *d)
{
    d->first = 0;
    d->count = 0;
    d->arena_head = 0;
    d->arena_used = 0;
}

static gl_dedup_entry *dedup_at(gl_dedup *d, unsigned i)
{
    return &d->entry[(d->first + i) % GL_DEDUP_DEPTH];
}

gl_dedup_entry *gli_dedup_find(gl_dedup *d, uint32_t cmd_id)
{
    unsigned i;
    for (i = 0; i < d->count; i++) {
        gl_dedup_entry *e = dedup_at(d, i);
        if (e->cmd_id == cmd_id) {
            return e;
        }
    }
    return NULL;
}

/* Where the entry's bytes start in the arena: entries are laid end to end in age order. */
static uint16_t dedup_offset(const gl_dedup *d, const gl_dedup_entry *e)
{
    unsigned i;
    uint32_t start = (uint32_t)(d->arena_head + GL_DEDUP_ARENA - d->arena_used) % GL_DEDUP_ARENA;
    for (i = 0; i < d->count; i++) {
        const gl_dedup_entry *x = &d->entry[(d->first + i) % GL_DEDUP_DEPTH];
        if (x == e) {
            break;
        }
        start = (start + x->len) % GL_DEDUP_ARENA;
    }
    return (uint16_t)start;
}

static void dedup_drop_oldest(gl_dedup *d)
{
    d->arena_used = (uint16_t)(d->arena_used - d->entry[d->first].len);
    d->first = (uint16_t)((d->first + 1u) % GL_DEDUP_DEPTH);
    d->count--;
}

void gli_dedup_remember(gl_device *dev, uint32_t cmd_id, const gli_reply *r)
{
    gl_dedup *d = &dev->dedup;
    uint8_t sos_ref[2];
    const uint8_t *bytes = r->w.buf + 4; /* the cmd_id is in the entry */
    size_t len = r->w.len >= 4 ? r->w.len - 4u : 0u;
    gl_dedup_entry *e;
    size_t i;
    if (r->sos) {
        sos_ref[0] = r->sos_axis;
        sos_ref[1] = r->sos_which;
        bytes = sos_ref;
        len = sizeof sos_ref;
    }
    if (!r->remember || r->w.overflow) {
        len = 0;
    }
    if (len > GL_DEDUP_ARENA) {
        return; /* cannot be held: a retry will be executed again */
    }
    while (d->count > 0 && (d->count == GL_DEDUP_DEPTH || (size_t)(GL_DEDUP_ARENA - d->arena_used) < len)) {
        if (d->count < GL_DEDUP_DEPTH) {
            dev->stats.dedup_evicted++;
        }
        dedup_drop_oldest(d);
    }
    e = &d->entry[(d->first + d->count) % GL_DEDUP_DEPTH];
    e->cmd_id = cmd_id;
    e->len = (uint16_t)len;
    e->type = (r->remember && !r->w.overflow) ? r->type : 0;
    e->sos = r->sos;
    for (i = 0; i < len; i++) {
        d->arena[(d->arena_head + i) % GL_DEDUP_ARENA] = bytes[i];
    }
    d->arena_head = (uint16_t)((d->arena_head + len) % GL_DEDUP_ARENA);
    d->arena_used = (uint16_t)(d->arena_used + len);
    d->count++;
}

/* Sends the remembered reply of e again. */
void gli_dedup_replay(gl_device *dev, const gl_dedup_entry *e)
{
    gl_writer w;
    uint16_t at = dedup_offset(&dev->dedup, e);
    uint16_t i;
    gli_writer(dev, &w);
    if (e->sos) {
        gla_put_sos(dev, e->cmd_id, dev->dedup.arena[at],
                    dev->dedup.arena[(at + 1u) % GL_DEDUP_ARENA], &w);
    } else {
        gl_w_u32(&w, e->cmd_id);
        for (i = 0; i < e->len; i++) {
            gl_w_u8(&w, dev->dedup.arena[(at + i) % GL_DEDUP_ARENA]);
        }
    }
    if (e->type == GL_MSG_NACK) {
        dev->stats.nacks++;
    }
    gli_send_counted(dev, e->type, &w);
}

