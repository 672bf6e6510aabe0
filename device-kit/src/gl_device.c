/*
 * gl_device.c — the device side of the link, as src/link/server.rs runs it: the ISR-safe
 * receive ring, decoding and dispatch of commands in the 1 kHz tick, the de-duplication
 * memory (gl_dedup.c) consulted first, the host watchdog (250 ticks, checked before the
 * control step), events, telemetry every `divider` ticks, frames written in the version of
 * the host's last frame, and the transmit queue that hands whole frames to the firmware's
 * write hook. What each command does is in gl_dispatch.c.
 *
 * RAM: gl_device is 7280 bytes in the float build (9344 double): the receive ring 256, the
 * frame buffer 1032, the TX queue 1280, the retry memory 1288, parameters, signals, command,
 * and per axis the excitation and the speed path (1036 / 2072). With the numerics' store it
 * is the kit's static RAM (make arm, gimbal_dsp.h "RAM AND FLASH").
 */
#include "gl_internal.h"

#include <math.h>
#include <string.h>

/* Compile-time checks of the build-time sizes. */
typedef char gl_check_rx_pow2[(GL_RX_BUFFER & (GL_RX_BUFFER - 1)) == 0 ? 1 : -1];
typedef char gl_check_rx_fits[GL_RX_BUFFER <= 32768 ? 1 : -1];
typedef char gl_check_tx_holds_sos_ack[GL_TX_BUFFER >= 982 + GL_FRAME_INPLACE_OFFSET &&
                                               GL_TX_BUFFER <= 65535
                                           ? 1
                                           : -1];

#if GL_BROKEN == GL_RULE_ID_watchdog
#define WATCHDOG_TICKS (2 * GL_WATCHDOG_TICKS)
#else
#define WATCHDOG_TICKS GL_WATCHDOG_TICKS
#endif

/* ---- receive (ISR side) ---------------------------------------------------------------- */

void gl_rx_byte(gl_device *dev, uint8_t b)
{
    uint16_t head = dev->rx_head;
    /* Only this function writes rx_head and only gl_tick writes rx_tail; the data byte is
     * stored before the head that publishes it (both volatile, so kept in order). */
    if ((uint16_t)(head - dev->rx_tail) >= GL_RX_BUFFER) {
        dev->rx_overflows++;
        return;
    }
    dev->rx_ring[head & (GL_RX_BUFFER - 1)] = b;
    dev->rx_head = (uint16_t)(head + 1u);
}

size_t gl_rx_bytes(gl_device *dev, const uint8_t *bytes, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        uint16_t head = dev->rx_head;
        if ((uint16_t)(head - dev->rx_tail) >= GL_RX_BUFFER) {
            dev->rx_overflows += (uint32_t)(n - i);
            break;
        }
        dev->rx_ring[head & (GL_RX_BUFFER - 1)] = bytes[i];
        dev->rx_head = (uint16_t)(head + 1u);
    }
    return i;
}

size_t gl_rx_room(const gl_device *dev)
{
    return GL_RX_BUFFER - (uint16_t)(dev->rx_head - dev->rx_tail);
}

/* ---- transmit queue -------------------------------------------------------------------- */

/* Offers queued bytes to the firmware until it takes no more. */
static void pump(gl_device *dev)
{
    while (dev->tx_read < dev->tx_write) {
        size_t avail = (size_t)(dev->tx_write - dev->tx_read);
        size_t k = dev->hooks.write(dev->hooks.ctx, dev->tx + dev->tx_read, avail);
        if (k == 0) {
            break;
        }
        dev->tx_read = (uint16_t)(dev->tx_read + (k < avail ? k : avail));
    }
    if (dev->tx_read == dev->tx_write) {
        dev->tx_read = 0;
        dev->tx_write = 0;
    }
}

void gli_writer(gl_device *dev, gl_writer *w)
{
    size_t room;
    if (dev->tx_read > 0) {
        /* Slide the unsent bytes to the front: the queue stays one contiguous run, so frames
         * go out in order and are never split around a wrap, and the free tail is largest. */
        size_t k, n = (size_t)(dev->tx_write - dev->tx_read);
        if (n <= dev->tx_read) {
            memcpy(dev->tx, dev->tx + dev->tx_read, n); /* the runs do not overlap */
        } else {
            for (k = 0; k < n; k++) { /* forward: the destination lies before the source */
                dev->tx[k] = dev->tx[dev->tx_read + k];
            }
        }
        dev->tx_write = (uint16_t)n;
        dev->tx_read = 0;
    }
    room = GL_TX_BUFFER - dev->tx_write;
    /* The payload sits where gl_frame_encode can stuff it in place; the room keeps the
     * worst-case frame within the queue. */
    room = room > GL_FRAME_WORST(0) + GL_FRAME_INPLACE_OFFSET
               ? room - (GL_FRAME_WORST(0) + GL_FRAME_INPLACE_OFFSET)
               : 0;
    if (room > GL_MAX_PAYLOAD) {
        room = GL_MAX_PAYLOAD;
    }
    gl_w_init(w, dev->tx + dev->tx_write + GL_FRAME_INPLACE_OFFSET, room);
}

int gli_send(gl_device *dev, uint8_t type, const gl_writer *w)
{
    size_t m;
    uint16_t seq = dev->seq;
    dev->seq = (uint16_t)(seq + 1u);
    if (w->overflow) {
        return 0; /* the queue had no room for it */
    }
    m = gl_frame_encode(dev->version, type, seq, w->buf, w->len, dev->tx + dev->tx_write,
                        GL_TX_BUFFER - dev->tx_write);
    if (m == 0) {
        return 0;
    }
    dev->tx_write = (uint16_t)(dev->tx_write + m);
    pump(dev);
    return 1;
}

/* Events and replies count as dropped when they find no room; telemetry has its own count. */
void gli_send_counted(gl_device *dev, uint8_t type, const gl_writer *w)
{
    if (!gli_send(dev, type, w)) {
        dev->stats.tx_dropped++;
    }
}

static void event_channel_config(gl_device *dev)
{
    gl_writer w;
    gli_writer(dev, &w);
    gl_put_ev_channel_config(&w, dev->config_id, dev->divider, dev->n_signals, dev->signals);
    gli_send_counted(dev, GL_MSG_EVENT, &w);
}

static void event_watchdog(gl_device *dev, uint8_t tripped)
{
    gl_writer w;
    gli_writer(dev, &w);
    gl_put_ev_watchdog(&w, tripped);
    gli_send_counted(dev, GL_MSG_EVENT, &w);
}

static void event_estop(gl_device *dev)
{
    gl_writer w;
    gli_writer(dev, &w);
    gl_put_ev_estop(&w, dev->estop);
    gli_send_counted(dev, GL_MSG_EVENT, &w);
}

/* ---- dispatch -------------------------------------------------------------------------- */

/* Any frame that carries a cmd_id is the host being there: it feeds the watchdog and clears a
 * trip (as the host's server counts every parsed frame, refused ones included). */
static void host_activity(gl_device *dev)
{
    dev->host_seen = 1;
    dev->last_host_tick = dev->ticks;
    if (dev->tripped) {
        dev->tripped = 0;
        event_watchdog(dev, 0);
    }
}

static void send_reply(gl_device *dev, const gli_reply *r)
{
    if (r->type == GL_MSG_NACK) {
        dev->stats.nacks++;
    }
    gli_send_counted(dev, r->type, &r->w);
}

static void on_frame(gl_device *dev, const gl_frame *f)
{
    gl_refusal why;
    gli_reply r;
    gl_dedup_entry *seen = NULL;
    int code = gl_command_decode(f, &dev->cmd, &why);

    if (code == GL_DECODE_NO_ID) {
        return; /* nothing to answer to */
    }
    dev->version = f->version; /* answer, and go on, in the host's version */
    host_activity(dev);
    gli_writer(dev, &r.w);
    r.post = 0;
    r.sos = 0;
    if (code != GL_DECODE_OK) {
        /* Refused while decoding: answered, not remembered (the command never ran). */
        gli_nack(&r, dev->cmd.cmd_id, &why);
        send_reply(dev, &r);
        return;
    }
    dev->stats.commands++;
    if (dev->cmd.type == GL_CMD_HELLO) {
        gli_dedup_clear(&dev->dedup); /* a new session */
    } else if (GL_BROKEN != GL_RULE_ID_dedup) {
        seen = gli_dedup_find(&dev->dedup, dev->cmd.cmd_id);
        if (seen != NULL) {
            dev->stats.duplicates++;
            if (seen->type != 0) {
                gli_dedup_replay(dev, seen);
                return;
            }
            /* A read-only command: executing it again is the same as remembering it. */
        }
    }
    gli_execute(dev, &dev->cmd, &r);
    if (seen == NULL) {
        gli_dedup_remember(dev, dev->cmd.cmd_id, &r);
    }
    send_reply(dev, &r);
    if (r.post & GLI_POST_CHANNEL_CONFIG) {
        event_channel_config(dev);
    }
    if (r.post & GLI_POST_ESTOP) {
        event_estop(dev);
    }
}

/* Decodes every byte received so far, dispatching each frame as it completes (its payload
 * lives in the decoder's buffer only until the next byte). */
static void drain_input(gl_device *dev)
{
    uint16_t head = dev->rx_head;
    while (dev->rx_tail != head) {
        gl_frame f;
        uint8_t b = dev->rx_ring[dev->rx_tail & (GL_RX_BUFFER - 1)];
        dev->rx_tail = (uint16_t)(dev->rx_tail + 1u);
        if (gl_decoder_push(&dev->decoder, b, &f)) {
            on_frame(dev, &f);
        }
    }
}

/* ---- the tick -------------------------------------------------------------------------- */

static void check_watchdog(gl_device *dev)
{
    if (dev->host_seen && !dev->tripped &&
        (uint32_t)(dev->ticks - dev->last_host_tick) >= WATCHDOG_TICKS) {
        dev->tripped = 1;
        dev->stats.watchdog_trips++;
        gli_abort_all(dev);
        dev->hooks.watchdog_trip(dev->hooks.ctx);
        event_watchdog(dev, 1);
    }
}

/* The events of this tick's excitation samples, after the control step (as the host's
 * server drains its backend's events after the tick): an ended run first, since a new one
 * may have started on the axis in the same tick. */
static void excitation_events(gl_device *dev)
{
    uint8_t a;
    for (a = 0; a < GL_AXES; a++) {
        gl_axis_state *ax = &dev->axis[a];
        const gl_excite_sample *x = &ax->last;
        gl_writer w;
        if (ax->aborted) {
            ax->aborted = 0;
            gli_writer(dev, &w);
            gl_put_ev_sweep_done(&w, a, 0);
            gli_send_counted(dev, GL_MSG_EVENT, &w);
        }
        if (x->events & GL_EXEV_STEP) {
            gli_writer(dev, &w);
            gl_put_ev_sweep_progress(&w, a, x->index, x->total, (float)x->f_hz);
            gli_send_counted(dev, GL_MSG_EVENT, &w);
        }
        if (x->events & GL_EXEV_PERIOD) {
            gli_writer(dev, &w);
            gl_put_ev_multisine_progress(&w, a, x->index, x->total, x->transient);
            gli_send_counted(dev, GL_MSG_EVENT, &w);
        }
        if (x->events & GL_EXEV_DONE) {
            gli_writer(dev, &w);
            gl_put_ev_sweep_done(&w, a, 1);
            gli_send_counted(dev, GL_MSG_EVENT, &w);
            if (dev->hooks.stop_excitation != NULL) {
                dev->hooks.stop_excitation(dev->hooks.ctx, a, 1);
            }
        }
        ax->last.events = 0;
    }
}

static uint32_t status_word(const gl_device *dev)
{
    uint32_t s = 0;
    uint8_t a;
    for (a = 0; a < GL_AXES; a++) {
        uint32_t bits = dev->sig.axis[a].status & ~(uint32_t)(GL_ST_SWEEP_ACTIVE |
                                                             GL_ST_SECTIONS_STALE);
        /* Bit 5 from the tick that played sample 0 on, never while a multisine is still
         * being prepared: the host takes the first frame after the start's ACK showing it as
         * sample 0. Clear in the tick of the last sample (the excitation is idle by then). */
        if (dev->axis[a].last.playing && gla_active(dev, a)) {
            bits |= GL_ST_SWEEP_ACTIVE;
        }
        if (dev->axis[a].stale) {
            bits |= GL_ST_SECTIONS_STALE;
        }
        s |= GL_ST_AXIS(a, bits & 0xFFu);
    }
    if (dev->tripped) {
        s |= GL_ST_WATCHDOG;
    }
    if (dev->estop) {
        s |= GL_ST_ESTOP;
    }
    if (dev->stabilization) {
        s |= GL_ST_STABILIZATION;
    }
    if (dev->host_seen && !dev->tripped) {
        s |= GL_ST_HOST_CONNECTED;
    }
    if (dev->overrun) {
        s |= GL_ST_TX_OVERRUN;
    }
    return s;
}

static double signal_value(const gl_device *dev, uint8_t id)
{
    if (id < GL_AXIS_SIGNALS) {
        return dev->sig.axis[GL_TRAVERSE].v[id];
    }
    if (id >= GL_ELEVATION_SIGNAL_BASE && id < GL_ELEVATION_SIGNAL_BASE + GL_AXIS_SIGNALS) {
        return dev->sig.axis[GL_ELEVATION].v[id - GL_ELEVATION_SIGNAL_BASE];
    }
    return id == GL_SIG_SWEEP_FREQUENCY ? dev->sig.sweep_frequency : dev->sig.gyro_period;
}

static void telemetry(gl_device *dev)
{
    gl_writer w;
    size_t i;
    gli_writer(dev, &w);
    gl_put_telemetry(&w, dev->config_id, dev->time_us, status_word(dev), NULL, 0);
    /* Samples packed straight into the frame being built. */
    for (i = 0; i < dev->n_signals && !w.overflow; i++) {
        const gl_signal_info *s = gl_signal_find(dev->signals[i]);
        size_t size = gl_wire_size(s->wire);
        if (w.cap - w.len < size) {
            w.overflow = 1;
            break;
        }
        gl_signal_encode(s, signal_value(dev, dev->signals[i]), w.buf + w.len);
        w.len += size;
    }
    if (gli_send(dev, GL_MSG_TELEMETRY, &w)) {
        dev->stats.telemetry_frames++;
        dev->overrun = 0;
    } else {
        dev->stats.telemetry_dropped++;
        dev->overrun = 1;
    }
}

void gl_tick(gl_device *dev)
{
    gl_tick_input in;
    uint8_t a;

    drain_input(dev);
    dev->stats.rx_overflows = dev->rx_overflows;
    /* Before the control step, as firmware does at the top of its cycle: the millisecond in
     * which the watchdog trips already runs with zero torque. */
    check_watchdog(dev);

    in.tick = dev->ticks;
    in.estop = dev->estop;
    dev->sig.sweep_frequency = 0.0;
    for (a = 0; a < GL_AXES; a++) {
        gla_advance(dev, a, &in.excitation[a]);
        if (in.excitation[a].f_hz > dev->sig.sweep_frequency) {
            dev->sig.sweep_frequency = in.excitation[a].f_hz;
        }
    }
    if (dev->hooks.control != NULL) {
        dev->hooks.control(dev->hooks.ctx, dev, &in, &dev->sig);
    }

    dev->ticks++;
    dev->stats.ticks = dev->ticks;
    dev->time_us += 1000u;
    excitation_events(dev);
    if (dev->n_signals > 0 && dev->ticks % dev->divider == 0) {
        telemetry(dev);
    }
    pump(dev);
}

int gl_idle(gl_device *dev, uint32_t budget)
{
    int more = 0;
    uint8_t a;
    for (a = 0; a < GL_AXES; a++) {
        more |= gl_excite_prepare(&dev->axis[a].ex, budget);
    }
    return more;
}

/* ---- setup and accessors --------------------------------------------------------------- */

int gl_init(gl_device *dev, const gl_identity *identity, const gl_hooks *hooks)
{
    uint32_t caps;
    unsigned i;
    uint8_t a;

    memset(dev, 0, sizeof *dev);
    if (hooks == NULL || identity == NULL || hooks->write == NULL ||
        hooks->watchdog_trip == NULL || identity->firmware == NULL) {
        return -1;
    }
    dev->hooks = *hooks;
    dev->identity = *identity;
    if (dev->identity.baud == 0) {
        dev->identity.baud = GL_DEFAULT_BAUD;
    }
    /* The bits the kit itself stands for follow what it can do; the simulator-only ones and
     * loop shaping (a filter designer and an observer the kit does not have) never. */
    caps = identity->capabilities & (GL_CAP_FRACTIONAL | GL_CAP_TRACKING);
    if (hooks->start_excitation != NULL) {
        caps |= GL_CAP_SWEEP | GL_CAP_MULTISINE;
    }
    caps |= GL_CAP_SOS;
    dev->capabilities = caps;

    gl_decoder_init(&dev->decoder, dev->rx_frame.bytes, sizeof dev->rx_frame.bytes);
    dev->version = GL_PROTOCOL_VERSION;
    dev->divider = 1;
    for (i = 0; i < GL_PARAM_COUNT; i++) {
        dev->params[i] = gl_param_default(gl_param_id((int)i));
    }
    for (a = 0; a < GL_AXES; a++) {
        gla_init(dev, a);
    }
    return 0;
}

int gl_param_init(gl_device *dev, uint16_t id, double value)
{
    gl_refusal why;
    int i = gl_param_index(id);
    if (i < 0) {
        return GL_NACK_UNKNOWN_PARAM;
    }
    if (gl_param_check(id, value, &why) != 0 ||
        gli_param_conflict(dev, i, value, &why) != 0) {
        return why.code;
    }
    dev->params[i] = value;
    gla_param_changed(dev, (uint8_t)(i / GL_AXIS_PARAMS), (unsigned)(i % GL_AXIS_PARAMS));
    return 0;
}

double gl_param(const gl_device *dev, uint16_t id)
{
    int i = gl_param_index(id);
    return i < 0 ? NAN : dev->params[i];
}

gl_signals *gl_signals_of(gl_device *dev)
{
    return &dev->sig;
}

uint32_t gl_capabilities(const gl_device *dev)
{
    return dev->capabilities;
}

int gl_estop_engaged(const gl_device *dev)
{
    return dev->estop;
}

const gl_stats *gl_stats_of(const gl_device *dev)
{
    return &dev->stats;
}

const gl_decoder_stats *gl_rx_stats(const gl_device *dev)
{
    return &dev->decoder.stats;
}
