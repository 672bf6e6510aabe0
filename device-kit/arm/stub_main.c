/*
 * stub_main.c — a minimal Cortex-M4F "firmware" for make arm: it instantiates one gl_device
 * and integrates it as a firmware does (hooks, gl_init, the rx functions, gl_tick, gl_idle,
 * the speed-loop services). make arm links it with every global symbol of the kit marked
 * used (-u), so that --gc-sections keeps all of the kit, the entry points of gl_wire.h and
 * gimbal_dsp.h that only tests and bridges call included, and arm-none-eabi-size reports the
 * kit's real flash and static RAM. It is linked, never run. No heap, no stdio.
 */
#include "gimbal_link.h"

#include <string.h>

static gl_device dev;

static volatile uint8_t uart_rx;
static volatile uint8_t motor_off;
static volatile double motor_torque[GL_AXES];

/* The hooks of a unit that accepts everything; the kit's side of each is what is measured. */
static size_t uart_write(void *ctx, const uint8_t *bytes, size_t n)
{
    (void)ctx;
    (void)bytes;
    return n;
}

static void safe_stop(void *ctx)
{
    (void)ctx;
    motor_off = 1;
}

static void control(void *ctx, gl_device *d, const gl_tick_input *in, gl_signals *sig)
{
    gl_axis_signals *t = &sig->axis[GL_TRAVERSE];
    (void)ctx;
    t->v[GL_SIG_GYRO_RATE] = in->excitation[GL_TRAVERSE].value;
    motor_torque[GL_TRAVERSE] = gl_speed_step(d, GL_TRAVERSE, 0.1, t->v[GL_SIG_GYRO_RATE], t);
    motor_torque[GL_ELEVATION] = in->tick & 1u ? gl_torque_step(d, GL_ELEVATION, 0.0,
                                                                &sig->axis[GL_ELEVATION])
                                               : gl_axis_off(d, GL_ELEVATION, 0.0,
                                                             &sig->axis[GL_ELEVATION]);
}

static int accept_mode(void *ctx, uint8_t axis, uint8_t mode, gl_refusal *why)
{
    (void)ctx;
    (void)axis;
    (void)mode;
    (void)why;
    return 0;
}

static int accept_demand(void *ctx, uint8_t axis, double value, double *applied,
                         gl_refusal *why)
{
    (void)ctx;
    (void)axis;
    (void)value;
    (void)applied;
    (void)why;
    return 0;
}

static int accept_generator(void *ctx, uint8_t axis, uint8_t kind, double a, double b,
                            gl_refusal *why)
{
    (void)ctx;
    (void)axis;
    (void)kind;
    (void)a;
    (void)b;
    (void)why;
    return 0;
}

static void estop(void *ctx, int engaged)
{
    (void)ctx;
    motor_off = (uint8_t)engaged;
}

static int stabilization(void *ctx, int on, gl_refusal *why)
{
    (void)ctx;
    (void)on;
    (void)why;
    return 0;
}

static int param(void *ctx, uint16_t id, double value, gl_refusal *why)
{
    (void)ctx;
    (void)id;
    (void)value;
    (void)why;
    return 0;
}

static int start_excitation(void *ctx, uint8_t axis, uint8_t loop, gl_refusal *why)
{
    (void)ctx;
    (void)axis;
    (void)loop;
    (void)why;
    return 0;
}

static void stop_excitation(void *ctx, uint8_t axis, int completed)
{
    (void)ctx;
    (void)completed;
    motor_torque[axis % GL_AXES] = 0.0;
}

/* The firmware's startup, as a vendor's startup file has it, instead of newlib's crt0 (whose
 * exit/atexit machinery, ~0.7 KB of flash and 0.27 KB of RAM, no firmware links): the core
 * vectors, the FPU on, .bss zeroed (this link places .data in place; a device's linker
 * script copies it from flash), then main. */
extern uint32_t __bss_start__, __bss_end__, _stack;
int main(void);
void _start(void);

static void default_handler(void)
{
    for (;;) {
    }
}

static const uintptr_t vectors[16] = {
    (uintptr_t)&_stack,          (uintptr_t)_start,           (uintptr_t)default_handler,
    (uintptr_t)default_handler,  (uintptr_t)default_handler,  (uintptr_t)default_handler,
    (uintptr_t)default_handler,  0,                           0,
    0,                           0,                           (uintptr_t)default_handler,
    (uintptr_t)default_handler,  0,                           (uintptr_t)default_handler,
    (uintptr_t)default_handler};

void _start(void)
{
    uint32_t *p;
    *(volatile uint32_t *)0xE000ED08u = (uint32_t)(uintptr_t)vectors; /* VTOR */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;                  /* CPACR: CP10, CP11 */
    for (p = &__bss_start__; p < &__bss_end__; p++) {
        *p = 0;
    }
    (void)main();
    for (;;) {
    }
}

int main(void)
{
    gl_hooks h;
    gl_identity id;

    memset(&h, 0, sizeof h);
    h.write = uart_write;
    h.watchdog_trip = safe_stop;
    h.control = control;
    h.set_mode = accept_mode;
    h.set_demand = accept_demand;
    h.set_generator = accept_generator;
    h.estop = estop;
    h.stabilization = stabilization;
    h.param = param;
    h.start_excitation = start_excitation;
    h.stop_excitation = stop_excitation;
    id.firmware = "stub 0.0";
    id.capabilities = GL_CAP_FRACTIONAL;
    id.baud = GL_DEFAULT_BAUD;
    if (gl_init(&dev, &id, &h) != 0) {
        return 1;
    }
    (void)gl_param_init(&dev, GL_PARAM_ID(GL_TRAVERSE, GL_P_TORQUE_LIMIT), 12.0);
    for (;;) {
        /* In firmware: gl_rx_byte from the UART interrupt, gl_tick from the 1 kHz timer. */
        gl_rx_byte(&dev, uart_rx);
        gl_tick(&dev);
        (void)gl_idle(&dev, 2000);
    }
}
