/*
 * plant.h — a reference gimbal axis for the device kit's examples and tests (host-only code,
 * no heap): torque in, gyro rate out, 1 kHz.
 *
 *   G(s) = L(s) * 1/(J s) * B(s) * e^(-s T)
 *   L(s) = wt^2 / (s^2 + 2 zt wt s + wt^2)                              (wt = 2 pi tl_hz)
 *   B(s) = (wp^2 / wz^2) (s^2 + 2 zz wz s + wz^2) / (s^2 + 2 zp wp s + wp^2)
 *          (wp = 2 pi res_hz; wz = 2 pi anti_hz; without an anti-resonance wp^2 / (...))
 *
 * the host's model of an axis (docs/model-schema.md) in its linear part: a torque loop L (the
 * motor's current loop), a rigid body, one structural mode B seen by the gyro — a resonance,
 * with or without its anti-resonance: with one, B is exactly one of the host's bi-quads —
 * and a pure transport delay T. The delay is a model file's delay_s (model-schema.md "Delay
 * and the torque loop"): the whole low-frequency lag from command to rate, the torque loop's
 * equivalent delay 2 zt / wt included, so T = max(0, delay_s - 2 zt / wt) (T = delay_s
 * without a torque loop). That is the delay `ident` fits and reports.
 * Discretized exactly for a command held over each 1 ms tick (ZOH): the rational part by the
 * matrix exponential of its state space; the delay as d whole ticks plus a fraction e
 * (T = (d + e) ts) by splitting each tick where the delayed command switches (for the first
 * e*ts of a tick the command of tick k-d-1 acts, then that of tick k-d), which is exact, not
 * an approximation (the host's plant::AxisPlant does the same).
 *
 * Timing, as the host's model assumes (plant::AxisModel::sampled_frequency_response, which
 * ident fits): the gyro rate y[k] is the rate at the instant of tick k, read before the tick's
 * torque u[k] is computed; u[k] is held over [k ts, (k+1) ts). So a firmware loop is
 *     rate = gl_plant_rate(&p);  torque = controller(rate);  rate = gl_plant_step(&p, torque);
 * and the FRF torque -> rate of the model's samples is
 *     G_d(z) = C (z I - Phi)^-1 (Gamma_b z^-d + Gamma_a z^(-d-1)),
 * equal to the host's alias sum (1 - e^(-j w ts)) sum_m G(j w_m) / (j w_m ts). `ident` on a
 * sweep of this plant therefore recovers J, delay_s and the mode as a bi-quad, when its model
 * holds the same torque loop (`--base`, default the shipped models': 250 Hz, zeta 0.7) and
 * the mode has its anti-resonance. A resonance alone is outside the host's models (a bi-quad
 * always has a zero pair, at most 1000 Hz): `ident` then puts the zero pair at 1000 Hz,
 * zeta ~0.7, whose phase lead 2 zeta / wz ~ 0.23 ms it takes out of the delay (delay_s reads
 * that much high; J and the resonance stay right).
 *
 * Optional white Gaussian gyro noise (sigma rad/s, seeded xorshift64* + Box-Muller) is added to
 * the returned rate only, never to the state. gl_plant_angle is the body angle (the integral of
 * the body rate, what an encoder on the motor measures), exact at the tick.
 */
#ifndef GL_PLANT_H
#define GL_PLANT_H

#include <stdint.h>

/** Longest delay the ring buffer holds (ticks). */
#define GL_PLANT_MAX_DELAY_TICKS 64

/** The torque loop of the shipped models (assets/models, traverse and elevation). */
#define GL_PLANT_TORQUE_LOOP_HZ 250.0
#define GL_PLANT_TORQUE_LOOP_ZETA 0.7

#define GL_PLANT_STATES 6

/** What a plant is; a frequency <= 0 leaves its part out (resonance, anti-resonance, torque
 *  loop). */
typedef struct gl_plant_config {
    double J;                    /* kg m^2, > 0 */
    double delay_s;              /* [0, 64 ms], a model file's delay_s */
    double res_hz, res_zeta;     /* the mode's resonance (poles) */
    double anti_hz, anti_zeta;   /* its anti-resonance (zeros), only with a resonance */
    double tl_hz, tl_zeta;       /* the torque loop */
} gl_plant_config;

typedef struct gl_plant {
    gl_plant_config c;
    double transport_s;       /* T */
    int d;                    /* whole ticks of T */
    double e;                 /* fraction of a tick */
    /* state: body rate, the mode's two states, body angle, torque, its derivative */
    double phi[GL_PLANT_STATES][GL_PLANT_STATES];
    double out[GL_PLANT_STATES]; /* the gyro's rate = out . x */
    double ga[GL_PLANT_STATES], gb[GL_PLANT_STATES]; /* command columns: older (first e ts),
                                                        newer */
    double x[GL_PLANT_STATES];
    double ring[GL_PLANT_MAX_DELAY_TICKS + 2];
    unsigned head;            /* ring index of u[k] (the last command stepped) */
    uint64_t k;               /* ticks stepped */
    double noise_sigma;
    uint64_t rng;
    int have_spare;
    double spare;
} gl_plant;

/**
 * A plant at rest. Each part given needs a finite frequency and a damping > 0; the delay is
 * in [0, 64 ms]. Returns 0, or -1 for a value out of range (the plant is then a 1 kg m^2
 * rigid body without delay, mode or torque loop).
 */
int gl_plant_init(gl_plant *p, const gl_plant_config *c);

/** Gaussian gyro noise of standard deviation sigma (rad/s) from `seed` (0: off). */
void gl_plant_set_noise(gl_plant *p, double sigma, uint64_t seed);

/** Holds torque_nm over the next tick; returns the gyro rate at the next tick (rad/s). */
double gl_plant_step(gl_plant *p, double torque_nm);

/** The gyro rate at the current tick without noise (rad/s). */
double gl_plant_rate(const gl_plant *p);

/** The body angle at the current tick (rad, not wrapped). */
double gl_plant_angle(const gl_plant *p);

/** The torque the motor applies at the current tick (the torque loop's output; without a
 *  torque loop the delayed command), Nm: what a torque feedback signal measures. */
double gl_plant_torque(const gl_plant *p);

/**
 * The analytic sampled response G_d(e^(j 2 pi f ts)) of the discretized plant (re, im): what
 * the FRF of its samples is. For tests and examples.
 */
void gl_plant_frf(const gl_plant *p, double f_hz, double *re, double *im);

#endif /* GL_PLANT_H */
