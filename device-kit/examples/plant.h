/*
 * plant.h — a reference gimbal axis for the device kit's examples and tests (host-only code,
 * no heap): torque in, gyro rate out, 1 kHz.
 *
 *   G(s) = 1/(J s) * w^2 / (s^2 + 2 zeta w s + w^2) * e^(-s T)        (w = 2 pi res_hz)
 *
 * a rigid body seen by a gyro through one lightly damped structural resonance, with a pure
 * transport delay T. Discretized exactly for a command held over each 1 ms tick (ZOH): the
 * rational part by the matrix exponential of its state space; the delay as d whole ticks plus
 * a fraction e (T = (d + e) ts) by splitting each tick where the delayed command switches
 * (for the first e*ts of a tick the command of tick k-d-1 acts, then that of tick k-d), which
 * is exact, not an approximation (the host's plant::AxisPlant does the same).
 *
 * Timing, as the host's model assumes (plant::AxisModel::sampled_frequency_response, which
 * ident fits): the gyro rate y[k] is the rate at the instant of tick k, read before the tick's
 * torque u[k] is computed; u[k] is held over [k ts, (k+1) ts). So a firmware loop is
 *     rate = gl_plant_rate(&p);  torque = controller(rate);  rate = gl_plant_step(&p, torque);
 * and the FRF torque -> rate of the model's samples is
 *     G_d(z) = C (z I - Phi)^-1 (Gamma_b z^-d + Gamma_a z^(-d-1)),
 * equal to the host's alias sum (1 - e^(-j w ts)) sum_m G(j w_m) / (j w_m ts). `ident` on a
 * sweep of this plant therefore recovers J and T (and the resonance as a bi-quad pair).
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

typedef struct gl_plant {
    double J, delay_s, res_hz, res_zeta;
    int resonance;            /* 0: rigid body only (res_hz <= 0) */
    int d;                    /* whole ticks of delay */
    double e;                 /* fraction of a tick */
    double phi[4][4];         /* state: body rate, gyro x_f, gyro v_f, body angle */
    double ga[4], gb[4];      /* command columns: older command (first e ts), newer */
    double x[4];
    double ring[GL_PLANT_MAX_DELAY_TICKS + 2];
    unsigned head;            /* ring index of u[k] (the last command stepped) */
    uint64_t k;               /* ticks stepped */
    double noise_sigma;
    uint64_t rng;
    int have_spare;
    double spare;
} gl_plant;

/**
 * A plant at rest. J > 0 (kg m^2), 0 <= delay_s <= 64 ms, res_hz > 0 with res_zeta > 0 for
 * the resonance (res_hz <= 0: none). Returns 0, or -1 for a value out of range (the plant is
 * then a 1 kg m^2 rigid body without delay).
 */
int gl_plant_init(gl_plant *p, double J, double delay_s, double res_hz, double res_zeta);

/** Gaussian gyro noise of standard deviation sigma (rad/s) from `seed` (0: off). */
void gl_plant_set_noise(gl_plant *p, double sigma, uint64_t seed);

/** Holds torque_nm over the next tick; returns the gyro rate at the next tick (rad/s). */
double gl_plant_step(gl_plant *p, double torque_nm);

/** The gyro rate at the current tick without noise (rad/s). */
double gl_plant_rate(const gl_plant *p);

/** The body angle at the current tick (rad, not wrapped). */
double gl_plant_angle(const gl_plant *p);

/**
 * The analytic sampled response G_d(e^(j 2 pi f ts)) of the discretized plant (re, im): what
 * the FRF of its samples is. For tests and examples.
 */
void gl_plant_frf(const gl_plant *p, double f_hz, double *re, double *im);

#endif /* GL_PLANT_H */
