/*
 * protocol_test.c — the kit's wire layer against the host's own computation: every protocol
 * record of test/golden/vectors.txt (crc, cobs, frame, command, bad_command, device, sample,
 * budget, param; format in test/golden/FORMAT.md), byte for byte. The vectors are written by
 * the Rust host (tests/integration/device_kit_golden.rs), so the two implementations of
 * docs/protocol.md cannot drift apart. A missing file, an unreadable record or a protocol
 * kind with no record fails the test. Usage: protocol_test [vectors.txt]
 */
#include "gimbal_link.h"
#include "golden.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static long failures;

static void failf(const golden_rec *r, const char *what)
{
    failures++;
    if (failures <= 40) {
        fprintf(stderr, "vectors.txt:%ld: %s: %s%s%s\n", r->line, r->kind, what,
                golden_error(r)[0] ? " — " : "", golden_error(r));
    }
}

static int same_bytes(const uint8_t *a, size_t na, const uint8_t *b, size_t nb)
{
    return na == nb && (na == 0 || memcmp(a, b, na) == 0);
}

static int same_f64(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

static void hexdump(const char *label, const uint8_t *p, size_t n)
{
    size_t i;
    fprintf(stderr, "    %s:", label);
    for (i = 0; i < n && i < 64; i++) {
        fprintf(stderr, "%02x", p[i]);
    }
    fprintf(stderr, "%s\n", n > 64 ? "…" : "");
}

/* Feeds a whole wire frame to a fresh decoder; 1 with the frame when exactly one came out. */
static int decode_wire(gl_decoder *d, const uint8_t *wire, size_t n, gl_frame *f)
{
    static uint8_t buf[GL_MAX_ENCODED];
    size_t i;
    int frames = 0;
    gl_decoder_init(d, buf, sizeof buf);
    for (i = 0; i < n; i++) {
        if (gl_decoder_push(d, wire[i], f)) {
            frames++;
        }
    }
    return frames == 1;
}

/* ---- framing --------------------------------------------------------------------------- */

static uint8_t A[8192], B[8192], C[8192], D[8192];

static void check_crc(golden_rec *r)
{
    size_t n;
    int64_t want;
    if (!golden_hex(r, "data", A, sizeof A, &n) || !golden_int(r, "crc", &want)) {
        failf(r, "unreadable");
        return;
    }
    if (gl_crc32(A, n) != (uint32_t)want) {
        failf(r, "CRC differs");
    }
}

static void check_cobs(golden_rec *r)
{
    size_t nb, nw, m, back;
    if (!golden_hex(r, "body", A, sizeof A, &nb) || !golden_hex(r, "wire", B, sizeof B, &nw)) {
        failf(r, "unreadable");
        return;
    }
    m = gl_cobs_encode(A, nb, C);
    C[m++] = 0;
    if (!same_bytes(C, m, B, nw)) {
        failf(r, "encoding differs");
        hexdump("kit ", C, m);
        hexdump("host", B, nw);
        return;
    }
    memcpy(C, B, nw);
    if (nw == 0 || gl_cobs_decode(C, nw - 1, &back) != 0 || !same_bytes(C, back, A, nb)) {
        failf(r, "decoding differs");
    }
}

static void check_frame(golden_rec *r)
{
    int64_t version, type, seq;
    size_t np, nw, m;
    gl_decoder d;
    gl_frame f;
    if (!golden_int(r, "version", &version) || !golden_int(r, "type", &type) ||
        !golden_int(r, "seq", &seq) || !golden_hex(r, "payload", A, sizeof A, &np) ||
        !golden_hex(r, "wire", B, sizeof B, &nw)) {
        failf(r, "unreadable");
        return;
    }
    m = gl_frame_encode((uint8_t)version, (uint8_t)type, (uint16_t)seq, A, np, C, sizeof C);
    if (!same_bytes(C, m, B, nw)) {
        failf(r, "encoding differs");
        hexdump("kit ", C, m);
        hexdump("host", B, nw);
        return;
    }
    /* The same frame built in place, as the kit's transmit queue builds it. */
    memset(C, 0xAA, sizeof C);
    memcpy(C + GL_FRAME_INPLACE_OFFSET, A, np);
    m = gl_frame_encode((uint8_t)version, (uint8_t)type, (uint16_t)seq,
                        C + GL_FRAME_INPLACE_OFFSET, np, C, sizeof C);
    if (!same_bytes(C, m, B, nw)) {
        failf(r, "in-place encoding differs");
        return;
    }
    if (!decode_wire(&d, B, nw, &f) || f.version != version || f.type != type ||
        f.seq != seq || !same_bytes(f.payload, f.len, A, np)) {
        failf(r, "decoding differs");
    }
}

/* ---- commands -------------------------------------------------------------------------- */

static int want_int(golden_rec *r, const char *key, int64_t have)
{
    int64_t want;
    if (!golden_int(r, key, &want)) {
        return 0;
    }
    if (want != have) {
        snprintf(r->error, sizeof r->error, "%s: kit %lld, host %lld", key, (long long)have,
                 (long long)want);
        return 0;
    }
    return 1;
}

static int want_f64(golden_rec *r, const char *key, double have)
{
    double want;
    char a[17], b[17];
    if (!golden_f64(r, key, &want)) {
        return 0;
    }
    if (!same_f64(want, have)) {
        snprintf(r->error, sizeof r->error, "%s: kit f:%s, host f:%s", key, golden_bits(have, a),
                 golden_bits(want, b));
        return 0;
    }
    return 1;
}

static int want_sections(golden_rec *r, const char *key, const gl_wire_sections *s)
{
    static double want[5 * 64];
    size_t n, k;
    if (!golden_list(r, key, want, sizeof want / sizeof want[0], &n)) {
        return 0;
    }
    if (n != 5u * s->n) {
        snprintf(r->error, sizeof r->error, "%s: kit %u sections, host %zu values", key,
                 (unsigned)s->n, n);
        return 0;
    }
    for (k = 0; k < s->n; k++) {
        double c[5];
        unsigned j;
        gl_wire_section(s, (unsigned)k, c);
        for (j = 0; j < 5; j++) {
            if (!same_f64(c[j], want[5 * k + j])) {
                snprintf(r->error, sizeof r->error, "%s: section %zu value %u differs", key,
                         k + 1, j);
                return 0;
            }
        }
    }
    return 1;
}

static int want_ids(golden_rec *r, const char *key, const uint8_t *ids, size_t n)
{
    int64_t want[GL_MAX_SIGNALS + 1];
    size_t m, i;
    if (!golden_ints(r, key, want, GL_MAX_SIGNALS + 1, &m)) {
        return 0;
    }
    if (m != n) {
        snprintf(r->error, sizeof r->error, "%s: kit %zu ids, host %zu", key, n, m);
        return 0;
    }
    for (i = 0; i < n; i++) {
        if (want[i] != ids[i]) {
            snprintf(r->error, sizeof r->error, "%s: id %zu differs", key, i);
            return 0;
        }
    }
    return 1;
}

/* "K:f:…:f:…:f:…,…" against the decoded filters. */
static int want_filters(golden_rec *r, const gl_command *c)
{
    const char *v = golden_get(r, "filters");
    unsigned i = 0;
    if (v == NULL) {
        snprintf(r->error, sizeof r->error, "filters missing");
        return 0;
    }
    while (*v != '\0') {
        const gl_shaping_filter *f;
        unsigned j;
        char *end;
        long kind = strtol(v, &end, 10);
        if (i >= c->u.set_shaping.n || end == v || *end != ':') {
            snprintf(r->error, sizeof r->error, "filter %u: count or kind differs", i + 1);
            return 0;
        }
        f = &c->u.set_shaping.filter[i];
        if (kind != f->kind) {
            snprintf(r->error, sizeof r->error, "filter %u: kind differs", i + 1);
            return 0;
        }
        v = end + 1;
        for (j = 0; j < 3; j++) {
            uint64_t bits = 0;
            double p;
            int h;
            if (v[0] != 'f' || v[1] != ':') {
                snprintf(r->error, sizeof r->error, "filter %u: bad parameter", i + 1);
                return 0;
            }
            v += 2;
            for (h = 0; h < 16; h++, v++) {
                char ch = *v;
                bits = (bits << 4) |
                       (uint64_t)(ch <= '9' ? ch - '0' : (ch | 0x20) - 'a' + 10);
            }
            memcpy(&p, &bits, sizeof p);
            if (!same_f64(p, f->p[j])) {
                snprintf(r->error, sizeof r->error, "filter %u: p%u differs", i + 1, j + 1);
                return 0;
            }
            if (j < 2) {
                v++; /* ':' */
            }
        }
        i++;
        if (*v == ',') {
            v++;
        }
    }
    if (i != c->u.set_shaping.n) {
        snprintf(r->error, sizeof r->error, "filter count: kit %u, host %u",
                 (unsigned)c->u.set_shaping.n, i);
        return 0;
    }
    return 1;
}

static int command_fields(golden_rec *r, const gl_command *c)
{
    switch (c->type) {
    case GL_CMD_HELLO:
    case GL_CMD_HEARTBEAT:
    case GL_CMD_GET_ALL_PARAMS:
        return 1;
    case GL_CMD_SET_MODE:
        return want_int(r, "axis", c->u.set_mode.axis) && want_int(r, "mode", c->u.set_mode.mode);
    case GL_CMD_SET_DEMAND:
        return want_int(r, "axis", c->u.set_demand.axis) &&
               want_f64(r, "value", c->u.set_demand.value);
    case GL_CMD_SET_GENERATOR:
        return want_int(r, "axis", c->u.set_generator.axis) &&
               want_int(r, "kind", c->u.set_generator.kind) &&
               want_f64(r, "a", c->u.set_generator.a) && want_f64(r, "b", c->u.set_generator.b);
    case GL_CMD_GET_PARAM:
        return want_int(r, "id", c->u.get_param.id);
    case GL_CMD_SET_PARAM:
        return want_int(r, "id", c->u.set_param.id) &&
               want_f64(r, "value", c->u.set_param.value);
    case GL_CMD_START_SWEEP:
        return want_int(r, "axis", c->u.start_sweep.axis) &&
               want_f64(r, "start_hz", c->u.start_sweep.start_hz) &&
               want_f64(r, "end_hz", c->u.start_sweep.end_hz) &&
               want_f64(r, "step_hz", c->u.start_sweep.step_hz) &&
               want_int(r, "cycles", c->u.start_sweep.cycles) &&
               want_f64(r, "amplitude", c->u.start_sweep.amplitude) &&
               want_int(r, "loop", c->u.start_sweep.loop);
    case GL_CMD_START_MULTISINE:
        return want_int(r, "axis", c->u.start_multisine.axis) &&
               want_f64(r, "start_hz", c->u.start_multisine.start_hz) &&
               want_f64(r, "end_hz", c->u.start_multisine.end_hz) &&
               want_f64(r, "step_hz", c->u.start_multisine.step_hz) &&
               want_f64(r, "amplitude", c->u.start_multisine.amplitude) &&
               want_int(r, "periods", c->u.start_multisine.periods) &&
               want_int(r, "transient", c->u.start_multisine.transient) &&
               want_int(r, "loop", c->u.start_multisine.loop);
    case GL_CMD_ABORT_SWEEP:
    case GL_CMD_GET_SHAPING:
        return want_int(r, "axis", c->u.axis_only.axis);
    case GL_CMD_CONFIGURE_CHANNEL:
        return want_int(r, "divider", c->u.configure.divider) &&
               want_ids(r, "signals", c->u.configure.ids, c->u.configure.n);
    case GL_CMD_ESTOP:
        return want_int(r, "engage", c->u.flag.on);
    case GL_CMD_STABILIZATION:
    case GL_CMD_BASE_MOTION:
        return want_int(r, "on", c->u.flag.on);
    case GL_CMD_SET_DISTURBANCE:
        return want_int(r, "axis", c->u.disturbance.axis) &&
               want_int(r, "slot", c->u.disturbance.slot) &&
               want_f64(r, "amplitude", c->u.disturbance.amplitude) &&
               want_f64(r, "frequency_hz", c->u.disturbance.frequency_hz) &&
               want_f64(r, "phase", c->u.disturbance.phase);
    case GL_CMD_SET_LINK_FAULTS:
        return want_f64(r, "bit_flip", c->u.link_faults.bit_flip) &&
               want_f64(r, "drop", c->u.link_faults.drop) &&
               want_f64(r, "insert", c->u.link_faults.insert) &&
               want_int(r, "stall_ms", c->u.link_faults.stall_ms);
    case GL_CMD_SET_SHAPING:
        return want_int(r, "axis", c->u.set_shaping.axis) && want_filters(r, c) &&
               want_int(r, "observer_on", c->u.set_shaping.observer_on) &&
               want_f64(r, "j", c->u.set_shaping.j) &&
               want_f64(r, "delay", c->u.set_shaping.delay) &&
               want_int(r, "order", c->u.set_shaping.order) &&
               want_f64(r, "cutoff", c->u.set_shaping.cutoff);
    case GL_CMD_SET_CONTROLLER_SOS:
        return want_int(r, "axis", c->u.controller_sos.axis) &&
               want_sections(r, "integral", &c->u.controller_sos.integral) &&
               want_sections(r, "derivative", &c->u.controller_sos.derivative);
    case GL_CMD_SET_CHAIN_SOS:
        return want_int(r, "axis", c->u.chain_sos.axis) &&
               want_sections(r, "sections", &c->u.chain_sos.sections);
    case GL_CMD_GET_SOS:
        return want_int(r, "axis", c->u.get_sos.axis) && want_int(r, "which", c->u.get_sos.which);
    default:
        snprintf(r->error, sizeof r->error, "type 0x%02x has no field check", c->type);
        return 0;
    }
}

static int names_seen[64];

static void check_command(golden_rec *r)
{
    size_t nw;
    char name[40];
    gl_decoder d;
    gl_frame f;
    gl_command c;
    gl_refusal why;
    int code;
    if (!golden_hex(r, "wire", B, sizeof B, &nw) || !golden_word(r, "name", name, sizeof name)) {
        failf(r, "unreadable");
        return;
    }
    if (!decode_wire(&d, B, nw, &f)) {
        failf(r, "the frame does not decode");
        return;
    }
    code = gl_command_decode(&f, &c, &why);
    if (code != GL_DECODE_OK) {
        fprintf(stderr, "    kit refused it: code %d, %s\n", code, why.reason);
        failf(r, "the kit refuses the command");
        return;
    }
    if (strcmp(gl_command_name(c.type), name) != 0) {
        failf(r, "decoded as another command");
        return;
    }
    names_seen[c.type & 63] = 1;
    if (!want_int(r, "cmd_id", c.cmd_id) || !command_fields(r, &c)) {
        failf(r, "a field differs");
    }
}

static void check_bad_command(golden_rec *r)
{
    size_t nw;
    gl_decoder d;
    gl_frame f;
    gl_command c;
    gl_refusal why;
    int code;
    if (!golden_hex(r, "wire", B, sizeof B, &nw)) {
        failf(r, "unreadable");
        return;
    }
    if (!decode_wire(&d, B, nw, &f)) {
        failf(r, "the frame does not decode");
        return;
    }
    code = gl_command_decode(&f, &c, &why);
    if (!want_int(r, "code", code) || !want_int(r, "cmd_id", c.cmd_id)) {
        fprintf(stderr, "    kit: code %d, reason \"%s\"\n", code, why.reason);
        failf(r, "refused differently");
        return;
    }
    if (why.reason[0] == '\0') {
        failf(r, "refused without a reason");
    }
}

/* ---- device messages ------------------------------------------------------------------- */

static int get_u8(golden_rec *r, const char *key, uint8_t *out)
{
    int64_t v;
    if (!golden_int(r, key, &v)) {
        return 0;
    }
    *out = (uint8_t)v;
    return 1;
}

static int get_u16(golden_rec *r, const char *key, uint16_t *out)
{
    int64_t v;
    if (!golden_int(r, key, &v)) {
        return 0;
    }
    *out = (uint16_t)v;
    return 1;
}

static int get_u32(golden_rec *r, const char *key, uint32_t *out)
{
    int64_t v;
    if (!golden_int(r, key, &v)) {
        return 0;
    }
    *out = (uint32_t)v;
    return 1;
}

static int get_ids(golden_rec *r, const char *key, uint8_t *ids, size_t *n)
{
    int64_t v[GL_MAX_SIGNALS];
    size_t i;
    if (!golden_ints(r, key, v, GL_MAX_SIGNALS, n)) {
        return 0;
    }
    for (i = 0; i < *n; i++) {
        ids[i] = (uint8_t)v[i];
    }
    return 1;
}

/* Writes the payload of the record's message; returns its type, or 0 when unreadable. */
static uint8_t device_payload(golden_rec *r, const char *name, gl_writer *w)
{
    static double va[5 * 64], vb[5 * 64];
    uint32_t cmd_id = 0, u32;
    uint16_t u16a, u16b, u16c;
    uint8_t u8a, u8b, ids[GL_MAX_SIGNALS];
    size_t n, m;
    double x;
    int ok = 1;
    if (strncmp(name, "Ack", 3) == 0 || strcmp(name, "Nack") == 0) {
        ok = get_u32(r, "cmd_id", &cmd_id);
    }
    if (!ok) {
        return 0;
    }
    if (strcmp(name, "AckNone") == 0) {
        gl_put_ack_none(w, cmd_id);
    } else if (strcmp(name, "AckValue") == 0) {
        if (!golden_f64(r, "value", &x)) {
            return 0;
        }
        gl_put_ack_value(w, cmd_id, x);
    } else if (strcmp(name, "AckParam") == 0) {
        if (!get_u16(r, "id", &u16a) || !golden_f64(r, "value", &x)) {
            return 0;
        }
        gl_put_ack_param(w, cmd_id, u16a, x);
    } else if (strcmp(name, "AckHello") == 0) {
        char fw[260];
        if (!get_u8(r, "protocol", &u8a) || !get_u8(r, "kind", &u8b) ||
            !get_u32(r, "capabilities", &u32) ||
            !golden_hex(r, "firmware", (uint8_t *)fw, sizeof fw - 1, &n)) {
            return 0;
        }
        fw[n] = '\0';
        gl_put_ack_hello(w, cmd_id, u8a, u8b, u32, fw);
    } else if (strcmp(name, "AckParams") == 0) {
        int64_t idv[64];
        uint16_t id16[64];
        size_t i;
        if (!golden_ints(r, "ids", idv, 64, &n) || !golden_list(r, "values", va, 64, &m) ||
            n != m) {
            return 0;
        }
        for (i = 0; i < n; i++) {
            id16[i] = (uint16_t)idv[i];
        }
        gl_put_ack_params(w, cmd_id, n, id16, va);
    } else if (strcmp(name, "AckConfig") == 0) {
        if (!get_u8(r, "config_id", &u8a) || !get_u16(r, "divider", &u16a) ||
            !get_ids(r, "signals", ids, &n)) {
            return 0;
        }
        gl_put_ack_config(w, cmd_id, u8a, u16a, n, ids);
    } else if (strcmp(name, "AckSos") == 0) {
        if (!get_u8(r, "axis", &u8a) || !get_u8(r, "which", &u8b)) {
            return 0;
        }
        if (u8b == 0) {
            if (!golden_list(r, "integral", va, sizeof va / sizeof va[0], &n) ||
                !golden_list(r, "derivative", vb, sizeof vb / sizeof vb[0], &m)) {
                return 0;
            }
        } else {
            if (!golden_list(r, "sections", va, sizeof va / sizeof va[0], &n)) {
                return 0;
            }
            m = 0;
        }
        gl_put_ack_sos(w, cmd_id, u8a, u8b, n / 5, va, m / 5, vb);
    } else if (strcmp(name, "Nack") == 0) {
        char reason[260];
        if (!get_u8(r, "code", &u8a) ||
            !golden_hex(r, "reason", (uint8_t *)reason, sizeof reason - 1, &n)) {
            return 0;
        }
        reason[n] = '\0';
        gl_put_nack(w, cmd_id, u8a, reason);
        return GL_MSG_NACK;
    } else if (strcmp(name, "Telemetry") == 0) {
        uint32_t time_us, status;
        if (!get_u8(r, "config_id", &u8a) || !get_u32(r, "time_us", &time_us) ||
            !get_u32(r, "status", &status) || !golden_hex(r, "data", C, sizeof C, &n)) {
            return 0;
        }
        gl_put_telemetry(w, u8a, time_us, status, C, n);
        return GL_MSG_TELEMETRY;
    } else if (strcmp(name, "EventSweepProgress") == 0) {
        uint8_t fb[4];
        if (!get_u8(r, "axis", &u8a) || !get_u16(r, "index", &u16a) ||
            !get_u16(r, "total", &u16b) || !golden_hex(r, "frequency_hz", fb, 4, &n) || n != 4) {
            return 0;
        }
        gl_put_ev_sweep_progress(w, u8a, u16a, u16b, gl_get_f32(fb));
        return GL_MSG_EVENT;
    } else if (strcmp(name, "EventSweepDone") == 0) {
        if (!get_u8(r, "axis", &u8a) || !get_u8(r, "completed", &u8b)) {
            return 0;
        }
        gl_put_ev_sweep_done(w, u8a, u8b);
        return GL_MSG_EVENT;
    } else if (strcmp(name, "EventWatchdog") == 0) {
        if (!get_u8(r, "tripped", &u8a)) {
            return 0;
        }
        gl_put_ev_watchdog(w, u8a);
        return GL_MSG_EVENT;
    } else if (strcmp(name, "EventEStop") == 0) {
        if (!get_u8(r, "engaged", &u8a)) {
            return 0;
        }
        gl_put_ev_estop(w, u8a);
        return GL_MSG_EVENT;
    } else if (strcmp(name, "EventChannelConfig") == 0) {
        if (!get_u8(r, "config_id", &u8a) || !get_u16(r, "divider", &u16a) ||
            !get_ids(r, "signals", ids, &n)) {
            return 0;
        }
        gl_put_ev_channel_config(w, u8a, u16a, n, ids);
        return GL_MSG_EVENT;
    } else if (strcmp(name, "EventMultisineProgress") == 0) {
        if (!get_u8(r, "axis", &u8a) || !get_u16(r, "period", &u16a) ||
            !get_u16(r, "total", &u16b) || !get_u16(r, "transient", &u16c)) {
            return 0;
        }
        gl_put_ev_multisine_progress(w, u8a, u16a, u16b, u16c);
        return GL_MSG_EVENT;
    } else {
        snprintf(r->error, sizeof r->error, "unknown message name %s", name);
        return 0;
    }
    return GL_MSG_ACK;
}

static void check_device(golden_rec *r)
{
    char name[40];
    size_t nw, m;
    int64_t version, seq;
    gl_writer w;
    uint8_t type;
    if (!golden_hex(r, "wire", B, sizeof B, &nw) || !golden_int(r, "version", &version) ||
        !golden_int(r, "seq", &seq) || !golden_word(r, "name", name, sizeof name)) {
        failf(r, "unreadable");
        return;
    }
    gl_w_init(&w, A, GL_MAX_PAYLOAD);
    type = device_payload(r, name, &w);
    if (type == 0 || w.overflow) {
        failf(r, "unreadable fields");
        return;
    }
    m = gl_frame_encode((uint8_t)version, type, (uint16_t)seq, A, w.len, D, sizeof D);
    if (!same_bytes(D, m, B, nw)) {
        failf(r, "the kit encodes it differently");
        hexdump("kit ", D, m);
        hexdump("host", B, nw);
    }
}

/* ---- samples, budgets, parameters ------------------------------------------------------ */

static void check_sample(golden_rec *r)
{
    int64_t id;
    double v;
    size_t n;
    uint8_t out[4];
    const gl_signal_info *s;
    if (!golden_int(r, "signal", &id) || !golden_f64(r, "value", &v) ||
        !golden_hex(r, "bytes", A, sizeof A, &n)) {
        failf(r, "unreadable");
        return;
    }
    s = gl_signal_find((uint8_t)id);
    if (s == NULL) {
        failf(r, "the signal is not in the kit's catalogue");
        return;
    }
    gl_signal_encode(s, v, out);
    if (!same_bytes(out, gl_wire_size(s->wire), A, n)) {
        failf(r, "packed differently");
        hexdump("kit ", out, gl_wire_size(s->wire));
        hexdump("host", A, n);
    }
}

static void check_budget(golden_rec *r)
{
    int64_t divider, baud, ids[80], bytes, capacity, reserve, fits;
    uint8_t id8[80];
    size_t n, i;
    gl_budget b;
    if (!golden_int(r, "divider", &divider) || !golden_int(r, "baud", &baud) ||
        !golden_ints(r, "signals", ids, 80, &n) || !golden_int(r, "bytes", &bytes) ||
        !golden_int(r, "capacity", &capacity) || !golden_int(r, "reserve", &reserve) ||
        !golden_int(r, "fits", &fits)) {
        failf(r, "unreadable");
        return;
    }
    for (i = 0; i < n; i++) {
        id8[i] = (uint8_t)ids[i];
    }
    gl_frame_budget((uint16_t)divider, id8, n, (uint32_t)baud, &b);
    if (b.bytes_per_frame != bytes || b.capacity_per_frame != capacity ||
        b.reserve_per_frame != reserve || (b.fits != 0) != (fits != 0)) {
        fprintf(stderr, "    kit: bytes %u capacity %u reserve %u fits %d\n", b.bytes_per_frame,
                b.capacity_per_frame, b.reserve_per_frame, b.fits);
        failf(r, "budget differs");
    }
}

static void check_param(golden_rec *r)
{
    int64_t id, code;
    double v, held;
    char result[8];
    char name[64];
    const gl_param_info *p;
    gl_refusal why;
    int got;
    if (!golden_int(r, "id", &id) || !golden_f64(r, "value", &v) ||
        !golden_word(r, "result", result, sizeof result)) {
        failf(r, "unreadable");
        return;
    }
    p = gl_param_find((uint16_t)id);
    if (p == NULL) {
        failf(r, "the parameter is not in the kit's table");
        return;
    }
    /* the host's name: the axis, then the table's */
    snprintf(name, sizeof name, "%s.%s", (id >> 8) == 1 ? "traverse" : "elevation",
             gl_param_base_name((uint16_t)id));
    got = gl_param_check((uint16_t)id, v, &why);
    if (strcmp(result, "ok") == 0) {
        if (!golden_f64(r, "held", &held)) {
            failf(r, "unreadable");
        } else if (got != 0) {
            fprintf(stderr, "    kit: %s\n", why.reason);
            failf(r, "the kit refuses a value the host accepts");
        } else if (!same_f64(held, v)) {
            failf(r, "the host holds another value than the one set (the kit holds it as set)");
        }
    } else {
        if (!golden_int(r, "code", &code)) {
            failf(r, "unreadable");
        } else if (got != code) {
            failf(r, "the kit's answer differs");
        } else if (strncmp(why.reason, "invalid ", 8) != 0 ||
                   strncmp(why.reason + 8, name, strlen(name)) != 0 ||
                   strncmp(why.reason + 8 + strlen(name), " = ", 3) != 0 ||
                   strstr(why.reason, ": allowed ") == NULL) {
            failf(r, "the reason does not name the parameter and what is allowed");
        }
    }
}

/* ---- main ------------------------------------------------------------------------------ */

typedef struct kind_check {
    const char *kind;
    void (*check)(golden_rec *r);
    long seen;
} kind_check;

int main(int argc, char **argv)
{
    static golden_file g;
    static golden_rec r;
    kind_check kinds[] = {
        {"crc", check_crc, 0},         {"cobs", check_cobs, 0},
        {"frame", check_frame, 0},     {"command", check_command, 0},
        {"bad_command", check_bad_command, 0}, {"device", check_device, 0},
        {"sample", check_sample, 0},   {"budget", check_budget, 0},
        {"param", check_param, 0},
    };
    const size_t nk = sizeof kinds / sizeof kinds[0];
    size_t i;
    long records = 0;
    int opened = argc > 1 ? golden_open(&g, argv[1]) : golden_open_default(&g);

    if (!opened) {
        fprintf(stderr,
                "protocol_test: FAILED: the golden vectors are missing%s%s. The Rust host "
                "writes them: GOLDEN_UPDATE=1 cargo test --test integration "
                "device_kit_golden\n",
                argc > 1 ? ": " : "", argc > 1 ? argv[1] : "");
        return 1;
    }
    while (golden_next(&g, &r)) {
        for (i = 0; i < nk; i++) {
            if (golden_is(&r, kinds[i].kind)) {
                kinds[i].seen++;
                records++;
                kinds[i].check(&r);
                break;
            }
        }
    }
    golden_close(&g);
    for (i = 0; i < nk; i++) {
        printf("  %-12s %5ld records\n", kinds[i].kind, kinds[i].seen);
        if (kinds[i].seen == 0) {
            fprintf(stderr, "protocol_test: no %s record in the vectors\n", kinds[i].kind);
            failures++;
        }
    }
    /* Every command type of the protocol appears in a command record. */
    for (i = GL_CMD_HELLO; i <= GL_CMD_GET_SOS; i++) {
        if (!names_seen[i]) {
            fprintf(stderr, "protocol_test: no command record for %s\n", gl_command_name((uint8_t)i));
            failures++;
        }
    }
    if (failures > 0) {
        fprintf(stderr, "protocol_test: FAILED: %ld of %ld protocol records\n", failures, records);
        return 1;
    }
    printf("protocol_test: all %ld protocol records of the golden vectors agree\n", records);
    return 0;
}
