/*
 * gl_internal.h — declarations shared by the kit's device sources (not a public header):
 * gl_device.c (tick, receive, transmit queue, watchdog, telemetry), gl_dedup.c (retries),
 * gl_dispatch.c (what every command does) and gl_axis.c (the bridge to the numerics of
 * gimbal_dsp.h: excitations, section uploads, the speed path).
 */
#ifndef GL_INTERNAL_H
#define GL_INTERNAL_H

#include "gimbal_link.h"

/* The one requirement a "broken" build violates on purpose, so that a conformance suite can
 * be shown to catch exactly that (make's build/reference-device-broken):
 * -DGL_BREAK_RULE=watchdog  the watchdog trips after 500 ticks instead of 250;
 * -DGL_BREAK_RULE=dedup     a retried cmd_id is applied again instead of answered from memory. */
#define GL_RULE_ID_watchdog 1
#define GL_RULE_ID_dedup 2
#define GL_CAT_(a, b) a##b
#define GL_CAT(a, b) GL_CAT_(a, b)
#ifdef GL_BREAK_RULE
#define GL_BROKEN GL_CAT(GL_RULE_ID_, GL_BREAK_RULE)
#if GL_BROKEN == 0
#error "GL_BREAK_RULE must be watchdog or dedup"
#endif
#else
#define GL_BROKEN 0
#endif

/* ---- gl_device.c ----------------------------------------------------------------------- */

/** A writer for the next message's payload, in place in the TX queue (after what is queued).
 *  Nothing else may be sent until that message is passed to gli_send. */
void gli_writer(gl_device *dev, gl_writer *w);
/** Frames the payload w holds as a message of type into the TX queue. The sequence number is
 *  taken even when the frame does not fit, as the host's server does, so the host sees the
 *  gap. Returns 1 when queued, 0 when dropped. */
int gli_send(gl_device *dev, uint8_t type, const gl_writer *w);

/** gli_send, counting a frame that found no room as a dropped reply or event. */
void gli_send_counted(gl_device *dev, uint8_t type, const gl_writer *w);

/* ---- gl_dispatch.c --------------------------------------------------------------------- */

/** What executing a command leaves to do after its reply went out. */
#define GLI_POST_CHANNEL_CONFIG 1u /* event ChannelConfig (Hello, ConfigureChannel) */
#define GLI_POST_ESTOP 2u          /* event EStop with dev->estop */

typedef struct gli_reply {
    gl_writer w;      /* the ACK or NACK payload */
    uint8_t type;     /* GL_MSG_ACK or GL_MSG_NACK */
    uint8_t remember; /* 0: read-only, answered by executing again (GetAllParams) */
    uint8_t post;     /* GLI_POST_… */
    uint8_t sos;      /* 1: an ACK Sos of sos_axis / sos_which (remembered as such) */
    uint8_t sos_axis;
    uint8_t sos_which;
} gli_reply;

/** Executes a decoded, not yet seen command; writes its reply. */
void gli_execute(gl_device *dev, const gl_command *c, gli_reply *r);
/** Writes a NACK reply. */
void gli_nack(gli_reply *r, uint32_t cmd_id, const gl_refusal *why);
/** The conflict rules of §6 for parameter index i set to value (ora_low_hz < ora_high_hz,
 *  position_min < position_max): 0, or GL_NACK_CONFLICT with why. */
int gli_param_conflict(const gl_device *dev, int i, double value, gl_refusal *why);
/** Ends axis's excitation as aborted: numerics stopped and the stop hook called now,
 *  SweepDone{0} among the tick's events. Nothing when none runs. */
void gli_abort(gl_device *dev, uint8_t axis);
/** The same for every axis (watchdog, e-stop). */
void gli_abort_all(gl_device *dev);

/* ---- gl_dedup.c ------------------------------------------------------------------------ */

void gli_dedup_clear(gl_dedup *d);
/** The remembered entry of cmd_id, or NULL. */
gl_dedup_entry *gli_dedup_find(gl_dedup *d, uint32_t cmd_id);
/** Remembers the reply r (just written) of cmd_id, forgetting the oldest as needed. */
void gli_dedup_remember(gl_device *dev, uint32_t cmd_id, const gli_reply *r);
/** Sends e's remembered reply again. */
void gli_dedup_replay(gl_device *dev, const gl_dedup_entry *e);

/* ---- gl_axis.c: the bridge to gimbal_dsp.h --------------------------------------------- */

/** Boot state of axis: excitation idle, speed path at rest with the default sections (one
 *  Tustin integrator, no derivative, no chain) and the limits and gains held. */
void gla_init(gl_device *dev, uint8_t axis);
/** Parameter k of axis changed: carries the speed-loop ones into the speed path. */
void gla_param_changed(gl_device *dev, uint8_t axis, unsigned k);
/** Starts a StartSweep or StartMultisine plan after the kit's state checks (e-stop, busy):
 *  0 with the duration in s, or a NACK code with why (plan refused naming its field, the
 *  multisine store held by the other axis). */
int gla_start(gl_device *dev, const gl_command *c, double *duration_s, gl_refusal *why);
/** This tick's sample of axis's excitation; its events are kept for after the control step. */
void gla_advance(gl_device *dev, uint8_t axis, gl_excitation_sample *out);
/** Whether an excitation runs or prepares on axis (Busy; status bit 5 once it plays). */
int gla_active(const gl_device *dev, uint8_t axis);
/** Stops axis's excitation in the numerics. */
void gla_abort(gl_device *dev, uint8_t axis);
/** SetControllerSos / SetChainSos: every check, then a bumpless change. 0 or a NACK code. */
int gla_upload(gl_device *dev, const gl_command *c, gl_refusal *why);
/** Writes ACK tag 7 with axis's sections in force (which 0 controller, 1 chain). */
void gla_put_sos(gl_device *dev, uint32_t cmd_id, uint8_t axis, uint8_t which, gl_writer *w);

#endif /* GL_INTERNAL_H */
