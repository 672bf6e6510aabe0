/*
 * gimbal_link.h — the gimbal-bench device kit: the part of a servo unit's firmware that speaks
 * the gimbal-bench link protocol (docs/protocol.md, version 2 with capability bit 9) over the
 * RS422 test channel.
 *
 * WHAT THE KIT DOES
 *   Framing (COBS + CRC-32), command decoding and checking, ACK/NACK with the de-duplication
 *   memory of the last 64 replies, the host watchdog, the parameter table of §6 and its
 *   checks, the test channel (configuration, budget, telemetry packing), the excitations
 *   (stepped sine, multisine) and the upload of second-order sections, which it runs through
 *   the numerics of gimbal_dsp.h (speed limiter, SOS controller, filter chain, saturation).
 * WHAT THE FIRMWARE DOES
 *   It owns the hardware: it fills a gl_hooks with its callbacks (UART output, modes,
 *   demands, safe stop, …), feeds received bytes to the kit, calls gl_tick() once per 1 ms
 *   servo period, and reports its sensor values in a gl_signals record each tick.
 *
 * INTEGRATION, STEP BY STEP
 *   static gl_device dev;                    // all state; no heap, sizes fixed at build
 *   gl_hooks h = {0};  h.ctx = &board;  h.write = uart_write;  h.watchdog_trip = safe_stop;
 *   h.control = servo_step;  h.set_mode = …;                // see gl_hooks below
 *   gl_identity id = {"acme-gimbal 1.4.2", GL_CAP_FRACTIONAL, 921600};
 *   gl_init(&dev, &id, &h);
 *   gl_param_init(&dev, GL_PARAM_ID(GL_TRAVERSE, GL_P_TORQUE_LIMIT), 12.0);  // own defaults
 *   UART RX ISR:   gl_rx_byte(&dev, UDR);        (or gl_rx_bytes(&dev, dma_buf, n))
 *   1 kHz loop:    gl_tick(&dev);                (calls h.control in the middle, see below)
 *   main loop:     gl_idle(&dev, 20000);         (prepares a multisine outside the tick)
 *
 * ONE TICK (gl_tick), in the order the host's DeviceServer runs it:
 *   1. every complete command in the receive buffer is decoded, checked, answered (hooks
 *      called for the ones that act on the hardware);
 *   2. the watchdog: after 250 ticks without a host frame (once the host has sent one) the
 *      kit calls hooks.watchdog_trip — before the control step, so this tick already runs
 *      with zero torque — sets status bit 16 and sends event Watchdog{tripped};
 *   3. the excitations advance one sample (a multisine once gl_idle has prepared it);
 *   4. hooks.control(ctx, dev, in, sig): the firmware's control step for this millisecond;
 *      it reads in->excitation[axis] and fills sig (the values of this tick);
 *   5. device time advances 1 ms; events (sweep progress and completion) are sent and
 *      hooks.stop_excitation is told of an excitation that played its last sample;
 *   6. every `divider` ticks a telemetry frame packs sig's values in the configured order
 *      (device time = ticks x 1000 us, the kit's own clock, as the host's server counts);
 *   7. queued output is handed to hooks.write.
 *
 * A CONTROL STEP, one axis in speed mode (examples/reference_device.c has all four modes):
 *   double rate = gyro_read(a);
 *   const gl_excitation_sample *x = &in->excitation[a];
 *   double request = demand[a] + (x->playing && x->loop == GL_LOOP_CLOSED_SPEED ? x->value : 0);
 *   sig->axis[a].v[GL_SIG_GYRO_RATE] = rate;
 *   motor_torque(a, gl_speed_step(dev, a, request, rate, &sig->axis[a]));  // 0 under e-stop
 *   sig->axis[a].status |= GL_ST_AXIS_ENABLED;
 *
 * THREADS AND INTERRUPTS
 *   gl_rx_byte/gl_rx_bytes are the only functions that may run in an interrupt: they put the
 *   bytes into a single-producer single-consumer ring (GL_RX_BUFFER) and never decode. Every
 *   other function, all hooks included, runs in the context that calls gl_tick. On a
 *   single-core MCU the ring needs nothing else; on a multi-core host, call the rx functions
 *   and gl_tick from one thread (as examples/reference_device.c does) or add barriers.
 *
 * C99, no heap, no stdio; depends only on <stdint.h> <stddef.h> <stdarg.h> <string.h> <math.h>
 * (and <stdbool.h> through gimbal_dsp.h), links no libm function.
 */
#ifndef GIMBAL_LINK_H
#define GIMBAL_LINK_H

#include "gimbal_dsp.h"
#include "gl_wire.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------------------------
 * Build-time sizes. Override with -D… for the library and for every file that includes this
 * header alike (they set the size of gl_device); each is checked in gl_device.c.
 * ---------------------------------------------------------------------------------------- */

/** Receive ring in bytes, a power of two. At 921 600 baud at most 92 bytes arrive per 1 ms
 *  tick; 256 leaves room for a tick that runs late. */
#ifndef GL_RX_BUFFER
#define GL_RX_BUFFER 256
#endif
/** Transmit queue in bytes: frames are built in place here and wait whole until hooks.write
 *  takes them. Must hold the largest reply, the ACK of 12 + 12 uploaded sections (982 bytes
 *  on the wire), next to what is still queued. */
#ifndef GL_TX_BUFFER
#define GL_TX_BUFFER 1280
#endif
/** Replies remembered for retried commands (§3). */
#ifndef GL_DEDUP_DEPTH
#define GL_DEDUP_DEPTH 64
#endif
/** Bytes that hold the remembered replies (payloads without their cmd_id). The last
 *  GL_DEDUP_DEPTH replies are kept as long as they fit: heartbeat and parameter ACKs take
 *  1 to 11 bytes, a Hello ACK about 40, a NACK 2 + its reason (30..160). An SOS ACK (up to
 *  965 bytes) is remembered as "the sections in force on axis/which" (2 bytes) and rebuilt
 *  for a retry: the same bytes unless the axis got another upload since. When a new reply
 *  does not fit, the oldest are forgotten first (counted in gl_stats.dedup_evicted). */
#ifndef GL_DEDUP_ARENA
#define GL_DEDUP_ARENA 768
#endif
/** Host silence in ticks after which the watchdog trips (250 ms at 1 kHz, §3). */
#ifndef GL_WATCHDOG_TICKS
#define GL_WATCHDOG_TICKS 250
#endif

/* ------------------------------------------------------------------------------------------
 * What the firmware reports each tick.
 * ---------------------------------------------------------------------------------------- */

/** One axis's values this tick, SI units, indexed by enum gl_axis_signal (GL_SIG_GYRO_RATE,
 *  GL_SIG_TORQUE_COMMAND, …). A signal the unit has no sensor for stays 0. The two
 *  simulator-only slots (true_rate, base_rate) are never sent by a real device. */
typedef struct gl_axis_signals {
    double v[GL_AXIS_SIGNALS];
    /** Per-axis status bits the firmware knows (GL_ST_TORQUE_SATURATED, GL_ST_SPEED_LIMITED,
     *  GL_ST_ACCEL_LIMITED, GL_ST_POSITION_LIMIT, GL_ST_AXIS_ENABLED,
     *  GL_ST_GENERATOR_ACTIVE); the kit adds GL_ST_SWEEP_ACTIVE and GL_ST_SECTIONS_STALE. */
    uint8_t status;
} gl_axis_signals;

typedef struct gl_signals {
    gl_axis_signals axis[GL_AXES];
    /** Measured period of the last gyroscope sample, s (signal gyro_period). */
    double gyro_period;
    /** Written by the kit: the running excitation's frequency, Hz (signal sweep_frequency). */
    double sweep_frequency;
} gl_signals;

/** The excitation sample of this tick for one axis. */
typedef struct gl_excitation_sample {
    uint8_t playing; /* 1: value is this tick's sample of a stepped sine or multisine */
    uint8_t active;  /* 1 while one runs or prepares on the axis (hold the demand at 0) */
    uint8_t loop;    /* GL_LOOP_OPEN_TORQUE: add value (Nm) to the torque command;
                        GL_LOOP_CLOSED_SPEED: add value (rad/s) to the speed demand */
    double value;
    double f_hz; /* the stepped sine's frequency, or the multisine's fundamental */
} gl_excitation_sample;

/** What gl_tick hands to the control step. */
typedef struct gl_tick_input {
    uint32_t tick; /* ticks done before this one */
    uint8_t estop; /* the e-stop is engaged: torque must be zero */
    gl_excitation_sample excitation[GL_AXES];
} gl_tick_input;

typedef struct gl_device gl_device;

/* ------------------------------------------------------------------------------------------
 * Hooks: the firmware's callbacks. Fill with {0} first; leave optional ones NULL.
 *
 * A hook that may refuse returns 0 to accept, or a NACK code (GL_NACK_NOT_ALLOWED,
 * GL_NACK_OUT_OF_RANGE, GL_NACK_CONFLICT, …) after writing a reason for a person with
 * gl_refuse(why, code, "…"), e.g. "invalid demand = 40: allowed a finite Nm value in
 * [-18.75, 18.75] in mode torque". The kit sends that as the NACK.
 * A NULL optional hook makes its command answer NACK Unsupported with a reason naming what
 * the unit lacks, and the capability bits of the Hello follow the hooks present.
 * ---------------------------------------------------------------------------------------- */
typedef struct gl_hooks {
    void *ctx; /* passed to every hook */

    /* --- required ------------------------------------------------------------------------ */
    /** Output: take up to n bytes for the UART; return how many were taken (0 when the
     *  driver's buffer is full). The kit keeps the rest queued and offers it again next tick;
     *  it never hands out part of a frame it has not queued whole. */
    size_t (*write)(void *ctx, const uint8_t *bytes, size_t n);
    /** Safe stop, now: zero torque and every axis to mode Off (the host went silent, or the
     *  e-stop was engaged and hooks.estop is NULL). Not latched: the host re-enables axes. */
    void (*watchdog_trip)(void *ctx);

    /* --- the control step ---------------------------------------------------------------- */
    /** Runs the firmware's 1 ms control step inside gl_tick (step 4 above) and fills sig
     *  with this tick's values. NULL: the firmware runs its loop elsewhere (e.g. in a timer
     *  interrupt) and fills gl_signals_of(dev) itself; the kit then packs whatever is there. */
    void (*control)(void *ctx, gl_device *dev, const gl_tick_input *in, gl_signals *sig);

    /* --- commands (optional) ------------------------------------------------------------- */
    /** SetMode. axis and mode are already checked (mode 4 track only with GL_CAP_TRACKING,
     *  only Off while the e-stop is engaged; during an excitation only Off, which ends it
     *  first, or the excitation's own mode, anything else being Busy). */
    int (*set_mode)(void *ctx, uint8_t axis, uint8_t mode, gl_refusal *why);
    /** SetDemand in the unit of the axis's mode; *applied is what the ACK carries (after
     *  limiting), preset to value. value is finite. */
    int (*set_demand)(void *ctx, uint8_t axis, double value, double *applied,
                      gl_refusal *why);
    /** SetGenerator (kind GL_GEN_…; a, b as in §4, both finite). */
    int (*set_generator)(void *ctx, uint8_t axis, uint8_t kind, double a, double b,
                         gl_refusal *why);
    /** EStop besides what the kit does itself (it always latches the e-stop, ends the
     *  excitations, passes in->estop and zero torque through gl_speed_step / gl_torque_step,
     *  and refuses every mode but Off until release). On engage the hook must zero torque and
     *  set every axis Off at once. NULL: the kit calls watchdog_trip on engage. */
    void (*estop)(void *ctx, int engaged);
    /** Stabilization on (gyro feedback) or off (encoder feedback). */
    int (*stabilization)(void *ctx, int on, gl_refusal *why);
    /** A parameter the table (range, integrality) and the kit's conflict rules (ora_low_hz <
     *  ora_high_hz, position_min < position_max) allow: accept (0) or refuse, typically
     *  GL_NACK_CONFLICT. NULL: every such value is accepted. The kit holds the value
     *  (gl_param) and applies the speed-loop ones (gains, limits, anti-windup) itself. */
    int (*param)(void *ctx, uint16_t id, double value, gl_refusal *why);
    /** An excitation starts on axis: switch the axis to torque mode (GL_LOOP_OPEN_TORQUE) or
     *  speed mode (GL_LOOP_CLOSED_SPEED) with zero demand. The kit has checked the plan, the
     *  e-stop and that none runs on the axis. Present: capabilities sweep and multisine. */
    int (*start_excitation)(void *ctx, uint8_t axis, uint8_t loop, gl_refusal *why);
    /** The excitation on axis ended (completed 1) or was aborted (0): zero its demand. */
    void (*stop_excitation)(void *ctx, uint8_t axis, int completed);
} gl_hooks;

/** Who the unit is (the Hello ACK). */
typedef struct gl_identity {
    /** Firmware name and version, UTF-8, at most GL_MAX_FIRMWARE bytes are sent. */
    const char *firmware;
    /** Capabilities the firmware itself provides: GL_CAP_FRACTIONAL (it runs the kit's SOS
     *  speed path or its own fractional controller), GL_CAP_TRACKING (a video tracker). The
     *  kit sets GL_CAP_SWEEP and GL_CAP_MULTISINE from hooks.start_excitation and always
     *  GL_CAP_SOS; it clears the simulator-only bits 3..6 and bit 8 (no loop shaping). */
    uint32_t capabilities;
    /** Line rate of the test channel for the budget check, 8N1 (0: 921 600). */
    uint32_t baud;
} gl_identity;

/** Counters for the firmware's diagnostics. */
typedef struct gl_stats {
    uint32_t ticks;
    uint32_t commands;          /* decoded commands dispatched */
    uint32_t duplicates;        /* retried cmd_ids answered from memory */
    uint32_t nacks;
    uint32_t telemetry_frames;
    uint32_t telemetry_dropped; /* no room in the TX queue (status bit 22 next frame) */
    uint32_t tx_dropped;        /* replies or events that found no room */
    uint32_t watchdog_trips;
    uint32_t rx_overflows;      /* bytes lost because the receive ring was full */
    uint32_t dedup_evicted;     /* replies forgotten early for lack of GL_DEDUP_ARENA */
} gl_stats;

/* ------------------------------------------------------------------------------------------
 * State. Treat as opaque: read it through the functions below.
 * ---------------------------------------------------------------------------------------- */

/** One remembered reply. */
typedef struct gl_dedup_entry {
    uint32_t cmd_id;
    uint16_t len;  /* payload bytes after the cmd_id, in the arena */
    uint8_t type;  /* GL_MSG_ACK or GL_MSG_NACK; 0: executed again (read-only, as GetAllParams) */
    uint8_t sos;   /* 1: an ACK Sos, held as axis u8, which u8 and rebuilt */
} gl_dedup_entry;

typedef struct gl_dedup {
    gl_dedup_entry entry[GL_DEDUP_DEPTH];
    uint16_t first; /* oldest entry */
    uint16_t count;
    uint16_t arena_head; /* next free byte (mod GL_DEDUP_ARENA) */
    uint16_t arena_used;
    uint8_t arena[GL_DEDUP_ARENA];
} gl_dedup;

/** The kit's per-axis state: excitation, the speed path the sections run in, flags. */
typedef struct gl_axis_state {
    gl_excitation ex;
    gl_excite_sample last; /* this tick's sample: its events go out after the control step */
    uint8_t aborted;       /* aborted (AbortSweep, watchdog, e-stop, mode Off): SweepDone{0} */
    uint8_t stale;         /* status bit 7 */
    gl_speed speed;
} gl_axis_state;

struct gl_device {
    gl_hooks hooks;
    gl_identity identity;
    uint32_t capabilities;

    /* Receive: ring written by the ISR (head, overflows), read by gl_tick (tail). */
    volatile uint16_t rx_head;
    volatile uint16_t rx_tail;
    volatile uint32_t rx_overflows;
    volatile uint8_t rx_ring[GL_RX_BUFFER];
    gl_decoder decoder;
    gl_command cmd;
    /* The decoder's buffer. Once a command has been executed its frame is no longer needed,
     * so the same bytes hold the sections read out for an ACK Sos. */
    union {
        uint8_t bytes[GL_MAX_ENCODED];
        gl_sections sos[2];
    } rx_frame;

    /* Transmit: frames queued whole in tx[tx_read, tx_write); the next one is built in
     * place after them. */
    uint8_t version; /* of the host's last frame */
    uint16_t seq;
    uint16_t tx_read;
    uint16_t tx_write;
    uint8_t tx[GL_TX_BUFFER];

    gl_dedup dedup;

    /* Session. */
    uint8_t host_seen;
    uint8_t tripped;
    uint8_t overrun;
    uint8_t estop;
    uint8_t stabilization;
    uint32_t ticks;
    uint32_t last_host_tick;
    uint32_t time_us;

    /* Test channel. */
    uint8_t config_id;
    uint8_t n_signals;
    uint16_t divider;
    uint8_t signals[GL_MAX_SIGNALS];

    double params[GL_PARAM_COUNT];
    gl_signals sig;
    gl_axis_state axis[GL_AXES];
    gl_stats stats;
};

/* ------------------------------------------------------------------------------------------
 * Entry points.
 * ---------------------------------------------------------------------------------------- */

/**
 * Resets dev to its boot state: parameters at the table's defaults, telemetry off, no host,
 * an integer PI (one Tustin integrator) in each speed path, no chain. Returns 0, or -1 when a
 * required hook (write, watchdog_trip) or the identity's firmware string is missing.
 */
int gl_init(gl_device *dev, const gl_identity *identity, const gl_hooks *hooks);

/** Sets a parameter's boot value (before the host connects) through the same checks as
 *  SetParam, without calling hooks.param. Returns 0 or the NACK code it would get. */
int gl_param_init(gl_device *dev, uint16_t id, double value);

/** The value a parameter holds (what GetParam answers); NaN for an unknown id. */
double gl_param(const gl_device *dev, uint16_t id);

/** ISR-safe: one received byte into the ring (dropped and counted when the ring is full). */
void gl_rx_byte(gl_device *dev, uint8_t b);
/** ISR-safe: n received bytes (a DMA chunk); returns how many fitted. */
size_t gl_rx_bytes(gl_device *dev, const uint8_t *bytes, size_t n);
/** Free bytes in the receive ring now. A source that delivers faster than the line (a
 *  pseudo-terminal hands over a whole 1 KB upload at once) reads at most this much per tick
 *  and leaves the rest for the next one, as a UART would have paced it. */
size_t gl_rx_room(const gl_device *dev);

/** The 1 ms servo tick; see ONE TICK above. */
void gl_tick(gl_device *dev);

/**
 * Background work, from the main loop (never from the tick's interrupt): the preparation of a
 * multisine after StartMultisine (the period is synthesized once, about 60 ms of M4F time for
 * the largest plan). budget: work units per call (about one complex multiply-add each; 0 =
 * all at once). Returns 1 while work remains. The multisine plays its sample 0 in the first
 * tick after its preparation ends; status bit 5 is clear until that tick (a second start is
 * Busy meanwhile).
 */
int gl_idle(gl_device *dev, uint32_t budget);

/** The record the firmware fills when hooks.control is NULL (or reads in it). */
gl_signals *gl_signals_of(gl_device *dev);

/** Capabilities the Hello announces. */
uint32_t gl_capabilities(const gl_device *dev);
/** Whether the e-stop is engaged. */
int gl_estop_engaged(const gl_device *dev);
/** Counters; the receive decoder's (CRC, framing, version errors, lost frames) separately. */
const gl_stats *gl_stats_of(const gl_device *dev);
const gl_decoder_stats *gl_rx_stats(const gl_device *dev);

/* ------------------------------------------------------------------------------------------
 * Services for the control step: the speed loop with the uploaded sections.
 * ---------------------------------------------------------------------------------------- */

/**
 * One tick of axis's speed path (speed and acceleration limiter, the SOS controller in the
 * parallel gains of the parameters in force — Kp = kp, Ki = kp*ki, Kd = kd —, the filter
 * chain, the torque saturation at torque_limit, zero torque under the e-stop) for a requested
 * speed (rad/s) and the measured rate (rad/s). Returns the torque command (Nm) and fills
 * out's speed_demand, speed_error, p/i/d terms, torque_command, saturation and the status
 * bits saturated / speed limited / accel limited. Call it once per tick in the speed,
 * position and track modes.
 */
double gl_speed_step(gl_device *dev, uint8_t axis, double speed_request, double rate,
                     gl_axis_signals *out);
/** Torque mode: the request (demand + open-loop excitation) through the saturation only. */
double gl_torque_step(gl_device *dev, uint8_t axis, double torque_request,
                      gl_axis_signals *out);
/** Mode off: the speed path at rest (controller, chain), the limiter at the measured rate,
 *  torque 0. Call it every tick the axis is off, so that enabling it starts bumplessly. */
double gl_axis_off(gl_device *dev, uint8_t axis, double rate, gl_axis_signals *out);

#ifdef __cplusplus
}
#endif

#endif /* GIMBAL_LINK_H */
