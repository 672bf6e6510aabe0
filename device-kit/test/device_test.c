/*
 * device_test.c — scripted conversations between a host (written here with the kit's own
 * codec) and the kit running a test firmware whose hooks record what they receive: Hello and
 * its ChannelConfig, versions echoed, retried cmd_ids answered from memory and applied once,
 * the watchdog at exactly 250 ticks and its clearing, the test-channel budget, telemetry
 * packing and status bits, every malformed field, state refusals (e-stop, busy, unsupported),
 * parameters and conflicts, section uploads and stale flags, excitations and their events,
 * garbage and bad CRCs between frames, a stalled or trickling UART.
 */
#include "gimbal_link.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures;
static int checks;

#define CHECK(cond, ...)                                                                      \
    do {                                                                                      \
        checks++;                                                                             \
        if (!(cond)) {                                                                        \
            failures++;                                                                       \
            fprintf(stderr, "%s:%d: FAILED %s: ", __FILE__, __LINE__, #cond);                \
            fprintf(stderr, __VA_ARGS__);                                                     \
            fputc('\n', stderr);                                                              \
        }                                                                                     \
    } while (0)

/* ---- the test firmware ----------------------------------------------------------------- */

typedef struct firmware {
    int mode_calls, demand_calls, generator_calls, trips, estop_calls, stab_calls;
    int param_calls, starts, stops, last_stop_completed, control_calls;
    int trips_at_control; /* control_calls when the watchdog tripped */
    uint8_t mode[GL_AXES];
    double demand[GL_AXES];
    uint16_t refuse_param; /* this id is refused Conflict by the hook */
    size_t write_limit;    /* bytes taken per write call */
    int stalled;           /* write takes nothing */
    double gyro[GL_AXES];
    uint8_t status[GL_AXES];
    gl_tick_input last_in;
} firmware;

static firmware F;
static gl_device dev;

/* What the device sent, decoded by a host-side decoder. */
typedef struct sent {
    uint8_t version, type;
    uint16_t seq;
    size_t len;
    uint8_t payload[GL_MAX_PAYLOAD];
} sent;

#define MAX_SENT 6000
static sent out[MAX_SENT];
static size_t n_out;
static gl_decoder host_dec;
static uint8_t host_buf[GL_MAX_ENCODED];
static uint16_t host_seq;

static size_t fw_write(void *ctx, const uint8_t *bytes, size_t n)
{
    size_t i;
    (void)ctx;
    if (F.stalled) {
        return 0;
    }
    if (n > F.write_limit) {
        n = F.write_limit;
    }
    for (i = 0; i < n; i++) {
        gl_frame f;
        if (gl_decoder_push(&host_dec, bytes[i], &f) && n_out < MAX_SENT) {
            sent *s = &out[n_out++];
            s->version = f.version;
            s->type = f.type;
            s->seq = f.seq;
            s->len = f.len;
            memcpy(s->payload, f.payload, f.len);
        }
    }
    return n;
}

static void fw_trip(void *ctx)
{
    (void)ctx;
    F.trips++;
    F.trips_at_control = F.control_calls;
    F.mode[0] = F.mode[1] = GL_MODE_OFF;
}

static void fw_control(void *ctx, gl_device *d, const gl_tick_input *in, gl_signals *sig)
{
    uint8_t a;
    (void)ctx;
    (void)d;
    F.control_calls++;
    F.last_in = *in;
    for (a = 0; a < GL_AXES; a++) {
        sig->axis[a].v[GL_SIG_GYRO_RATE] = F.gyro[a];
        sig->axis[a].v[GL_SIG_MODE] = F.mode[a];
        sig->axis[a].status = F.status[a];
    }
    sig->gyro_period = 1e-3;
}

static int fw_mode(void *ctx, uint8_t axis, uint8_t mode, gl_refusal *why)
{
    (void)ctx;
    (void)why;
    F.mode_calls++;
    F.mode[axis] = mode;
    return 0;
}

static int fw_demand(void *ctx, uint8_t axis, double value, double *applied, gl_refusal *why)
{
    (void)ctx;
    F.demand_calls++;
    if (fabs(value) > 18.75) {
        gl_refuse(why, GL_NACK_OUT_OF_RANGE, "invalid demand: allowed [-18.75, 18.75] Nm");
        return GL_NACK_OUT_OF_RANGE;
    }
    F.demand[axis] = value;
    *applied = value;
    return 0;
}

static int fw_generator(void *ctx, uint8_t axis, uint8_t kind, double a, double b,
                        gl_refusal *why)
{
    (void)ctx;
    (void)a;
    (void)b;
    F.generator_calls++;
    if (kind != GL_GEN_OFF && F.mode[axis] == GL_MODE_OFF) {
        gl_refuse(why, GL_NACK_NOT_ALLOWED,
                  "the axis is off: choose torque, speed or position mode first");
        return GL_NACK_NOT_ALLOWED;
    }
    return 0;
}

static void fw_estop(void *ctx, int engaged)
{
    (void)ctx;
    F.estop_calls++;
    if (engaged) {
        F.mode[0] = F.mode[1] = GL_MODE_OFF;
    }
}

static int fw_stab(void *ctx, int on, gl_refusal *why)
{
    (void)ctx;
    (void)on;
    (void)why;
    F.stab_calls++;
    return 0;
}

static int fw_param(void *ctx, uint16_t id, double value, gl_refusal *why)
{
    (void)ctx;
    (void)value;
    F.param_calls++;
    if (id == F.refuse_param) {
        gl_refuse(why, GL_NACK_CONFLICT, "the firmware refuses this one");
        return GL_NACK_CONFLICT;
    }
    return 0;
}

static int fw_start(void *ctx, uint8_t axis, uint8_t loop, gl_refusal *why)
{
    (void)ctx;
    (void)why;
    F.starts++;
    F.mode[axis] = loop == GL_LOOP_OPEN_TORQUE ? GL_MODE_TORQUE : GL_MODE_SPEED;
    return 0;
}

static void fw_stop(void *ctx, uint8_t axis, int completed)
{
    (void)ctx;
    (void)axis;
    F.stops++;
    F.last_stop_completed = completed;
}

#define FIRMWARE "test firmware 1.0"

/* A fresh device and host. with_excitation: whether the firmware offers excitations. */
static void boot(int with_excitation)
{
    gl_hooks h;
    gl_identity id;
    memset(&F, 0, sizeof F);
    F.write_limit = (size_t)-1;
    memset(&h, 0, sizeof h);
    h.write = fw_write;
    h.watchdog_trip = fw_trip;
    h.control = fw_control;
    h.set_mode = fw_mode;
    h.set_demand = fw_demand;
    h.set_generator = fw_generator;
    h.estop = fw_estop;
    h.stabilization = fw_stab;
    h.param = fw_param;
    if (with_excitation) {
        h.start_excitation = fw_start;
        h.stop_excitation = fw_stop;
    }
    id.firmware = FIRMWARE;
    id.capabilities = GL_CAP_FRACTIONAL | GL_CAP_DISTURBANCE; /* bit 3 must be dropped */
    id.baud = 0;
    CHECK(gl_init(&dev, &id, &h) == 0, "gl_init refused");
    gl_decoder_init(&host_dec, host_buf, sizeof host_buf);
    n_out = 0;
    host_seq = 0;
}

/* ---- the host side --------------------------------------------------------------------- */

static size_t frame_of(uint8_t version, uint8_t type, uint32_t cmd_id, const uint8_t *args,
                       size_t n, uint8_t *wire)
{
    uint8_t payload[GL_MAX_PAYLOAD];
    payload[0] = (uint8_t)cmd_id;
    payload[1] = (uint8_t)(cmd_id >> 8);
    payload[2] = (uint8_t)(cmd_id >> 16);
    payload[3] = (uint8_t)(cmd_id >> 24);
    if (n > 0) {
        memcpy(payload + 4, args, n);
    }
    return gl_frame_encode(version, type, host_seq++, payload, n + 4, wire, GL_MAX_ENCODED);
}

static void send_v(uint8_t version, uint8_t type, uint32_t cmd_id, const uint8_t *args,
                   size_t n)
{
    uint8_t wire[GL_MAX_ENCODED];
    size_t m = frame_of(version, type, cmd_id, args, n, wire);
    CHECK(gl_rx_bytes(&dev, wire, m) == m, "the receive ring refused bytes");
}

static void send(uint8_t type, uint32_t cmd_id, const uint8_t *args, size_t n)
{
    send_v(2, type, cmd_id, args, n);
}

/* Sends and runs one tick: the command is handled at the top of that tick. */
static void call(uint8_t type, uint32_t cmd_id, const uint8_t *args, size_t n)
{
    send(type, cmd_id, args, n);
    gl_tick(&dev);
}

static void ticks(int n)
{
    while (n-- > 0) {
        gl_tick(&dev);
    }
}

/* n ticks with a Heartbeat every 50 ms, as the host's client keeps the watchdog fed. */
static void ticks_connected(int n)
{
    static uint32_t heartbeat_id = 0x48420000u;
    int k;
    for (k = 0; k < n; k++) {
        if (k % 50 == 49) {
            send(GL_CMD_HEARTBEAT, heartbeat_id++, NULL, 0);
        }
        gl_tick(&dev);
    }
}

/* Argument builders. */
typedef struct args {
    uint8_t b[GL_MAX_PAYLOAD];
    gl_writer w;
} args;

static gl_writer *args_begin(args *a)
{
    gl_w_init(&a->w, a->b, sizeof a->b);
    return &a->w;
}

static void call_args(uint8_t type, uint32_t cmd_id, args *a)
{
    call(type, cmd_id, a->b, a->w.len);
}

/* The first reply (ACK or NACK) to cmd_id sent from index from on, or NULL. */
static const sent *reply_from(size_t from, uint32_t cmd_id)
{
    size_t i;
    for (i = from; i < n_out; i++) {
        if ((out[i].type == GL_MSG_ACK || out[i].type == GL_MSG_NACK) && out[i].len >= 5 &&
            gl_get_u32(out[i].payload) == cmd_id) {
            return &out[i];
        }
    }
    return NULL;
}

static const sent *reply(uint32_t cmd_id)
{
    return reply_from(0, cmd_id);
}

static int replies_to(uint32_t cmd_id)
{
    size_t i;
    int n = 0;
    for (i = 0; i < n_out; i++) {
        if ((out[i].type == GL_MSG_ACK || out[i].type == GL_MSG_NACK) && out[i].len >= 5 &&
            gl_get_u32(out[i].payload) == cmd_id) {
            n++;
        }
    }
    return n;
}

static int is_ack(const sent *s, uint8_t tag)
{
    return s != NULL && s->type == GL_MSG_ACK && s->payload[4] == tag;
}

static int nack_code(const sent *s)
{
    return s != NULL && s->type == GL_MSG_NACK ? s->payload[4] : -1;
}

static const char *nack_reason(const sent *s)
{
    static char text[300];
    size_t n = 0;
    text[0] = '\0';
    if (s != NULL && s->type == GL_MSG_NACK && s->len >= 6) {
        n = s->payload[5];
        memcpy(text, s->payload + 6, n);
    }
    text[n] = '\0';
    return text;
}

/* The index of the first event of tag from index from on, or n_out. */
static size_t event_from(size_t from, uint8_t tag)
{
    size_t i;
    for (i = from; i < n_out; i++) {
        if (out[i].type == GL_MSG_EVENT && out[i].payload[0] == tag) {
            return i;
        }
    }
    return n_out;
}

static int count_events(uint8_t tag)
{
    size_t i;
    int n = 0;
    for (i = 0; i < n_out; i++) {
        n += out[i].type == GL_MSG_EVENT && out[i].payload[0] == tag;
    }
    return n;
}

static const sent *last_telemetry(void)
{
    size_t i = n_out;
    while (i-- > 0) {
        if (out[i].type == GL_MSG_TELEMETRY) {
            return &out[i];
        }
    }
    return NULL;
}

static uint32_t status_of(const sent *t)
{
    return t != NULL ? gl_get_u32(t->payload + 5) : 0;
}

static uint32_t time_of(const sent *t)
{
    return t != NULL ? gl_get_u32(t->payload + 1) : 0;
}

static size_t index_of(const sent *s)
{
    return (size_t)(s - out);
}

static void hello(uint32_t cmd_id)
{
    call(GL_CMD_HELLO, cmd_id, NULL, 0);
}

static void configure(uint32_t cmd_id, uint16_t divider, const uint8_t *ids, uint8_t n)
{
    args a;
    gl_writer *w = args_begin(&a);
    gl_w_u16(w, divider);
    gl_w_u8(w, n);
    gl_w_bytes(w, ids, n);
    call_args(GL_CMD_CONFIGURE_CHANNEL, cmd_id, &a);
}

static void set_param(uint32_t cmd_id, uint16_t id, double value)
{
    args a;
    gl_writer *w = args_begin(&a);
    gl_w_u16(w, id);
    gl_w_f64(w, value);
    call_args(GL_CMD_SET_PARAM, cmd_id, &a);
}

static double ack_param_value(const sent *s)
{
    return is_ack(s, GL_ACK_PARAM) ? gl_get_f64(s->payload + 7) : NAN;
}

/* ---- the conversations ----------------------------------------------------------------- */

static void test_hello_and_versions(void)
{
    const sent *ack;
    size_t i;
    boot(1);
    send_v(1, GL_CMD_HELLO, 7, NULL, 0);
    gl_tick(&dev);
    ack = reply(7);
    CHECK(is_ack(ack, GL_ACK_HELLO), "Hello not acknowledged with tag 3");
    if (ack != NULL) {
        uint32_t caps = gl_get_u32(ack->payload + 7);
        CHECK(ack->version == 1, "a version-1 Hello answered in version %u", ack->version);
        CHECK(ack->payload[5] == 2, "protocol version %u, want 2", ack->payload[5]);
        CHECK(ack->payload[6] == 0, "device kind %u, want 0 (real)", ack->payload[6]);
        CHECK(caps == (GL_CAP_SWEEP | GL_CAP_FRACTIONAL | GL_CAP_MULTISINE | GL_CAP_SOS),
              "capabilities 0x%08x", (unsigned)caps);
        CHECK(ack->payload[11] == strlen(FIRMWARE) &&
                  memcmp(ack->payload + 12, FIRMWARE, strlen(FIRMWARE)) == 0,
              "firmware string");
        i = event_from(index_of(ack), GL_EV_CHANNEL_CONFIG);
        CHECK(i == index_of(ack) + 1, "ChannelConfig does not follow the Hello ACK");
        if (i < n_out) {
            CHECK(out[i].version == 1, "ChannelConfig in version %u", out[i].version);
            CHECK(out[i].len == 5 && out[i].payload[1] == 0 && gl_get_u16(out[i].payload + 2) == 1 &&
                      out[i].payload[4] == 0,
                  "ChannelConfig is not config 0, divider 1, no signals");
        }
    }
    /* The next frame in version 2: answered in version 2; sequence numbers count up. */
    call(GL_CMD_HEARTBEAT, 8, NULL, 0);
    ack = reply(8);
    CHECK(is_ack(ack, GL_ACK_NONE) && ack->version == 2, "Heartbeat v2 not answered in v2");
    for (i = 0; i < n_out; i++) {
        CHECK(out[i].seq == i, "device frame %zu has seq %u", i, out[i].seq);
    }
    /* No capability without its hook: excitations off. */
    boot(0);
    hello(1);
    ack = reply(1);
    CHECK(ack != NULL && gl_get_u32(ack->payload + 7) == (GL_CAP_FRACTIONAL | GL_CAP_SOS),
          "capabilities without start_excitation");
}

static void test_retries(void)
{
    const sent *first, *again;
    uint8_t wire[GL_MAX_ENCODED];
    size_t m, before;
    args a;
    gl_writer *w;
    uint32_t id;
    const uint16_t kp = GL_PARAM_ID(GL_TRAVERSE, GL_P_KP);
    boot(1);
    hello(1);

    /* The same frame twice (a retry): answered twice, identically, applied once. */
    w = args_begin(&a);
    gl_w_u16(w, kp);
    gl_w_f64(w, 1.5);
    m = frame_of(2, GL_CMD_SET_PARAM, 10, a.b, w->len, wire);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    CHECK(replies_to(10) == 2, "%d replies to a retried SetParam", replies_to(10));
    CHECK(F.param_calls == 1, "a retried SetParam applied %d times", F.param_calls);
    first = reply(10);
    again = first != NULL ? reply_from(index_of(first) + 1, 10) : NULL;
    CHECK(first != NULL && again != NULL && first->len == again->len &&
              memcmp(first->payload, again->payload, first->len) == 0,
          "the retry's reply differs");
    CHECK(gl_stats_of(&dev)->duplicates == 1, "duplicates %u", gl_stats_of(&dev)->duplicates);

    /* A retry with another body but the same cmd_id is still the same command. */
    set_param(10, kp, 2.5);
    CHECK(F.param_calls == 1 && gl_param(&dev, kp) == 1.5, "a retried cmd_id applied again");

    /* A refused command is remembered too. */
    set_param(11, kp, 12.0);
    set_param(11, kp, 12.0);
    CHECK(replies_to(11) == 2 && nack_code(reply(11)) == GL_NACK_OUT_OF_RANGE,
          "retried NACK");
    first = reply(11);
    again = first != NULL ? reply_from(index_of(first) + 1, 11) : NULL;
    CHECK(again != NULL && again->len == first->len &&
              memcmp(again->payload, first->payload, first->len) == 0,
          "the retried NACK differs");

    /* SetDemand: the hook sees it once. */
    w = args_begin(&a);
    gl_w_u8(w, GL_TRAVERSE);
    gl_w_f64(w, 0.5);
    call_args(GL_CMD_SET_DEMAND, 12, &a);
    call_args(GL_CMD_SET_DEMAND, 12, &a);
    CHECK(F.demand_calls == 1 && replies_to(12) == 2, "retried SetDemand");

    /* GetAllParams is read-only: executed again, same answer. */
    call(GL_CMD_GET_ALL_PARAMS, 13, NULL, 0);
    call(GL_CMD_GET_ALL_PARAMS, 13, NULL, 0);
    CHECK(replies_to(13) == 2, "retried GetAllParams");

    /* Hello clears the memory: the old cmd_id is a new command. */
    hello(14);
    set_param(10, kp, 2.5);
    CHECK(F.param_calls == 2 && gl_param(&dev, kp) == 2.5, "Hello did not clear the memory");

    /* 64 replies are remembered; the 65th pushes out the oldest. */
    hello(15);
    before = (size_t)F.demand_calls;
    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    gl_w_f64(w, 0.25);
    for (id = 100; id < 163; id++) { /* 63 + the Hello = 64 */
        call_args(GL_CMD_SET_DEMAND, id, &a);
    }
    call_args(GL_CMD_SET_DEMAND, 100, &a);
    CHECK((size_t)F.demand_calls == before + 63, "the oldest of 64 replies was forgotten");
    call_args(GL_CMD_SET_DEMAND, 163, &a); /* the 65th pushes out the Hello's */
    call_args(GL_CMD_SET_DEMAND, 100, &a);
    CHECK((size_t)F.demand_calls == before + 64, "the 64 latest replies not all remembered");
    call_args(GL_CMD_SET_DEMAND, 164, &a); /* pushes out 100's */
    call_args(GL_CMD_SET_DEMAND, 100, &a);
    CHECK((size_t)F.demand_calls == before + 66, "a reply beyond 64 was still remembered");
    CHECK(gl_stats_of(&dev)->dedup_evicted == 0, "replies forgotten for lack of arena");
}

static void test_watchdog(void)
{
    const uint8_t gyro[] = {1};
    const sent *t;
    uint32_t t0;
    size_t i, from;
    int k;
    boot(1);
    /* No host yet: the watchdog sleeps. */
    ticks(1000);
    CHECK(F.trips == 0, "tripped before the host sent anything");

    hello(1);
    configure(2, 1, gyro, 1);
    t = last_telemetry();
    CHECK(t != NULL, "no telemetry after ConfigureChannel");
    t0 = time_of(t); /* the first frame that shows the host's last command applied */
    CHECK(status_of(t) & GL_ST_HOST_CONNECTED, "host-connected bit clear");
    /* The tick of ConfigureChannel was the host's last; 249 more ticks are not enough. */
    ticks(249);
    CHECK(F.trips == 0, "tripped after %u ms", (unsigned)(time_of(last_telemetry()) - t0) / 1000);
    from = n_out;
    ticks(1);
    CHECK(F.trips == 1, "not tripped after 250 ms of silence");
    t = last_telemetry();
    CHECK(time_of(t) - t0 == 250000u, "trip frame %u us after the command's first frame",
          (unsigned)(time_of(t) - t0));
    CHECK(status_of(t) & GL_ST_WATCHDOG, "watchdog bit clear in the trip frame");
    CHECK(!(status_of(t) & GL_ST_HOST_CONNECTED), "host-connected bit set while tripped");
    CHECK(F.trips_at_control == F.control_calls - 1,
          "the watchdog tripped after the control step of its tick");
    i = event_from(from, GL_EV_WATCHDOG);
    CHECK(i < n_out && out[i].payload[1] == 1, "no Watchdog{tripped} event");
    CHECK(i < index_of(t), "the Watchdog event follows the trip frame");
    ticks(500);
    CHECK(F.trips == 1 && count_events(GL_EV_WATCHDOG) == 1, "tripped again");

    /* The next valid command clears it: Watchdog{0} before its ACK. */
    from = n_out;
    call(GL_CMD_HEARTBEAT, 3, NULL, 0);
    i = event_from(from, GL_EV_WATCHDOG);
    CHECK(i < n_out && out[i].payload[1] == 0, "no Watchdog{cleared} event");
    CHECK(reply(3) != NULL && i < index_of(reply(3)), "Watchdog{0} after the ACK");
    t = last_telemetry();
    CHECK(!(status_of(t) & GL_ST_WATCHDOG) && (status_of(t) & GL_ST_HOST_CONNECTED),
          "status after clearing: 0x%08x", (unsigned)status_of(t));
    CHECK(F.mode[0] == GL_MODE_OFF, "axes re-enabled by the kit");

    /* Heartbeats every 249 ticks keep it quiet; refused commands count as the host too. */
    for (k = 0; k < 10; k++) {
        ticks(248);
        call(k % 2 ? GL_CMD_HEARTBEAT : 0x7E, (uint32_t)(40 + k), NULL, 0);
    }
    CHECK(F.trips == 1, "tripped although the host spoke every 249 ms");
    CHECK(nack_code(reply(40)) == GL_NACK_UNKNOWN_COMMAND, "unknown command not refused");
}

static void test_budget_and_telemetry(void)
{
    uint8_t ids[GL_SIGNAL_COUNT];
    uint8_t n = 0;
    size_t i;
    gl_budget b;
    const sent *r, *t;
    char want[80];
    boot(1);
    hello(1);
    for (i = 0; i < 256; i++) {
        const gl_signal_info *s = gl_signal_find((uint8_t)i);
        if (s != NULL && !s->sim_only) {
            ids[n++] = (uint8_t)i;
        }
    }
    configure(2, 1, ids, n);
    r = reply(2);
    gl_frame_budget(1, ids, n, GL_DEFAULT_BAUD, &b);
    CHECK(!b.fits && nack_code(r) == GL_NACK_OVER_BUDGET, "the whole catalogue at 1 kHz");
    snprintf(want, sizeof want, "%u signals need %u bytes per frame", n, (unsigned)b.bytes_per_frame);
    CHECK(strstr(nack_reason(r), want) != NULL, "reason \"%s\" lacks \"%s\"", nack_reason(r), want);
    snprintf(want, sizeof want, "carries %u bytes per 1 ms frame, of which %u are reserved",
             (unsigned)b.capacity_per_frame, (unsigned)b.reserve_per_frame);
    CHECK(strstr(nack_reason(r), want) != NULL, "reason \"%s\" lacks \"%s\"", nack_reason(r), want);
    CHECK(last_telemetry() == NULL, "telemetry after a refused configuration");

    configure(3, 2, ids, n);
    r = reply(3);
    CHECK(is_ack(r, GL_ACK_CONFIG) && r->payload[5] == 1 && gl_get_u16(r->payload + 6) == 2 &&
              r->payload[8] == n && memcmp(r->payload + 9, ids, n) == 0,
          "ACK Config of config 1, divider 2");
    i = r != NULL ? event_from(index_of(r), GL_EV_CHANNEL_CONFIG) : n_out;
    CHECK(i < n_out && out[i].payload[1] == 1, "no ChannelConfig event for config 1");

    /* Telemetry every 2 ticks, in configuration order, packed as the catalogue says. */
    F.gyro[GL_TRAVERSE] = 0.1234567;
    F.gyro[GL_ELEVATION] = -1e9; /* clamps */
    F.status[GL_TRAVERSE] = GL_ST_TORQUE_SATURATED | GL_ST_AXIS_ENABLED | GL_ST_SWEEP_ACTIVE |
                            GL_ST_SECTIONS_STALE; /* the last two are the kit's */
    F.status[GL_ELEVATION] = GL_ST_SPEED_LIMITED;
    {
        size_t before = n_out;
        int frames = 0;
        ticks(10);
        for (i = before; i < n_out; i++) {
            frames += out[i].type == GL_MSG_TELEMETRY;
        }
        CHECK(frames == 5, "%d telemetry frames in 10 ticks at divider 2", frames);
    }
    t = last_telemetry();
    CHECK(t != NULL && t->payload[0] == 1, "telemetry of config 1");
    if (t != NULL) {
        uint8_t want_data[GL_MAX_SIGNALS * 4];
        size_t pos = 0;
        uint32_t st = status_of(t);
        for (i = 0; i < n; i++) {
            const gl_signal_info *s = gl_signal_find(ids[i]);
            double v = 0.0;
            if (ids[i] == 1) {
                v = 0.1234567;
            } else if (ids[i] == 33) {
                v = -1e9;
            } else if (ids[i] == GL_SIG_GYRO_PERIOD) {
                v = 1e-3;
            }
            gl_signal_encode(s, v, want_data + pos);
            pos += gl_wire_size(s->wire);
        }
        CHECK(t->len == 9 + pos && memcmp(t->payload + 9, want_data, pos) == 0,
              "telemetry samples differ");
        CHECK(st == (GL_ST_TORQUE_SATURATED | GL_ST_AXIS_ENABLED |
                     GL_ST_AXIS(GL_ELEVATION, GL_ST_SPEED_LIMITED) | GL_ST_HOST_CONNECTED),
              "status 0x%08x", (unsigned)st);
        /* 13 ticks so far (one per command, then 10); the last frame at tick 12. */
        CHECK(time_of(t) == 12000, "time_us %u of the frame of tick 12", (unsigned)time_of(t));
    }

    /* Simulator-only signals, and divider 0 (issue 17). */
    {
        const uint8_t sim[] = {1, 12};
        configure(4, 1, sim, 2);
        CHECK(nack_code(reply(4)) == GL_NACK_UNSUPPORTED &&
                  strstr(nack_reason(reply(4)), "traverse.true_rate") != NULL,
              "sim-only signal: %s", nack_reason(reply(4)));
        configure(5, 0, ids, 1);
        CHECK(nack_code(reply(5)) == GL_NACK_OUT_OF_RANGE &&
                  strstr(nack_reason(reply(5)), "divider") != NULL,
              "divider 0: %d %s", nack_code(reply(5)), nack_reason(reply(5)));
    }

    /* Telemetry off. */
    configure(6, 1, ids, 0);
    {
        size_t before = n_out;
        int frames = 0;
        ticks(20);
        for (i = before; i < n_out; i++) {
            frames += out[i].type == GL_MSG_TELEMETRY;
        }
        CHECK(is_ack(reply(6), GL_ACK_CONFIG) && frames == 0, "telemetry off still sends");
    }
}

static void test_output_stalls(void)
{
    const uint8_t sig[] = {1, 3, 33, 35};
    size_t i, from;
    const sent *t;
    boot(1);
    hello(1);
    configure(2, 1, sig, 4);
    /* A UART that takes 7 bytes per call: frames still arrive whole and in order. */
    F.write_limit = 7;
    call(GL_CMD_GET_ALL_PARAMS, 3, NULL, 0);
    ticks(200);
    CHECK(gl_rx_stats(&dev)->frames == 3 && host_dec.stats.crc_errors == 0 &&
              host_dec.stats.framing_errors == 0 && host_dec.stats.lost_frames == 0,
          "trickled output damaged (crc %u framing %u lost %u)", host_dec.stats.crc_errors,
          host_dec.stats.framing_errors, host_dec.stats.lost_frames);
    CHECK(is_ack(reply(3), GL_ACK_PARAMS) && reply(3)->len == 6 + 10 * GL_PARAM_COUNT,
          "GetAllParams through a slow UART");
    /* A stalled UART: telemetry is dropped and counted, the next frame says so (bit 22). */
    F.write_limit = (size_t)-1;
    F.stalled = 1;
    ticks(200);
    CHECK(gl_stats_of(&dev)->telemetry_dropped > 0, "nothing dropped while stalled");
    F.stalled = 0;
    from = n_out;
    ticks(1); /* the queue drains; this tick's frame goes out */
    ticks(200);
    for (i = from; i < n_out && out[i].type != GL_MSG_TELEMETRY; i++) {
    }
    /* The first frames are the ones queued before the stall filled the queue; the first one
     * queued after it reports the overrun, the one after that not. */
    {
        int saw_overrun = 0, cleared_after = 0;
        for (; i < n_out; i++) {
            if (out[i].type != GL_MSG_TELEMETRY) {
                continue;
            }
            if (status_of(&out[i]) & GL_ST_TX_OVERRUN) {
                saw_overrun = 1;
            } else if (saw_overrun) {
                cleared_after = 1;
                break;
            }
        }
        CHECK(saw_overrun && cleared_after, "overrun bit not reported once");
    }
    CHECK(host_dec.stats.lost_frames == gl_stats_of(&dev)->telemetry_dropped +
                                            gl_stats_of(&dev)->tx_dropped,
          "the host's lost count %u differs from the device's drops %u",
          host_dec.stats.lost_frames, gl_stats_of(&dev)->telemetry_dropped);
    /* And Hello is answered after all that. */
    hello(4);
    t = reply(4);
    CHECK(is_ack(t, GL_ACK_HELLO), "Hello not answered after a stall");
}

typedef struct bad_case {
    uint8_t type;
    uint8_t args[80];
    size_t n;
    int code;
    const char *word; /* the reason names this */
} bad_case;

static void test_malformed_fields(void)
{
    static const bad_case cases[] = {
        {GL_CMD_SET_MODE, {2, 1}, 2, GL_NACK_MALFORMED, "axis"},
        {GL_CMD_SET_MODE, {0, 5}, 2, GL_NACK_MALFORMED, "mode"},
        {GL_CMD_SET_MODE, {0}, 1, GL_NACK_MALFORMED, "SetMode"},
        {GL_CMD_SET_DEMAND, {1, 0, 0, 0, 0, 0, 0, 0}, 8, GL_NACK_MALFORMED, "SetDemand"},
        {GL_CMD_SET_GENERATOR, {0, 4}, 18, GL_NACK_MALFORMED, "generator kind"},
        {GL_CMD_GET_PARAM, {1, 1, 0}, 3, GL_NACK_MALFORMED, "trailing"},
        {GL_CMD_HEARTBEAT, {0}, 1, GL_NACK_MALFORMED, "Heartbeat"},
        {GL_CMD_START_SWEEP, {[35] = 2}, 36, GL_NACK_MALFORMED, "loop"},
        {GL_CMD_START_SWEEP, {3}, 35, GL_NACK_MALFORMED, "axis"},
        {GL_CMD_START_MULTISINE, {[37] = 2}, 38, GL_NACK_MALFORMED, "loop"},
        {GL_CMD_ABORT_SWEEP, {9}, 1, GL_NACK_MALFORMED, "axis"},
        {GL_CMD_CONFIGURE_CHANNEL, {1, 0, 65}, 3, GL_NACK_MALFORMED, "signal count"},
        {GL_CMD_CONFIGURE_CHANNEL, {1, 0, 1, 99}, 4, GL_NACK_MALFORMED, "signal"},
        {GL_CMD_CONFIGURE_CHANNEL, {1, 0, 2, 1, 1}, 5, GL_NACK_MALFORMED, "at most once"},
        {GL_CMD_CONFIGURE_CHANNEL, {0, 0, 1, 1}, 4, GL_NACK_OUT_OF_RANGE, "divider"},
        {GL_CMD_CONFIGURE_CHANNEL, {1, 0, 2, 1}, 4, GL_NACK_MALFORMED, "ConfigureChannel"},
        {GL_CMD_ESTOP, {2}, 1, GL_NACK_MALFORMED, "engage"},
        {GL_CMD_STABILIZATION, {7}, 1, GL_NACK_MALFORMED, "on"},
        {GL_CMD_BASE_MOTION, {2}, 1, GL_NACK_MALFORMED, "on"},
        {GL_CMD_SET_DISTURBANCE, {2}, 26, GL_NACK_MALFORMED, "axis"},
        {GL_CMD_SET_SHAPING, {0, 5}, 2, GL_NACK_MALFORMED, "filter count"},
        {GL_CMD_SET_SHAPING, {0, 1, 9}, 53, GL_NACK_MALFORMED, "filter kind"},
        {GL_CMD_SET_SHAPING, {0, 0, 2}, 28, GL_NACK_MALFORMED, "observer on"},
        {GL_CMD_SET_SHAPING, {0, 0, 0}, 27, GL_NACK_MALFORMED, "SetShaping"},
        {GL_CMD_GET_SHAPING, {2}, 1, GL_NACK_MALFORMED, "axis"},
        {GL_CMD_SET_CONTROLLER_SOS, {0, 13}, 2, GL_NACK_MALFORMED, "integral count"},
        {GL_CMD_SET_CONTROLLER_SOS, {0, 1, 0, 0}, 4, GL_NACK_MALFORMED, "SetControllerSos"},
        {GL_CMD_SET_CHAIN_SOS, {1, 9}, 2, GL_NACK_MALFORMED, "chain count"},
        {GL_CMD_GET_SOS, {0, 2}, 2, GL_NACK_MALFORMED, "which"},
        {GL_CMD_GET_SOS, {2, 0}, 2, GL_NACK_MALFORMED, "axis"},
        {0x40, {0}, 0, GL_NACK_UNKNOWN_COMMAND, "0x0040"},
        {GL_MSG_ACK, {0}, 0, GL_NACK_UNKNOWN_COMMAND, "unknown command"},
    };
    size_t i;
    uint32_t id = 1000;
    boot(1);
    hello(1);
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const bad_case *c = &cases[i];
        const sent *r;
        call(c->type, id, c->args, c->n);
        r = reply(id);
        CHECK(nack_code(r) == c->code && strstr(nack_reason(r), c->word) != NULL,
              "case %zu (type 0x%02x): code %d, reason \"%s\"", i, c->type, nack_code(r),
              nack_reason(r));
        id++;
    }
    /* Refused while decoding: not remembered (a corrected retry is a new command). */
    {
        const uint8_t ok[] = {0, GL_MODE_SPEED};
        call(GL_CMD_SET_MODE, 1000, ok, sizeof ok);
        CHECK(replies_to(1000) == 2 && is_ack(reply_from(index_of(reply(1000)) + 1, 1000),
                                              GL_ACK_NONE),
              "a malformed command was remembered");
    }
    /* A payload without a cmd_id cannot be answered. */
    {
        uint8_t wire[32];
        const uint8_t two[] = {1, 2};
        size_t before = n_out;
        size_t m = gl_frame_encode(2, GL_CMD_HEARTBEAT, host_seq++, two, 2, wire, sizeof wire);
        gl_rx_bytes(&dev, wire, m);
        gl_tick(&dev);
        for (i = before; i < n_out; i++) {
            CHECK(out[i].type != GL_MSG_ACK && out[i].type != GL_MSG_NACK,
                  "a frame without cmd_id answered");
        }
    }
    /* Value checks on the device. */
    {
        args a;
        gl_writer *w = args_begin(&a);
        gl_w_u8(w, 0);
        gl_w_f64(w, NAN);
        call_args(GL_CMD_SET_DEMAND, 2000, &a);
        CHECK(nack_code(reply(2000)) == GL_NACK_OUT_OF_RANGE &&
                  strstr(nack_reason(reply(2000)), "demand = NaN") != NULL,
              "NaN demand: %s", nack_reason(reply(2000)));
        w = args_begin(&a);
        gl_w_u8(w, 0);
        gl_w_u8(w, GL_GEN_SINE);
        gl_w_f64(w, 1.0);
        gl_w_f64(w, INFINITY);
        call_args(GL_CMD_SET_GENERATOR, 2001, &a);
        CHECK(nack_code(reply(2001)) == GL_NACK_OUT_OF_RANGE &&
                  strstr(nack_reason(reply(2001)), "b = inf") != NULL,
              "infinite generator frequency: %s", nack_reason(reply(2001)));
    }
}

static void test_unsupported_and_estop(void)
{
    args a;
    gl_writer *w;
    size_t i;
    const uint8_t speed[] = {0, GL_MODE_SPEED};
    const uint8_t off[] = {0, GL_MODE_OFF};
    const uint8_t track[] = {1, GL_MODE_TRACK};
    const uint8_t on[] = {1};
    const uint8_t release[] = {0};
    boot(1);
    hello(1);
    w = args_begin(&a);
    gl_w_u8(w, 0);
    gl_w_u8(w, 0);
    gl_w_f64(w, 1.0);
    gl_w_f64(w, 10.0);
    gl_w_f64(w, 0.0);
    call_args(GL_CMD_SET_DISTURBANCE, 2, &a);
    call(GL_CMD_BASE_MOTION, 3, on, 1);
    w = args_begin(&a);
    gl_w_f64(w, 0.0);
    gl_w_f64(w, 0.0);
    gl_w_f64(w, 0.0);
    gl_w_u32(w, 0);
    call_args(GL_CMD_SET_LINK_FAULTS, 4, &a);
    w = args_begin(&a);
    gl_w_u8(w, 0);
    gl_w_u8(w, 0);
    for (i = 0; i < 26; i++) { /* the observer block, off */
        gl_w_u8(w, 0);
    }
    call_args(GL_CMD_SET_SHAPING, 5, &a);
    call(GL_CMD_GET_SHAPING, 6, release, 1);
    call(GL_CMD_SET_MODE, 7, track, 2);
    for (i = 2; i <= 7; i++) {
        CHECK(nack_code(reply((uint32_t)i)) == GL_NACK_UNSUPPORTED, "command %zu: %d %s", i,
              nack_code(reply((uint32_t)i)), nack_reason(reply((uint32_t)i)));
    }
    CHECK(strstr(nack_reason(reply(2)), "only on the simulator") != NULL, "disturbance reason");
    CHECK(strstr(nack_reason(reply(7)), "tracker") != NULL, "track reason");

    call(GL_CMD_SET_MODE, 10, speed, 2);
    CHECK(is_ack(reply(10), GL_ACK_NONE) && F.mode[0] == GL_MODE_SPEED, "SetMode speed");
    call(GL_CMD_ESTOP, 11, on, 1);
    CHECK(is_ack(reply(11), GL_ACK_NONE), "EStop not acknowledged");
    i = event_from(index_of(reply(11)), GL_EV_ESTOP);
    CHECK(i < n_out && out[i].payload[1] == 1, "no EStop{1} event after the ACK");
    CHECK(F.estop_calls == 1 && F.mode[0] == GL_MODE_OFF && gl_estop_engaged(&dev),
          "e-stop hook");
    call(GL_CMD_SET_MODE, 12, speed, 2);
    CHECK(nack_code(reply(12)) == GL_NACK_NOT_ALLOWED &&
              strstr(nack_reason(reply(12)), "off only while the e-stop") != NULL,
          "SetMode under e-stop: %s", nack_reason(reply(12)));
    call(GL_CMD_SET_MODE, 13, off, 2);
    CHECK(is_ack(reply(13), GL_ACK_NONE), "SetMode off refused under e-stop");
    hello(14);
    CHECK(is_ack(reply(14), GL_ACK_HELLO), "Hello refused under e-stop");
    call(GL_CMD_ESTOP, 15, release, 1);
    i = event_from(index_of(reply(15)), GL_EV_ESTOP);
    CHECK(i < n_out && out[i].payload[1] == 0, "no EStop{0} event");
    call(GL_CMD_SET_MODE, 16, speed, 2);
    CHECK(is_ack(reply(16), GL_ACK_NONE), "SetMode after release");
    call(GL_CMD_STABILIZATION, 17, on, 1);
    CHECK(is_ack(reply(17), GL_ACK_NONE) && F.stab_calls == 1, "stabilization");

    /* Generator on an axis that is off: the firmware's refusal reaches the host. */
    w = args_begin(&a);
    gl_w_u8(w, 1);
    gl_w_u8(w, GL_GEN_STEP);
    gl_w_f64(w, 0.1);
    gl_w_f64(w, 0.0);
    call_args(GL_CMD_SET_GENERATOR, 18, &a);
    CHECK(nack_code(reply(18)) == GL_NACK_NOT_ALLOWED &&
              strstr(nack_reason(reply(18)), "the axis is off") != NULL,
          "generator on an axis that is off");
    /* Excitations without the hook. */
    boot(0);
    hello(1);
    w = args_begin(&a);
    gl_w_u8(w, 0);
    gl_w_f64(w, 10.0);
    gl_w_f64(w, 20.0);
    gl_w_f64(w, 5.0);
    gl_w_u16(w, 5);
    gl_w_f64(w, 1.0);
    gl_w_u8(w, 0);
    call_args(GL_CMD_START_SWEEP, 2, &a);
    CHECK(nack_code(reply(2)) == GL_NACK_UNSUPPORTED, "StartSweep without the hook");
}

static void test_parameters(void)
{
    const sent *r;
    size_t i;
    const uint16_t kp = GL_PARAM_ID(GL_TRAVERSE, GL_P_KP);
    const uint16_t lo = GL_PARAM_ID(GL_ELEVATION, GL_P_ORA_LOW_HZ);
    const uint16_t hi = GL_PARAM_ID(GL_ELEVATION, GL_P_ORA_HIGH_HZ);
    const uint16_t pmin = GL_PARAM_ID(GL_TRAVERSE, GL_P_POSITION_MIN);
    const uint16_t pmax = GL_PARAM_ID(GL_TRAVERSE, GL_P_POSITION_MAX);
    const uint16_t lambda = GL_PARAM_ID(GL_TRAVERSE, GL_P_LAMBDA);
    const uint8_t unknown[] = {0x00, 0x03};
    boot(1);
    CHECK(gl_param_init(&dev, kp, 0.7) == 0 && gl_param_init(&dev, kp, 11.0) == GL_NACK_OUT_OF_RANGE,
          "gl_param_init");
    hello(1);
    call(GL_CMD_GET_ALL_PARAMS, 2, NULL, 0);
    r = reply(2);
    CHECK(is_ack(r, GL_ACK_PARAMS) && r->payload[5] == GL_PARAM_COUNT, "GetAllParams count");
    for (i = 0; r != NULL && i < GL_PARAM_COUNT; i++) {
        uint16_t id = gl_get_u16(r->payload + 6 + 10 * i);
        double v = gl_get_f64(r->payload + 8 + 10 * i);
        CHECK(id == GL_PARAM_ID(i / GL_AXIS_PARAMS, i % GL_AXIS_PARAMS), "param %zu id 0x%04x",
              i, id);
        CHECK(v == (id == kp ? 0.7 : gl_param_default(id)), "param 0x%04x = %g", id, v);
    }
    call(GL_CMD_GET_PARAM, 3, unknown, 2);
    CHECK(nack_code(reply(3)) == GL_NACK_UNKNOWN_PARAM &&
              strcmp(nack_reason(reply(3)), "no parameter with id 0x0300") == 0,
          "unknown parameter: %s", nack_reason(reply(3)));
    set_param(4, kp, 12.0);
    CHECK(nack_code(reply(4)) == GL_NACK_OUT_OF_RANGE &&
              strcmp(nack_reason(reply(4)),
                     "invalid traverse.kp = 12: allowed a finite number in [0, 10] Nm/(rad/s)") ==
                  0,
          "kp = 12: %s", nack_reason(reply(4)));
    set_param(5, GL_PARAM_ID(GL_ELEVATION, GL_P_APPROXIMATION_ORDER), 5.5);
    CHECK(nack_code(reply(5)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(5)), "an integer in [1, 20]") != NULL,
          "order 5.5: %s", nack_reason(reply(5)));
    set_param(6, kp, 0.6395);
    CHECK(ack_param_value(reply(6)) == 0.6395 && gl_param(&dev, kp) == 0.6395,
          "ACK Param with the value held");
    /* Conflicts. */
    set_param(7, hi, 50.0);
    set_param(8, lo, 60.0);
    CHECK(ack_param_value(reply(7)) == 50.0, "ora_high_hz 50");
    CHECK(nack_code(reply(8)) == GL_NACK_CONFLICT &&
              strstr(nack_reason(reply(8)), "elevation.ora_high_hz = 50") != NULL,
          "ora_low_hz 60 over ora_high_hz 50: %s", nack_reason(reply(8)));
    set_param(9, pmax, 0.5);
    set_param(10, pmin, 1.0);
    CHECK(nack_code(reply(10)) == GL_NACK_CONFLICT, "position_min 1 over position_max 0.5");
    set_param(11, pmin, 0.5);
    CHECK(nack_code(reply(11)) == GL_NACK_CONFLICT, "position_min equal to position_max");
    /* The firmware's own refusal; the value stays. */
    F.refuse_param = GL_PARAM_ID(GL_TRAVERSE, GL_P_SPEED_FEEDFORWARD);
    set_param(12, F.refuse_param, 0.5);
    CHECK(nack_code(reply(12)) == GL_NACK_CONFLICT &&
              strcmp(nack_reason(reply(12)), "the firmware refuses this one") == 0 &&
              gl_param(&dev, F.refuse_param) == 1.0,
          "hook refusal");
    /* A realization parameter marks the sections stale (status bit 7) until an upload. */
    {
        const uint8_t sig[] = {1};
        args a;
        gl_writer *w;
        configure(13, 1, sig, 1);
        CHECK(!(status_of(last_telemetry()) & GL_ST_SECTIONS_STALE), "stale at boot");
        set_param(14, lambda, -1.0); /* unchanged: not stale */
        CHECK(!(status_of(last_telemetry()) & GL_ST_SECTIONS_STALE), "stale without a change");
        set_param(15, lambda, -0.9);
        CHECK(status_of(last_telemetry()) & GL_ST_SECTIONS_STALE, "not stale after lambda");
        /* The elevation's ORA band changed above (ora_high_hz 50): stale too. */
        CHECK(status_of(last_telemetry()) & GL_ST_AXIS(GL_ELEVATION, GL_ST_SECTIONS_STALE),
              "elevation not stale after ora_high_hz");
        w = args_begin(&a);
        gl_w_u8(w, GL_TRAVERSE);
        gl_w_u8(w, 1);
        gl_w_f64(w, 0.0005);
        gl_w_f64(w, 0.0005);
        gl_w_f64(w, 0.0);
        gl_w_f64(w, -1.0);
        gl_w_f64(w, 0.0);
        gl_w_u8(w, 0);
        call_args(GL_CMD_SET_CONTROLLER_SOS, 16, &a);
        CHECK(is_ack(reply(16), GL_ACK_SOS), "upload refused: %s", nack_reason(reply(16)));
        CHECK(!(status_of(last_telemetry()) & GL_ST_SECTIONS_STALE), "stale after the upload");
        CHECK(status_of(last_telemetry()) & GL_ST_AXIS(GL_ELEVATION, GL_ST_SECTIONS_STALE),
              "the traverse upload cleared the elevation's flag");
    }
}

static void put_rows(gl_writer *w, size_t n, const double (*rows)[5])
{
    size_t i, j;
    gl_w_u8(w, (uint8_t)n);
    for (i = 0; i < n; i++) {
        for (j = 0; j < 5; j++) {
            gl_w_f64(w, rows[i][j]);
        }
    }
}

/* Whether the ACK Sos at s carries exactly the rows (which 0: a then b; 1: a). */
static int sos_is(const sent *s, uint8_t axis, uint8_t which, size_t na, const double (*a)[5],
                  size_t nb, const double (*b)[5])
{
    uint8_t want[GL_MAX_PAYLOAD];
    gl_writer w;
    if (!is_ack(s, GL_ACK_SOS)) {
        return 0;
    }
    /* What the unit stores: the coefficients as gl_real (rounded in a float build). */
    double ra[GL_MAX_SECTIONS][5], rb[GL_MAX_SECTIONS][5];
    size_t i, j;
    for (i = 0; i < na || i < nb; i++) {
        for (j = 0; j < 5; j++) {
            if (i < na) {
                ra[i][j] = (double)(gl_real)a[i][j];
            }
            if (i < nb) {
                rb[i][j] = (double)(gl_real)b[i][j];
            }
        }
    }
    gl_w_init(&w, want, sizeof want);
    gl_put_ack_sos(&w, gl_get_u32(s->payload), axis, which, na, na ? &ra[0][0] : NULL, nb,
                   nb ? &rb[0][0] : NULL);
    return w.len == s->len && memcmp(want, s->payload, w.len) == 0;
}

static void test_sections(void)
{
    static const double integral[2][5] = {{0.0005, 0.0005, 0.0, -1.0, 0.0},
                                          {0.7, -0.6, 0.0, -0.95, 0.0}};
    static const double derivative[1][5] = {{0.5, -0.5, 0.0, -0.2, 0.0}};
    static const double chain[1][5] = {{0.95, -1.8, 0.9, -1.8, 0.85}};
    static const double unstable[1][5] = {{1.0, 0.0, 0.0, 0.0, 1.2}};
    static const double two_integrators[2][5] = {{1.0, 0.0, 0.0, -1.0, 0.0},
                                                 {1.0, 0.0, 0.0, -1.0, 0.0}};
    static const double boot_integral[1][5] = {{0.0005, 0.0005, 0.0, -1.0, 0.0}};
    args a;
    gl_writer *w;
    const uint8_t get0[] = {GL_ELEVATION, 0};
    const uint8_t get1[] = {GL_ELEVATION, 1};
    uint8_t wire[GL_MAX_ENCODED];
    size_t m;
    boot(1);
    hello(1);
    call(GL_CMD_GET_SOS, 2, get0, 2);
    CHECK(sos_is(reply(2), GL_ELEVATION, 0, 1, boot_integral, 0, NULL),
          "boot sections: one Tustin integrator");
    call(GL_CMD_GET_SOS, 3, get1, 2);
    CHECK(sos_is(reply(3), GL_ELEVATION, 1, 0, NULL, 0, NULL), "boot chain: empty");

    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    put_rows(w, 2, integral);
    put_rows(w, 1, derivative);
    m = frame_of(2, GL_CMD_SET_CONTROLLER_SOS, 4, a.b, w->len, wire);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    CHECK(sos_is(reply(4), GL_ELEVATION, 0, 2, integral, 1, derivative),
          "ACK Sos of the upload: %s", nack_reason(reply(4)));
    /* A retried upload: the same ACK, rebuilt from the sections in force. */
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    CHECK(replies_to(4) == 2 &&
              sos_is(reply_from(index_of(reply(4)) + 1, 4), GL_ELEVATION, 0, 2, integral, 1,
                     derivative),
          "retried upload");
    call(GL_CMD_GET_SOS, 5, get0, 2);
    CHECK(sos_is(reply(5), GL_ELEVATION, 0, 2, integral, 1, derivative), "GetSos controller");

    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    put_rows(w, 1, chain);
    call_args(GL_CMD_SET_CHAIN_SOS, 6, &a);
    CHECK(sos_is(reply(6), GL_ELEVATION, 1, 1, chain, 0, NULL), "ACK Sos of the chain");
    call(GL_CMD_GET_SOS, 7, get1, 2);
    CHECK(sos_is(reply(7), GL_ELEVATION, 1, 1, chain, 0, NULL), "GetSos chain");

    /* Refusals name the cascade, the section and the coefficient; nothing changes. */
    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    put_rows(w, 1, unstable);
    put_rows(w, 0, NULL);
    call_args(GL_CMD_SET_CONTROLLER_SOS, 8, &a);
    CHECK(nack_code(reply(8)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(8)), "invalid integral section 1 a2 = 1.2: allowed") != NULL,
          "unstable integral: %s", nack_reason(reply(8)));
    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    put_rows(w, 0, NULL);
    put_rows(w, 0, NULL);
    call_args(GL_CMD_SET_CONTROLLER_SOS, 9, &a);
    CHECK(nack_code(reply(9)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(9)), "integral sections = 0") != NULL,
          "no integral section: %s", nack_reason(reply(9)));
    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    put_rows(w, 2, two_integrators);
    put_rows(w, 0, NULL);
    call_args(GL_CMD_SET_CONTROLLER_SOS, 10, &a);
    CHECK(nack_code(reply(10)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(10)), "integral section 2") != NULL,
          "two integrators: %s", nack_reason(reply(10)));
    w = args_begin(&a);
    gl_w_u8(w, GL_ELEVATION);
    put_rows(w, 1, boot_integral); /* a pole at z = 1 is not allowed in a chain */
    call_args(GL_CMD_SET_CHAIN_SOS, 11, &a);
    CHECK(nack_code(reply(11)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(11)), "chain section 1") != NULL,
          "integrator in the chain: %s", nack_reason(reply(11)));
    call(GL_CMD_GET_SOS, 12, get0, 2);
    CHECK(sos_is(reply(12), GL_ELEVATION, 0, 2, integral, 1, derivative),
          "a refused upload changed the sections");
    call(GL_CMD_GET_SOS, 13, get1, 2);
    CHECK(sos_is(reply(13), GL_ELEVATION, 1, 1, chain, 0, NULL), "a refused chain changed it");
}

static int sweep_bit_set(void)
{
    return (status_of(last_telemetry()) & GL_ST_SWEEP_ACTIVE) != 0;
}

static void sweep_args(args *a, uint8_t axis, double start, double end, double step,
                       uint16_t cycles, double amplitude, uint8_t loop)
{
    gl_writer *w = args_begin(a);
    gl_w_u8(w, axis);
    gl_w_f64(w, start);
    gl_w_f64(w, end);
    gl_w_f64(w, step);
    gl_w_u16(w, cycles);
    gl_w_f64(w, amplitude);
    gl_w_u8(w, loop);
}

static void test_excitations(void)
{
    args a;
    gl_writer *w;
    size_t i, ack_at;
    uint64_t total = 0;
    uint32_t steps = 0;
    gl_sweep_plan plan = {10.0, 20.0, 5.0, 5, 1.0};
    gl_dsp_error err;
    const uint8_t sig[] = {64};
    const uint8_t axis0[] = {0};
    const uint8_t off[] = {0, GL_MODE_OFF};
    const uint8_t speed[] = {0, GL_MODE_SPEED};
    boot(1);
    hello(1);
    configure(2, 1, sig, 1);
    CHECK(gl_sweep_check(&plan, &err, &total, &steps) == GL_DSP_OK && steps == 3,
          "the test plan");

    sweep_args(&a, 0, 10.0, 20.0, 5.0, 5, 1.0, GL_LOOP_OPEN_TORQUE);
    call_args(GL_CMD_START_SWEEP, 3, &a);
    CHECK(is_ack(reply(3), GL_ACK_VALUE) &&
              gl_get_f64(reply(3)->payload + 5) == (double)total * 1e-3,
          "StartSweep ACK with the duration: %s", nack_reason(reply(3)));
    CHECK(F.starts == 1 && F.mode[0] == GL_MODE_TORQUE, "start hook");
    ack_at = reply(3) != NULL ? index_of(reply(3)) : 0;
    i = event_from(ack_at, GL_EV_SWEEP_PROGRESS);
    CHECK(i < n_out && out[i].payload[1] == 0 && gl_get_u16(out[i].payload + 2) == 0 &&
              gl_get_u16(out[i].payload + 4) == 3 && gl_get_f32(out[i].payload + 6) == 10.0f,
          "SweepProgress{0, 3, 10 Hz} after the ACK");
    CHECK(F.last_in.excitation[0].playing && F.last_in.excitation[0].loop == 0,
          "the control step does not see the sweep");
    CHECK(status_of(last_telemetry()) & GL_ST_SWEEP_ACTIVE, "sweep bit clear");
    CHECK(gl_get_u16(last_telemetry()->payload + 9) == 1000, "sweep_frequency 10 Hz");

    call_args(GL_CMD_START_SWEEP, 4, &a);
    CHECK(nack_code(reply(4)) == GL_NACK_BUSY, "second sweep not Busy");
    call(GL_CMD_SET_MODE, 5, speed, 2);
    CHECK(nack_code(reply(5)) == GL_NACK_BUSY, "mode change during a sweep not Busy");
    {
        const uint8_t torque[] = {0, GL_MODE_TORQUE};
        call(GL_CMD_SET_MODE, 50, torque, 2);
        CHECK(is_ack(reply(50), GL_ACK_NONE) && sweep_bit_set(),
              "the sweep's own mode refused or ended it");
    }
    call(GL_CMD_ABORT_SWEEP, 6, axis0, 1);
    CHECK(is_ack(reply(6), GL_ACK_NONE), "AbortSweep");
    i = event_from(index_of(reply(6)), GL_EV_SWEEP_DONE);
    CHECK(i < n_out && out[i].payload[2] == 0, "SweepDone{aborted}");
    CHECK(F.stops == 1 && F.last_stop_completed == 0, "stop hook after abort");
    CHECK(!(status_of(last_telemetry()) & GL_ST_SWEEP_ACTIVE), "sweep bit after abort");

    /* A whole sweep: every step announced, then SweepDone{completed}. */
    call_args(GL_CMD_START_SWEEP, 7, &a);
    ticks_connected((int)total + 5);
    CHECK(count_events(GL_EV_SWEEP_PROGRESS) == 1 + 3, "%d progress events",
          count_events(GL_EV_SWEEP_PROGRESS));
    i = event_from(index_of(reply(7)), GL_EV_SWEEP_DONE);
    CHECK(i < n_out && out[i].payload[2] == 1, "SweepDone{completed}");
    CHECK(F.stops == 2 && F.last_stop_completed == 1, "stop hook after completion");

    /* A refused plan names its field. */
    sweep_args(&a, 0, 10.0, 20.0, 5.0, 0, 1.0, GL_LOOP_OPEN_TORQUE);
    call_args(GL_CMD_START_SWEEP, 8, &a);
    CHECK(nack_code(reply(8)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(8)), "cycles") != NULL,
          "cycles 0: %s", nack_reason(reply(8)));

    /* The watchdog and the e-stop end a sweep. */
    sweep_args(&a, 1, 10.0, 20.0, 5.0, 5, 1.0, GL_LOOP_CLOSED_SPEED);
    call_args(GL_CMD_START_SWEEP, 9, &a);
    CHECK(is_ack(reply(9), GL_ACK_VALUE), "closed-loop sweep");
    {
        const uint8_t engage[] = {1};
        size_t from = n_out;
        call(GL_CMD_ESTOP, 10, engage, 1);
        i = event_from(from, GL_EV_SWEEP_DONE);
        CHECK(i < n_out && out[i].payload[1] == 1 && out[i].payload[2] == 0,
              "e-stop did not abort the sweep");
        CHECK(event_from(from, GL_EV_ESTOP) < i, "EStop event after SweepDone");
        sweep_args(&a, 1, 10.0, 20.0, 5.0, 5, 1.0, GL_LOOP_CLOSED_SPEED);
        call_args(GL_CMD_START_SWEEP, 11, &a);
        CHECK(nack_code(reply(11)) == GL_NACK_NOT_ALLOWED, "sweep under e-stop");
    }
    boot(1);
    hello(1);
    sweep_args(&a, 0, 10.0, 20.0, 5.0, 5, 1.0, GL_LOOP_OPEN_TORQUE);
    call_args(GL_CMD_START_SWEEP, 2, &a);
    ticks(300);
    CHECK(F.trips == 1 && count_events(GL_EV_SWEEP_DONE) == 1, "watchdog did not end it");
    /* Mode off ends a sweep too. */
    call_args(GL_CMD_START_SWEEP, 3, &a);
    call(GL_CMD_SET_MODE, 4, off, 2);
    CHECK(is_ack(reply(4), GL_ACK_NONE) && count_events(GL_EV_SWEEP_DONE) == 2,
          "mode off during a sweep");

    /* A multisine: prepared in the background, one event per period. */
    configure(52, 1, sig, 1);
    w = args_begin(&a);
    gl_w_u8(w, 0);
    gl_w_f64(w, 10.0);
    gl_w_f64(w, 50.0);
    gl_w_f64(w, 5.0);
    gl_w_f64(w, 2.0);
    gl_w_u16(w, 2);
    gl_w_u16(w, 1);
    gl_w_u8(w, GL_LOOP_OPEN_TORQUE);
    call_args(GL_CMD_START_MULTISINE, 5, &a);
    CHECK(is_ack(reply(5), GL_ACK_VALUE) && gl_get_f64(reply(5)->payload + 5) == 0.6,
          "StartMultisine: %s", nack_reason(reply(5)));
    /* Status bit 5 stays clear while the period is prepared (ticks in between, as on a unit
     * whose main loop prepares it), and is set from the frame of the tick that plays sample
     * 0 on: the host takes that frame as sample 0 (session::sweeps). */
    {
        int prep_ticks = 0, bit_early = 0, played_early = 0;
        const sent *first;
        size_t from;
        CHECK(!sweep_bit_set() && !F.last_in.excitation[0].playing &&
                  F.last_in.excitation[0].active,
              "the StartMultisine tick: bit 5 %d, playing %u, active %u", sweep_bit_set(),
              F.last_in.excitation[0].playing, F.last_in.excitation[0].active);
        /* Busy meanwhile, in one sentence */
        call_args(GL_CMD_START_MULTISINE, 51, &a);
        CHECK(nack_code(reply(51)) == GL_NACK_BUSY &&
                  strcmp(nack_reason(reply(51)),
                         "a sweep already runs on this axis: abort it first") == 0,
              "a start while the first is prepared: %s", nack_reason(reply(51)));
        bit_early |= sweep_bit_set();
        while (gl_idle(&dev, 500)) {
            gl_tick(&dev);
            prep_ticks++;
            bit_early |= sweep_bit_set();
            played_early |= F.last_in.excitation[0].playing;
        }
        CHECK(prep_ticks >= 2, "the preparation took %d ticks: not a test of the wait",
              prep_ticks);
        CHECK(!bit_early && !played_early, "bit 5 %d or a sample %d before sample 0", bit_early,
              played_early);
        from = n_out;
        gl_tick(&dev);
        first = last_telemetry();
        CHECK(first != NULL && index_of(first) >= from && sweep_bit_set(),
              "no frame with bit 5 in the tick of sample 0");
        CHECK(F.last_in.excitation[0].playing &&
                  F.last_in.excitation[0].value ==
                      gl_multisine_value_at(&dev.axis[0].ex, 0) &&
                  F.last_in.excitation[0].value != 0.0,
              "the first frame with bit 5 is not sample 0's: %g vs %g",
              F.last_in.excitation[0].value, gl_multisine_value_at(&dev.axis[0].ex, 0));
        i = event_from(from, GL_EV_MULTISINE_PROGRESS);
        CHECK(i < index_of(first) && gl_get_u16(out[i].payload + 2) == 0,
              "MultisineProgress{0} in the tick of sample 0");
        CHECK(gl_get_u16(first->payload + 9) == 500, "sweep_frequency of sample 0: %u",
              gl_get_u16(first->payload + 9));
    }
    /* The other axis meanwhile: the one store is taken, said in one sentence. */
    a.b[0] = GL_ELEVATION;
    call_args(GL_CMD_START_MULTISINE, 53, &a);
    a.b[0] = GL_TRAVERSE;
    CHECK(nack_code(reply(53)) == GL_NACK_BUSY &&
              strcmp(nack_reason(reply(53)),
                     "the other axis's multisine holds the unit's multisine store (one at a "
                     "time): abort it first") == 0,
          "a multisine on the other axis: %s", nack_reason(reply(53)));
    ticks_connected(600);
    CHECK(count_events(GL_EV_MULTISINE_PROGRESS) == 3, "%d period events",
          count_events(GL_EV_MULTISINE_PROGRESS));
    i = event_from(0, GL_EV_MULTISINE_PROGRESS);
    CHECK(i < n_out && gl_get_u16(out[i].payload + 2) == 0 &&
              gl_get_u16(out[i].payload + 4) == 3 && gl_get_u16(out[i].payload + 6) == 1,
          "MultisineProgress{0, 3, 1}");
    CHECK(count_events(GL_EV_SWEEP_DONE) == 3, "multisine end");
    w = args_begin(&a);
    gl_w_u8(w, 0);
    gl_w_f64(w, 10.0);
    gl_w_f64(w, 50.0);
    gl_w_f64(w, 0.3);
    gl_w_f64(w, 2.0);
    gl_w_u16(w, 2);
    gl_w_u16(w, 1);
    gl_w_u8(w, GL_LOOP_OPEN_TORQUE);
    call_args(GL_CMD_START_MULTISINE, 6, &a);
    CHECK(nack_code(reply(6)) == GL_NACK_OUT_OF_RANGE &&
              strstr(nack_reason(reply(6)), "invalid step_hz = 0.3") != NULL,
          "multisine step 0.3: %s", nack_reason(reply(6)));
}

static void test_resync(void)
{
    uint8_t wire[GL_MAX_ENCODED];
    uint8_t junk[300];
    size_t m, i;
    const gl_decoder_stats *st;
    boot(1);
    hello(1);
    /* Garbage between frames, ended by a delimiter. */
    for (i = 0; i < sizeof junk; i++) {
        junk[i] = (uint8_t)(i * 37 + 11);
    }
    junk[sizeof junk - 1] = 0;
    gl_rx_bytes(&dev, junk, 150); /* at most what a line brings in a tick or two */
    gl_tick(&dev);
    gl_rx_bytes(&dev, junk + 150, sizeof junk - 150);
    gl_tick(&dev);
    /* A frame with a damaged CRC byte: refused, counted, not answered. */
    m = frame_of(2, GL_CMD_HEARTBEAT, 2, NULL, 0, wire);
    wire[m - 2] ^= 0x01;
    if (wire[m - 2] == 0) {
        wire[m - 2] = 0x55;
    }
    gl_rx_bytes(&dev, wire, m);
    /* Idle fill, then a good frame. */
    gl_rx_bytes(&dev, (const uint8_t *)"\0\0\0", 3);
    m = frame_of(2, GL_CMD_HEARTBEAT, 3, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    /* Garbage glued to the front of a frame costs that frame only. */
    junk[5] = 0x80; /* no 0x00 in the first 20 */
    gl_rx_bytes(&dev, junk, 20);
    m = frame_of(2, GL_CMD_HEARTBEAT, 4, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    m = frame_of(2, GL_CMD_HEARTBEAT, 5, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    /* A version-3 frame is dropped and counted. */
    m = frame_of(3, GL_CMD_HEARTBEAT, 6, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    m = frame_of(1, GL_CMD_HEARTBEAT, 7, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    CHECK(replies_to(2) == 0 && replies_to(4) == 0 && replies_to(6) == 0, "damaged answered");
    CHECK(is_ack(reply(3), GL_ACK_NONE) && is_ack(reply(5), GL_ACK_NONE) &&
              is_ack(reply(7), GL_ACK_NONE),
          "good frames after garbage not answered");
    CHECK(reply(7) != NULL && reply(7)->version == 1, "version 1 frame answered in %u",
          reply(7) != NULL ? reply(7)->version : 0);
    st = gl_rx_stats(&dev);
    CHECK(st->crc_errors + st->framing_errors >= 3 && st->version_errors == 1,
          "counters: crc %u framing %u version %u", st->crc_errors, st->framing_errors,
          st->version_errors);
    /* An over-long block is a framing error and the next frame is fine. */
    memset(junk, 0x41, sizeof junk);
    for (i = 0; i < 5; i++) {
        gl_rx_bytes(&dev, junk, sizeof junk);
        gl_tick(&dev);
    }
    gl_rx_bytes(&dev, (const uint8_t *)"\0", 1);
    m = frame_of(2, GL_CMD_HELLO, 8, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    CHECK(is_ack(reply(8), GL_ACK_HELLO), "Hello after an over-long block");
    /* A flood beyond the receive ring is counted, never corrupts what was accepted. */
    for (i = 0; i < 3; i++) {
        gl_rx_bytes(&dev, junk, sizeof junk);
    }
    CHECK(dev.rx_overflows > 0, "ring overflow not counted");
    gl_tick(&dev);
    gl_rx_bytes(&dev, (const uint8_t *)"\0", 1);
    m = frame_of(2, GL_CMD_HEARTBEAT, 9, NULL, 0, wire);
    gl_rx_bytes(&dev, wire, m);
    gl_tick(&dev);
    CHECK(is_ack(reply(9), GL_ACK_NONE), "no resync after a flood");
}

int main(void)
{
    test_hello_and_versions();
    test_retries();
    test_watchdog();
    test_budget_and_telemetry();
    test_output_stalls();
    test_malformed_fields();
    test_unsupported_and_estop();
    test_parameters();
    test_sections();
    test_excitations();
    test_resync();
    if (failures > 0) {
        fprintf(stderr, "device_test: FAILED %d of %d checks\n", failures, checks);
        return 1;
    }
    printf("device_test: all %d checks passed\n", checks);
    return 0;
}
