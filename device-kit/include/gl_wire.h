/*
 * gl_wire.h — the wire layer of the gimbal-bench link protocol (docs/protocol.md):
 * constants, CRC-32, COBS, frame encoder and streaming decoder, the payload codec of every
 * command and device message, the signal catalogue, the parameter table, the test-channel
 * budget and a small number formatter for NACK reasons.
 *
 * A firmware normally needs only gimbal_link.h (which includes this file); the pieces here
 * are public so that tests, bridges and tools can use the exact same codec.
 *
 * C99, no heap, no stdio. Every buffer has a size fixed at compile time. Nothing here keeps
 * global mutable state: every function works on the objects it is given.
 */
#ifndef GL_WIRE_H
#define GL_WIRE_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------
 * Protocol constants (§2). These are fixed by the protocol, not tunables.
 * ---------------------------------------------------------------------------------------- */

/** Version this kit speaks and writes by default (2 = loop-shaping layouts exist). */
#define GL_PROTOCOL_VERSION 2
/** Oldest version the decoder accepts (version 2 only added to version 1). */
#define GL_MIN_PROTOCOL_VERSION 1
/** Header bytes before the payload: version u8, type u8, seq u16. */
#define GL_HEADER_LEN 4
/** Trailer: CRC-32/ISO-HDLC, little-endian. */
#define GL_CRC_LEN 4
/** Largest body (header + payload + CRC); a longer block is a framing error. */
#define GL_MAX_BODY 1024
/** Largest payload. */
#define GL_MAX_PAYLOAD (GL_MAX_BODY - GL_HEADER_LEN - GL_CRC_LEN)
/** Worst-case COBS length of n bytes, without the 0x00 delimiter. */
#define GL_COBS_MAX(n) ((n) + 1 + (n) / 254)
/** Largest frame on the wire, delimiter included (1030). */
#define GL_MAX_ENCODED (GL_COBS_MAX(GL_MAX_BODY) + 1)
/** Longest NACK reason in bytes (the protocol's limit). */
#define GL_MAX_REASON 160
/** Longest firmware string the Hello ACK carries (the host keeps 32 bytes). */
#define GL_MAX_FIRMWARE 32
/** Most signals one test-channel configuration may carry. */
#define GL_MAX_SIGNALS 64
/** Telemetry payload bytes before the samples: config_id u8, time_us u32, status u32. */
#define GL_TELEMETRY_HEADER 9
/** Bytes per 1 ms held back for replies and events (§1). */
#define GL_RESERVE_PER_MS 2
/** The bench's line rate, 8N1. */
#define GL_DEFAULT_BAUD 921600u
/** Loop-shaping filters a SetShaping carries at most. */
#define GL_MAX_SHAPING_FILTERS 4
/** Section counts of the SOS commands (capability bit 9). */
#define GL_WIRE_MAX_INTEGRAL 12
#define GL_WIRE_MAX_DERIVATIVE 12
#define GL_WIRE_MAX_CHAIN 8
/** Bytes of one section on the wire: b0 b1 b2 a1 a2 as f64. */
#define GL_SECTION_BYTES 40

/** Message types (frame header byte 1), §4. */
enum gl_msg_type {
    GL_CMD_HELLO = 0x01,
    GL_CMD_HEARTBEAT = 0x02,
    GL_CMD_SET_MODE = 0x03,
    GL_CMD_SET_DEMAND = 0x04,
    GL_CMD_SET_GENERATOR = 0x05,
    GL_CMD_GET_PARAM = 0x06,
    GL_CMD_SET_PARAM = 0x07,
    GL_CMD_GET_ALL_PARAMS = 0x08,
    GL_CMD_START_SWEEP = 0x09,
    GL_CMD_ABORT_SWEEP = 0x0A,
    GL_CMD_CONFIGURE_CHANNEL = 0x0B,
    GL_CMD_ESTOP = 0x0C,
    GL_CMD_STABILIZATION = 0x0D,
    GL_CMD_SET_DISTURBANCE = 0x0E,
    GL_CMD_BASE_MOTION = 0x0F,
    GL_CMD_SET_LINK_FAULTS = 0x10,
    GL_CMD_START_MULTISINE = 0x11,
    GL_CMD_SET_SHAPING = 0x12,
    GL_CMD_GET_SHAPING = 0x13,
    GL_CMD_SET_CONTROLLER_SOS = 0x14,
    GL_CMD_SET_CHAIN_SOS = 0x15,
    GL_CMD_GET_SOS = 0x16,
    GL_MSG_ACK = 0x80,
    GL_MSG_NACK = 0x81,
    GL_MSG_TELEMETRY = 0x82,
    GL_MSG_EVENT = 0x83
};

/** NACK codes, §3. */
enum gl_nack_code {
    GL_NACK_UNKNOWN_COMMAND = 1,
    GL_NACK_MALFORMED = 2,
    GL_NACK_UNKNOWN_PARAM = 3,
    GL_NACK_OUT_OF_RANGE = 4,
    GL_NACK_NOT_ALLOWED = 5,
    GL_NACK_UNSUPPORTED = 6,
    GL_NACK_BUSY = 7,
    GL_NACK_OVER_BUDGET = 8,
    GL_NACK_CONFLICT = 9,
    GL_NACK_INTERNAL = 10
};

/** ACK value tags, §4. */
enum gl_ack_tag {
    GL_ACK_NONE = 0,
    GL_ACK_VALUE = 1,
    GL_ACK_PARAM = 2,
    GL_ACK_HELLO = 3,
    GL_ACK_PARAMS = 4,
    GL_ACK_CONFIG = 5,
    GL_ACK_SHAPING = 6,
    GL_ACK_SOS = 7
};

/** Event tags, §4. */
enum gl_event_tag {
    GL_EV_SWEEP_PROGRESS = 1,
    GL_EV_SWEEP_DONE = 2,
    GL_EV_WATCHDOG = 3,
    GL_EV_ESTOP = 4,
    GL_EV_CHANNEL_CONFIG = 5,
    GL_EV_MULTISINE_PROGRESS = 6
};

/** Capability bits of the Hello ACK. */
#define GL_CAP_SWEEP (1u << 0)
#define GL_CAP_FRACTIONAL (1u << 1)
#define GL_CAP_TRACKING (1u << 2)
#define GL_CAP_DISTURBANCE (1u << 3)
#define GL_CAP_BASE_MOTION (1u << 4)
#define GL_CAP_LINK_FAULTS (1u << 5)
#define GL_CAP_TRUE_SIGNALS (1u << 6)
#define GL_CAP_MULTISINE (1u << 7)
#define GL_CAP_SHAPING (1u << 8)
#define GL_CAP_SOS (1u << 9)

/** Status bits of a telemetry frame. Per-axis bits: shift left by 8 for elevation. */
#define GL_ST_TORQUE_SATURATED (1u << 0)
#define GL_ST_SPEED_LIMITED (1u << 1)
#define GL_ST_ACCEL_LIMITED (1u << 2)
#define GL_ST_POSITION_LIMIT (1u << 3)
#define GL_ST_AXIS_ENABLED (1u << 4)
#define GL_ST_SWEEP_ACTIVE (1u << 5)
#define GL_ST_GENERATOR_ACTIVE (1u << 6)
#define GL_ST_SECTIONS_STALE (1u << 7)
#define GL_ST_AXIS(axis, bit) ((uint32_t)(bit) << (8u * (unsigned)(axis)))
#define GL_ST_WATCHDOG (1u << 16)
#define GL_ST_ESTOP (1u << 17)
#define GL_ST_STABILIZATION (1u << 18)
#define GL_ST_SIMULATED (1u << 19)
#define GL_ST_LINK_FAULTS (1u << 20)
#define GL_ST_HOST_CONNECTED (1u << 21)
#define GL_ST_TX_OVERRUN (1u << 22)

/** Axes and modes as bytes on the wire. */
enum gl_axis { GL_TRAVERSE = 0, GL_ELEVATION = 1, GL_AXES = 2 };
enum gl_mode { GL_MODE_OFF = 0, GL_MODE_TORQUE = 1, GL_MODE_SPEED = 2, GL_MODE_POSITION = 3,
               GL_MODE_TRACK = 4 };
/** Generator kinds of SetGenerator. */
enum gl_generator { GL_GEN_OFF = 0, GL_GEN_STEP = 1, GL_GEN_RAMP = 2, GL_GEN_SINE = 3 };
/** Which loop an excitation enters. */
enum gl_loop { GL_LOOP_OPEN_TORQUE = 0, GL_LOOP_CLOSED_SPEED = 1 };

/* ------------------------------------------------------------------------------------------
 * Reasons: a NACK code with a person-readable reason, built without stdio.
 * ---------------------------------------------------------------------------------------- */

/** A refusal: NACK code (0 = none) and reason (NUL-terminated, at most GL_MAX_REASON bytes). */
typedef struct gl_refusal {
    uint8_t code;
    char reason[GL_MAX_REASON + 1];
} gl_refusal;

/** A bounded string builder: appends are cut at the capacity, the text stays terminated. */
typedef struct gl_sb {
    char *buf;
    size_t cap; /* bytes of buf, terminator included */
    size_t len;
} gl_sb;

void gl_sb_init(gl_sb *sb, char *buf, size_t cap);
void gl_sb_str(gl_sb *sb, const char *s);
void gl_sb_uint(gl_sb *sb, uint32_t v);
void gl_sb_int(gl_sb *sb, int32_t v);
void gl_sb_hex4(gl_sb *sb, uint16_t v); /* 0x%04x */
void gl_sb_num(gl_sb *sb, double v);    /* see gl_fmt_double */
/** Appends fmt with its arguments, as gl_refusef formats them. */
void gl_sb_fmt(gl_sb *sb, const char *fmt, ...);

/**
 * Formats a double for a person, without stdio: NaN as "NaN", infinities as "inf"/"-inf",
 * integral values below 1e16 in magnitude exactly and without decimals ("12", "-1", "500");
 * any other value with the fewest of 15, 16 or 17 significant digits that read back as the
 * same double (trailing zeros dropped), in fixed notation for 1e-5 <= |v| < 1e16 ("0.6395",
 * "3.141592653589793", "0.0001") and as mantissa and exponent beyond ("1e-6", "2.5e-7",
 * "1.5e20"). Precision: a value typed with up to 15 significant digits prints as typed, as
 * the host's Rust formatting does; the read-back check is exact while the digits fit 2^53
 * and the exponent within 10^±22, so at the extremes of the double range a 16-digit result
 * may differ from the shortest in its last digit. Writes at most cap-1 characters and a
 * terminator; returns the length written (a 40-byte buffer always suffices).
 */
size_t gl_fmt_double(char *out, size_t cap, double v);

/** Sets a refusal's code and reason (reason copied, cut to GL_MAX_REASON bytes). */
void gl_refuse(gl_refusal *why, uint8_t code, const char *reason);
/**
 * Sets a refusal's code and a reason built from fmt (cut to GL_MAX_REASON bytes): %s a
 * string, %n a double (gl_fmt_double), %u an unsigned, %x an unsigned as 0x%04x, %p a
 * parameter id's name ("traverse.kp"), %g a signal id's name; %% a '%'. Returns code.
 */
int gl_refusef(gl_refusal *why, uint8_t code, const char *fmt, ...);

/* ------------------------------------------------------------------------------------------
 * CRC-32/ISO-HDLC and COBS.
 * ---------------------------------------------------------------------------------------- */

/** CRC-32/ISO-HDLC of n bytes ("123456789" gives 0xCBF43926); a 16-entry const table. */
uint32_t gl_crc32(const uint8_t *data, size_t n);
/** Streaming form: state = gl_crc32_update(0xFFFFFFFF, …) …; crc = state ^ 0xFFFFFFFF. */
uint32_t gl_crc32_update(uint32_t state, const uint8_t *data, size_t n);

/** COBS-encodes n bytes into dst (at least GL_COBS_MAX(n) bytes); returns the length. */
size_t gl_cobs_encode(const uint8_t *src, size_t n, uint8_t *dst);
/** Decodes a COBS block (no delimiter) in place; returns 0 and the length, or -1 if invalid. */
int gl_cobs_decode(uint8_t *buf, size_t n, size_t *out_len);

/* ------------------------------------------------------------------------------------------
 * Frames.
 * ---------------------------------------------------------------------------------------- */

/** A payload may be built in place at this offset inside the output buffer of
 *  gl_frame_encode: COBS never writes ahead of the byte it reads by more than this. */
#define GL_FRAME_INPLACE_OFFSET (GL_HEADER_LEN + 2 + GL_MAX_BODY / 254)
/** Bytes a frame with an n-byte payload takes at most on the wire, delimiter included. */
#define GL_FRAME_WORST(n) (GL_COBS_MAX((n) + GL_HEADER_LEN + GL_CRC_LEN) + 1)

/**
 * Encodes one frame: COBS(version type seq payload crc) 0x00 into out (cap bytes, at least
 * GL_FRAME_WORST(n)). payload may be separate or lie inside out at GL_FRAME_INPLACE_OFFSET
 * (no second buffer needed). Returns the wire length, or 0 when the payload exceeds
 * GL_MAX_PAYLOAD or out is too small.
 */
size_t gl_frame_encode(uint8_t version, uint8_t type, uint16_t seq, const uint8_t *payload,
                       size_t n, uint8_t *out, size_t cap);

/** A received frame; payload points into the decoder's buffer until its next push. */
typedef struct gl_frame {
    uint8_t version;
    uint8_t type;
    uint16_t seq;
    const uint8_t *payload;
    size_t len;
} gl_frame;

/** Counters of the receive direction, as the host's DecoderStats. */
typedef struct gl_decoder_stats {
    uint32_t bytes;
    uint32_t frames;
    uint32_t crc_errors;
    uint32_t framing_errors; /* bad COBS, shorter than header + CRC, or longer than GL_MAX_BODY */
    uint32_t version_errors; /* a version outside 1..2 */
    uint32_t lost_frames;    /* from sequence-number gaps */
    uint32_t seq_resets;     /* a gap >= 32768: a restarted sender, not loss */
} gl_decoder_stats;

/** Streaming decoder over one buffer the owner provides; resynchronizes at every 0x00. */
typedef struct gl_decoder {
    uint8_t *buf;
    uint16_t cap;
    uint16_t len;
    uint8_t overflow;
    uint8_t have_seq;
    uint16_t last_seq;
    gl_decoder_stats stats;
} gl_decoder;

/** A decoder over buf (cap bytes; GL_MAX_ENCODED takes every frame of the protocol). The
 *  buffer holds the block being received; once a frame has been handed out and used, its
 *  bytes are free until the next push (the device reuses them as scratch). */
void gl_decoder_init(gl_decoder *d, uint8_t *buf, size_t cap);
/**
 * Feeds one byte. Returns 1 when the byte was a delimiter that completed a valid frame
 * (valid COBS, CRC and version), filling *out; 0 otherwise. Consecutive 0x00 are idle fill.
 */
int gl_decoder_push(gl_decoder *d, uint8_t byte, gl_frame *out);

/* ------------------------------------------------------------------------------------------
 * Payload writer (little-endian). Overflow is remembered, never written past the buffer.
 * ---------------------------------------------------------------------------------------- */

typedef struct gl_writer {
    uint8_t *buf;
    size_t cap;
    size_t len;
    int overflow;
} gl_writer;

void gl_w_init(gl_writer *w, uint8_t *buf, size_t cap);
void gl_w_bytes(gl_writer *w, const uint8_t *p, size_t n);
void gl_w_u8(gl_writer *w, uint8_t v);
void gl_w_u16(gl_writer *w, uint16_t v);
void gl_w_u32(gl_writer *w, uint32_t v);
void gl_w_f32(gl_writer *w, float v);
void gl_w_f64(gl_writer *w, double v);
/** A string as len u8 + bytes, cut to max_len bytes at a UTF-8 character boundary. */
void gl_w_str(gl_writer *w, const char *s, size_t max_len);

/** Little-endian loads (for anything that reads payloads). */
uint16_t gl_get_u16(const uint8_t *p);
uint32_t gl_get_u32(const uint8_t *p);
double gl_get_f64(const uint8_t *p);
float gl_get_f32(const uint8_t *p);

/* ------------------------------------------------------------------------------------------
 * Commands (host -> device), decoded without copying large fields.
 * ---------------------------------------------------------------------------------------- */

/** Sections as they sit in the received payload: n x (b0 b1 b2 a1 a2) f64. */
typedef struct gl_wire_sections {
    uint8_t n;
    const uint8_t *raw; /* n * GL_SECTION_BYTES bytes inside the frame */
} gl_wire_sections;

/** Reads section k (0-based) of a received list into c[0..4] = b0 b1 b2 a1 a2. */
void gl_wire_section(const gl_wire_sections *s, unsigned k, double c[5]);

typedef struct gl_shaping_filter {
    uint8_t kind; /* 1 notch, 2 low-pass 1, 3 low-pass 2, 4 lead-lag */
    double p[3];
} gl_shaping_filter;

/** One decoded command. Pointers (sections) refer to the frame it came from. */
typedef struct gl_command {
    uint8_t type; /* GL_CMD_… */
    uint32_t cmd_id;
    union {
        struct { uint8_t axis, mode; } set_mode;
        struct { uint8_t axis; double value; } set_demand;
        struct { uint8_t axis, kind; double a, b; } set_generator;
        struct { uint16_t id; } get_param;
        struct { uint16_t id; double value; } set_param;
        struct {
            uint8_t axis;
            double start_hz, end_hz, step_hz;
            uint16_t cycles;
            double amplitude;
            uint8_t loop;
        } start_sweep;
        struct {
            uint8_t axis;
            double start_hz, end_hz, step_hz, amplitude;
            uint16_t periods, transient;
            uint8_t loop;
        } start_multisine;
        struct { uint8_t axis; } axis_only; /* AbortSweep, GetShaping */
        struct {
            uint16_t divider;
            uint8_t n;
            uint8_t ids[GL_MAX_SIGNALS];
        } configure;
        struct { uint8_t on; } flag; /* EStop engage, Stabilization on, BaseMotion on */
        struct {
            uint8_t axis, slot;
            double amplitude, frequency_hz, phase;
        } disturbance;
        struct { double bit_flip, drop, insert; uint32_t stall_ms; } link_faults;
        struct {
            uint8_t axis;
            uint8_t n;
            gl_shaping_filter filter[GL_MAX_SHAPING_FILTERS];
            uint8_t observer_on;
            double j, delay;
            uint8_t order;
            double cutoff;
        } set_shaping;
        struct { uint8_t axis; gl_wire_sections integral, derivative; } controller_sos;
        struct { uint8_t axis; gl_wire_sections sections; } chain_sos;
        struct { uint8_t axis, which; } get_sos;
    } u;
} gl_command;

/** Command decode results besides a NACK code. */
#define GL_DECODE_OK 0
#define GL_DECODE_NO_ID (-1) /* payload shorter than a cmd_id: nothing can be answered */

/**
 * Decodes a host frame into a command. Returns GL_DECODE_OK; GL_DECODE_NO_ID when the
 * payload has no cmd_id (no reply is possible); or a NACK code with the reason in *why and
 * cmd->cmd_id set: GL_NACK_UNKNOWN_COMMAND for a type this kit does not know (device
 * message types included), GL_NACK_MALFORMED for a truncated payload, trailing bytes, an
 * axis/mode/boolean/kind/loop/which byte outside its set, a count beyond the protocol's
 * (signals > 64, filters > 4, more than 12 integral / 12 derivative / 8 chain sections;
 * 0 integral sections decodes and is refused by the device's check), an unknown or
 * repeated signal id; GL_NACK_OUT_OF_RANGE for a ConfigureChannel divider of 0.
 */
int gl_command_decode(const gl_frame *f, gl_command *cmd, gl_refusal *why);

/** The command's name as in docs/protocol.md §4 ("SetParam"), or "unknown". */
const char *gl_command_name(uint8_t type);

/* ------------------------------------------------------------------------------------------
 * Device messages (device -> host): payload writers. Encode the frame with gl_frame_encode
 * (type GL_MSG_ACK / NACK / TELEMETRY / EVENT).
 * ---------------------------------------------------------------------------------------- */

void gl_put_ack_none(gl_writer *w, uint32_t cmd_id);
void gl_put_ack_value(gl_writer *w, uint32_t cmd_id, double value);
void gl_put_ack_param(gl_writer *w, uint32_t cmd_id, uint16_t id, double value);
void gl_put_ack_hello(gl_writer *w, uint32_t cmd_id, uint8_t protocol, uint8_t kind,
                      uint32_t capabilities, const char *firmware);
void gl_put_ack_params(gl_writer *w, uint32_t cmd_id, size_t n, const uint16_t *ids,
                       const double *values);
void gl_put_ack_config(gl_writer *w, uint32_t cmd_id, uint8_t config_id, uint16_t divider,
                       size_t n, const uint8_t *ids);
/** ACK tag 7: which 0 writes a (integral) and b (derivative); which 1 writes a (chain).
 *  Sections are n rows of 5 values (b0 b1 b2 a1 a2), row after row. */
void gl_put_ack_sos(gl_writer *w, uint32_t cmd_id, uint8_t axis, uint8_t which, size_t na,
                    const double *a, size_t nb, const double *b);
void gl_put_sections(gl_writer *w, size_t n, const double *rows);
void gl_put_nack(gl_writer *w, uint32_t cmd_id, uint8_t code, const char *reason);
void gl_put_telemetry(gl_writer *w, uint8_t config_id, uint32_t time_us, uint32_t status,
                      const uint8_t *data, size_t n);
void gl_put_ev_sweep_progress(gl_writer *w, uint8_t axis, uint16_t index, uint16_t total,
                              float frequency_hz);
void gl_put_ev_sweep_done(gl_writer *w, uint8_t axis, uint8_t completed);
void gl_put_ev_watchdog(gl_writer *w, uint8_t tripped);
void gl_put_ev_estop(gl_writer *w, uint8_t engaged);
void gl_put_ev_channel_config(gl_writer *w, uint8_t config_id, uint16_t divider, size_t n,
                              const uint8_t *ids);
void gl_put_ev_multisine_progress(gl_writer *w, uint8_t axis, uint16_t period, uint16_t total,
                                  uint16_t transient);

/* ------------------------------------------------------------------------------------------
 * Signal catalogue (§5) and test-channel budget (§1).
 * ---------------------------------------------------------------------------------------- */

enum gl_wire_type { GL_WIRE_U8, GL_WIRE_I16, GL_WIRE_U16, GL_WIRE_I32, GL_WIRE_F32 };

/** A signal of the catalogue. Both axes share one entry per signal (gl_signal_find); its
 *  name is gl_sb_signal_name's ("traverse.gyro_rate"), its unit the host's. */
typedef struct gl_signal_info {
    uint8_t offset;   /* enum gl_axis_signal, or the global signal's id */
    uint8_t wire;     /* enum gl_wire_type */
    uint8_t sim_only; /* only a simulated device can supply it */
    uint8_t scale_index; /* of its LSB (SI value of one count) in gl_signal_scales */
} gl_signal_info;

/** SI value of one LSB, by gl_signal_info.scale_index: 1e-6, 1e-3, 1e-7, 1, 0.01. */
extern const double gl_signal_scales[5];

/** Per-axis signal offsets (traverse id = k, elevation id = 32 + k). */
enum gl_axis_signal {
    GL_SIG_SPEED_DEMAND = 0,
    GL_SIG_GYRO_RATE = 1,
    GL_SIG_SPEED_ERROR = 2,
    GL_SIG_TORQUE_COMMAND = 3,
    GL_SIG_TORQUE_FEEDBACK = 4,
    GL_SIG_ENCODER_POSITION = 5,
    GL_SIG_POSITION_DEMAND = 6,
    GL_SIG_BORESIGHT_ERROR = 7,
    GL_SIG_P_TERM = 8,
    GL_SIG_I_TERM = 9,
    GL_SIG_D_TERM = 10,
    GL_SIG_SATURATION = 11,
    GL_SIG_TRUE_RATE = 12,
    GL_SIG_BASE_RATE = 13,
    GL_SIG_MODE = 14,
    GL_SIG_DISTURBANCE_ESTIMATE = 15,
    GL_AXIS_SIGNALS = 16
};
#define GL_ELEVATION_SIGNAL_BASE 32
#define GL_GLOBAL_SIGNAL_BASE 64
#define GL_SIG_SWEEP_FREQUENCY 64
#define GL_SIG_GYRO_PERIOD 65
/** Signal ids in the catalogue. */
#define GL_SIGNAL_COUNT 34
/** Entries of gl_signal_table: one axis block, then the two global signals. */
#define GL_SIGNAL_ENTRIES (GL_AXIS_SIGNALS + 2)

extern const gl_signal_info gl_signal_table[GL_SIGNAL_ENTRIES];

/** The catalogue entry of id (shared by both axes), or NULL. */
const gl_signal_info *gl_signal_find(uint8_t id);
/** Appends id's name as the host writes it ("elevation.gyro_rate", "sweep_frequency"). */
void gl_sb_signal_name(gl_sb *sb, uint8_t id);
/** Bytes of one sample of a wire type. */
size_t gl_wire_size(uint8_t wire);
/** Packs value (SI) into out: rounded to the nearest LSB (half away from zero), clamped to
 *  the type's range, NaN sent as 0. Writes gl_wire_size(info->wire) bytes. */
void gl_signal_encode(const gl_signal_info *info, double value, uint8_t *out);

typedef struct gl_budget {
    uint32_t bytes_per_frame;    /* worst-case wire bytes of one telemetry frame */
    uint32_t capacity_per_frame; /* floor(baud * divider / 10000) */
    uint32_t reserve_per_frame;  /* 2 * divider */
    int fits;
} gl_budget;

/** frame_budget of §1 (unknown ids count no sample bytes; no signals: telemetry off, fits). */
void gl_frame_budget(uint16_t divider, const uint8_t *ids, size_t n, uint32_t baud,
                     gl_budget *out);

/* ------------------------------------------------------------------------------------------
 * Parameter table (§6), generated from src/link/params.rs.
 * ---------------------------------------------------------------------------------------- */

enum gl_param_kind { GL_PARAM_REAL, GL_PARAM_INTEGER, GL_PARAM_ENUM, GL_PARAM_BOOL };

/** Per-axis parameter offsets (traverse id 0x0100 + k, elevation 0x0200 + k). */
enum gl_axis_param {
    GL_P_CONTROLLER_STRUCTURE = 0,
    GL_P_KP = 1,
    GL_P_KI = 2,
    GL_P_KD = 3,
    GL_P_LAMBDA = 4,
    GL_P_MU = 5,
    GL_P_REALIZATION = 6,
    GL_P_APPROXIMATION_ORDER = 7,
    GL_P_ORA_LOW_HZ = 8,
    GL_P_ORA_HIGH_HZ = 9,
    GL_P_TORQUE_LIMIT = 10,
    GL_P_SPEED_LIMIT = 11,
    GL_P_ACCEL_LIMIT = 12,
    GL_P_POSITION_KP = 13,
    GL_P_POSITION_MIN = 14,
    GL_P_POSITION_MAX = 15,
    GL_P_ANTI_WINDUP = 16,
    GL_P_SPEED_FEEDFORWARD = 17,
    GL_P_POSITION_FEEDBACK = 18,
    GL_AXIS_PARAMS = 19
};
#define GL_PARAM_COUNT (2 * GL_AXIS_PARAMS)
#define GL_PARAM_ID(axis, k) ((uint16_t)(0x0100u * ((unsigned)(axis) + 1u) + (unsigned)(k)))

/** A parameter of the axis block; both axes share one entry per parameter (the host's
 *  descriptions and enum value names are not carried; names and units are packed strings:
 *  gl_param_base_name, gl_sb_param_name). */
typedef struct gl_param_info {
    uint8_t k;        /* enum gl_axis_param */
    uint8_t kind;     /* enum gl_param_kind */
    /* indices into gl_param_values: the range, and the traverse's default (gl_param_default
     * gives each axis's) */
    uint8_t min_index, max_index, default_index;
    uint8_t unit;     /* index of its unit (the reason's "Nm/(rad/s)") */
} gl_param_info;

extern const gl_param_info gl_param_table[GL_AXIS_PARAMS];
/** The table's numbers (each once). */
extern const double gl_param_values[];

/** Index of id in the device's values (traverse block then elevation block), or -1. */
int gl_param_index(uint16_t id);
/** The id of index i (0 <= i < GL_PARAM_COUNT). */
uint16_t gl_param_id(int i);
/** The table entry of id (shared by both axes), or NULL. */
const gl_param_info *gl_param_find(uint16_t id);
/** The kit's default value of id (the firmware may set its own at init); NaN if unknown. */
double gl_param_default(uint16_t id);
/** Appends id's name as the host writes it ("elevation.kp"). */
void gl_sb_param_name(gl_sb *sb, uint16_t id);
/** Its name without the axis ("kp"), or "?". */
const char *gl_param_base_name(uint16_t id);
/**
 * ParamInfo::check: finite, within [min, max], integral for integer/enum/bool kinds.
 * Returns 0, or GL_NACK_OUT_OF_RANGE with why->reason as the host words it:
 * "invalid traverse.kp = 12: allowed a finite number in [0, 10] Nm/(rad/s)"
 * (GL_NACK_UNKNOWN_PARAM for an id outside the table).
 */
int gl_param_check(uint16_t id, double value, gl_refusal *why);
/** True for the realization parameters of §"Second-order sections" (structure, lambda, mu,
 *  realization, approximation_order, ora_low_hz, ora_high_hz). */
int gl_param_is_realization(uint16_t id);

#ifdef __cplusplus
}
#endif

#endif /* GL_WIRE_H */
