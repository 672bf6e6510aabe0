/*
 * reference_device_test.c — build/reference-device end to end, as a host sees it: started as
 * a process, it prints `pty: /dev/pts/N`; over that pseudo-terminal it answers Hello (in the
 * version of the Hello's frame, with capabilities 0, 1, 7 and 9), streams telemetry, trips
 * its watchdog exactly 250 ms of device time after the host's last command, clears it on the
 * next one, holds a speed demand in closed loop, refuses controller parameters as the host's
 * controller model does, and exits 0 on SIGTERM. The same script run
 * on build/reference-device-broken must find the watchdog at 500 ms and everything else
 * the same, so the broken build breaks exactly that one rule. Host-only (POSIX).
 */
#define _POSIX_C_SOURCE 200809L
#define _XOPEN_SOURCE 600
#include "gimbal_link.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

static int failures;

#define CHECK(cond, ...)                                                                      \
    do {                                                                                      \
        if (!(cond)) {                                                                        \
            failures++;                                                                       \
            fprintf(stderr, "  FAILED %s: ", #cond);                                          \
            fprintf(stderr, __VA_ARGS__);                                                     \
            fputc('\n', stderr);                                                              \
        }                                                                                     \
    } while (0)

typedef struct msg {
    uint8_t version, type;
    size_t len;
    uint8_t p[GL_MAX_PAYLOAD];
} msg;

typedef struct host_link {
    int fd;
    uint16_t seq;
    gl_decoder dec;
    uint8_t buf[GL_MAX_ENCODED];
} host_link;

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void send_cmd(host_link *l, uint8_t version, uint8_t type, uint32_t cmd_id,
                     const uint8_t *args, size_t n)
{
    uint8_t payload[GL_MAX_PAYLOAD], wire[GL_MAX_ENCODED];
    size_t m;
    payload[0] = (uint8_t)cmd_id;
    payload[1] = (uint8_t)(cmd_id >> 8);
    payload[2] = (uint8_t)(cmd_id >> 16);
    payload[3] = (uint8_t)(cmd_id >> 24);
    if (n > 0) {
        memcpy(payload + 4, args, n);
    }
    m = gl_frame_encode(version, type, l->seq++, payload, n + 4, wire, sizeof wire);
    if (write(l->fd, wire, m) != (ssize_t)m) {
        perror("write to the pty");
    }
}

/* The next frame from the device within timeout_s; 0 on timeout. */
static int next_msg(host_link *l, msg *m, double timeout_s)
{
    double end = now_s() + timeout_s;
    for (;;) {
        uint8_t b;
        gl_frame f;
        ssize_t k = read(l->fd, &b, 1);
        if (k == 1) {
            if (gl_decoder_push(&l->dec, b, &f)) {
                m->version = f.version;
                m->type = f.type;
                m->len = f.len;
                memcpy(m->p, f.payload, f.len);
                return 1;
            }
            continue;
        }
        if (now_s() > end) {
            return 0;
        }
        {
            struct pollfd pfd;
            pfd.fd = l->fd;
            pfd.events = POLLIN;
            poll(&pfd, 1, 5);
        }
    }
}

/* Reads until a reply to cmd_id; 0 on timeout. */
static int reply_to(host_link *l, uint32_t cmd_id, msg *m, double timeout_s)
{
    double end = now_s() + timeout_s;
    while (now_s() < end) {
        if (next_msg(l, m, end - now_s()) && (m->type == GL_MSG_ACK || m->type == GL_MSG_NACK) &&
            m->len >= 5 && gl_get_u32(m->p) == cmd_id) {
            return 1;
        }
    }
    return 0;
}

static pid_t start(const char *exe, char *path, size_t cap)
{
    int out[2];
    pid_t pid;
    char line[256];
    size_t n = 0;
    double end;
    if (pipe(out) != 0) {
        return -1;
    }
    pid = fork();
    if (pid == 0) {
        dup2(out[1], 1);
        close(out[0]);
        execl(exe, exe, "--inertia", "0.0567", "--delay", "0.005902", (char *)NULL);
        perror("exec");
        _exit(127);
    }
    close(out[1]);
    end = now_s() + 10.0;
    while (n + 1 < sizeof line && now_s() < end) {
        char c;
        struct pollfd pfd;
        pfd.fd = out[0];
        pfd.events = POLLIN;
        if (poll(&pfd, 1, 100) > 0 && read(out[0], &c, 1) == 1) {
            if (c == '\n') {
                break;
            }
            line[n++] = c;
        }
    }
    line[n] = '\0';
    close(out[0]);
    if (strncmp(line, "pty: /dev/", 10) != 0) {
        fprintf(stderr, "  %s printed \"%s\", not a pty line\n", exe, line);
        kill(pid, SIGKILL);
        waitpid(pid, NULL, 0);
        return -1;
    }
    snprintf(path, cap, "%s", line + 5);
    return pid;
}

static int open_link(host_link *l, const char *path)
{
    struct termios t;
    memset(l, 0, sizeof *l);
    l->fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (l->fd < 0 || tcgetattr(l->fd, &t) != 0) {
        return -1;
    }
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
    t.c_cflag |= CS8;
    tcsetattr(l->fd, TCSANOW, &t);
    gl_decoder_init(&l->dec, l->buf, sizeof l->buf);
    return 0;
}

/* SetParam id = value; returns the reply's type and the ACK's value or the NACK's reason. */
static uint8_t set_param(host_link *l, uint32_t cmd_id, uint8_t axis, unsigned k, double value,
                         double *held, char *reason, size_t cap)
{
    uint8_t args[10];
    gl_writer w;
    msg m;
    gl_w_init(&w, args, sizeof args);
    gl_w_u16(&w, GL_PARAM_ID(axis, k));
    gl_w_f64(&w, value);
    send_cmd(l, 2, GL_CMD_SET_PARAM, cmd_id, args, w.len);
    reason[0] = '\0';
    if (!reply_to(l, cmd_id, &m, 2.0)) {
        return 0;
    }
    if (m.type == GL_MSG_ACK && m.len >= 15) {
        *held = gl_get_f64(m.p + 7);
    } else if (m.type == GL_MSG_NACK && m.len >= 6) {
        size_t n = m.p[5] < cap - 1 ? m.p[5] : cap - 1;
        memcpy(reason, m.p + 6, n);
        reason[n] = '\0';
    }
    return m.type;
}

static double get_param(host_link *l, uint32_t cmd_id, uint8_t axis, unsigned k)
{
    uint8_t args[2];
    msg m;
    args[0] = (uint8_t)GL_PARAM_ID(axis, k);
    args[1] = (uint8_t)(GL_PARAM_ID(axis, k) >> 8);
    send_cmd(l, 2, GL_CMD_GET_PARAM, cmd_id, args, 2);
    return reply_to(l, cmd_id, &m, 2.0) && m.type == GL_MSG_ACK && m.len >= 15
               ? gl_get_f64(m.p + 7)
               : NAN;
}

/* The controller parameters are refused as the host's controller model (and the simulator)
 * refuses them, worded as FopidParams::validate; a new structure resets lambda, mu, kd. */
static void controller_params(host_link *l)
{
    char why[GL_MAX_REASON + 1];
    double held = NAN;
    const uint8_t e = GL_ELEVATION;
    CHECK(get_param(l, 20, e, GL_P_CONTROLLER_STRUCTURE) == 1.0 &&
              get_param(l, 21, e, GL_P_LAMBDA) == -1.0,
          "the boot controller is not PI^lambda at lambda = -1");
    CHECK(set_param(l, 22, e, GL_P_LAMBDA, -0.9, &held, why, sizeof why) == GL_MSG_ACK &&
              held == -0.9,
          "lambda -0.9 with PI^lambda: %s", why);
    CHECK(set_param(l, 23, e, GL_P_CONTROLLER_STRUCTURE, 0.0, &held, why, sizeof why) ==
                  GL_MSG_ACK &&
              get_param(l, 24, e, GL_P_LAMBDA) == -1.0,
          "structure PI does not reset lambda: %s", why);
    CHECK(set_param(l, 25, e, GL_P_LAMBDA, -0.9, &held, why, sizeof why) == GL_MSG_NACK &&
              strcmp(why, "invalid lambda = -0.9: allowed exactly -1 for structure PI (choose "
                          "PI^\xce\xbb or PI^\xce\xbb"
                          "D^\xce\xbc for a fractional integral)") == 0,
          "lambda -0.9 with PI: %s", why);
    CHECK(set_param(l, 26, e, GL_P_KD, 0.1, &held, why, sizeof why) == GL_MSG_NACK &&
              strcmp(why, "invalid kd = 0.1: allowed 0 for structure PI (no derivative term; "
                          "choose PID or PI^\xce\xbb"
                          "D^\xce\xbc)") == 0,
          "kd 0.1 with PI: %s", why);
    CHECK(set_param(l, 27, e, GL_P_CONTROLLER_STRUCTURE, 2.0, &held, why, sizeof why) ==
              GL_MSG_ACK,
          "structure PID: %s", why);
    CHECK(set_param(l, 28, e, GL_P_MU, 0.5, &held, why, sizeof why) == GL_MSG_NACK &&
              strcmp(why, "invalid mu = 0.5: allowed exactly 1 for structure PID (choose "
                          "PI^\xce\xbb"
                          "D^\xce\xbc for a fractional derivative)") == 0,
          "mu 0.5 with PID: %s", why);
    CHECK(set_param(l, 29, e, GL_P_LAMBDA, -0.9, &held, why, sizeof why) == GL_MSG_NACK,
          "lambda -0.9 with PID accepted");
    CHECK(set_param(l, 30, e, GL_P_CONTROLLER_STRUCTURE, 3.0, &held, why, sizeof why) ==
                  GL_MSG_ACK &&
              set_param(l, 31, e, GL_P_MU, 0.5, &held, why, sizeof why) == GL_MSG_ACK &&
              set_param(l, 32, e, GL_P_LAMBDA, -0.9, &held, why, sizeof why) == GL_MSG_ACK,
          "PI^lambda D^mu with lambda -0.9, mu 0.5: %s", why);
    CHECK(set_param(l, 33, e, GL_P_MU, 0.0, &held, why, sizeof why) == GL_MSG_NACK &&
              strncmp(why, "invalid mu = 0: allowed a finite number in (0, 2)", 49) == 0,
          "mu 0 with PI^lambda D^mu: %s", why);
    /* back to the boot controller */
    CHECK(set_param(l, 34, e, GL_P_CONTROLLER_STRUCTURE, 1.0, &held, why, sizeof why) ==
                  GL_MSG_ACK &&
              set_param(l, 35, e, GL_P_LAMBDA, -1.0, &held, why, sizeof why) == GL_MSG_ACK &&
              set_param(l, 36, e, GL_P_MU, 1.0, &held, why, sizeof why) == GL_MSG_ACK,
          "back to PI^lambda: %s", why);
}

/* The whole script; returns the watchdog delay it measured in device µs (0: none). */
static uint32_t script(const char *exe)
{
    char path[300];
    host_link l;
    msg m;
    pid_t pid;
    uint32_t first = 0, tripped_at = 0, delay = 0;
    int status = 0;
    const uint8_t sig[] = {1, 0, 1, 1}; /* divider 1, signal traverse.gyro_rate */
    uint8_t args[16];
    double end, rate = NAN;
    uint8_t config_id = 0;

    printf("%s\n", exe);
    pid = start(exe, path, sizeof path);
    if (pid < 0) {
        failures++;
        return 0;
    }
    printf("  pty: %s\n", path);
    if (open_link(&l, path) != 0) {
        perror("  opening the pty");
        failures++;
        kill(pid, SIGKILL);
        return 0;
    }
    send_cmd(&l, 1, GL_CMD_HELLO, 1, NULL, 0);
    CHECK(reply_to(&l, 1, &m, 3.0) && m.type == GL_MSG_ACK && m.p[4] == GL_ACK_HELLO,
          "no Hello ACK");
    CHECK(m.version == 1 && gl_get_u32(m.p + 7) ==
                                (GL_CAP_SWEEP | GL_CAP_FRACTIONAL | GL_CAP_MULTISINE | GL_CAP_SOS),
          "Hello in version %u with capabilities 0x%08x", m.version, (unsigned)gl_get_u32(m.p + 7));
    CHECK(next_msg(&l, &m, 1.0) && m.type == GL_MSG_EVENT && m.p[0] == GL_EV_CHANNEL_CONFIG,
          "no ChannelConfig after the Hello ACK");

    controller_params(&l);

    /* Telemetry at 1 kHz, then silence: the watchdog, in device time. */
    send_cmd(&l, 2, GL_CMD_CONFIGURE_CHANNEL, 2, sig, sizeof sig);
    CHECK(reply_to(&l, 2, &m, 2.0) && m.p[4] == GL_ACK_CONFIG, "ConfigureChannel refused");
    config_id = m.p[5];
    end = now_s() + 3.0;
    while (now_s() < end && tripped_at == 0) {
        if (!next_msg(&l, &m, 0.5)) {
            continue;
        }
        if (m.type == GL_MSG_TELEMETRY && m.p[0] == config_id) {
            uint32_t t = gl_get_u32(m.p + 1);
            if (first == 0) {
                first = t;
            }
            if (gl_get_u32(m.p + 5) & GL_ST_WATCHDOG) {
                tripped_at = t;
            }
        }
    }
    CHECK(tripped_at != 0, "the watchdog never tripped");
    delay = tripped_at - first;
    printf("  watchdog tripped %u us (device time) after the first frame of the last command\n",
           (unsigned)delay);

    /* The next command clears it; then a speed step in closed loop. */
    send_cmd(&l, 2, GL_CMD_HEARTBEAT, 3, NULL, 0);
    {
        int cleared = 0;
        double until = now_s() + 2.0;
        while (now_s() < until && !cleared) {
            if (next_msg(&l, &m, 0.5) && m.type == GL_MSG_EVENT && m.p[0] == GL_EV_WATCHDOG &&
                m.p[1] == 0) {
                cleared = 1;
            }
        }
        CHECK(cleared, "no Watchdog{cleared} after a Heartbeat");
    }
    args[0] = GL_TRAVERSE;
    args[1] = GL_MODE_SPEED;
    send_cmd(&l, 2, GL_CMD_SET_MODE, 4, args, 2);
    CHECK(reply_to(&l, 4, &m, 2.0) && m.type == GL_MSG_ACK, "SetMode speed refused");
    {
        gl_writer w;
        gl_w_init(&w, args, sizeof args);
        gl_w_u8(&w, GL_TRAVERSE);
        gl_w_f64(&w, 0.5);
        send_cmd(&l, 2, GL_CMD_SET_DEMAND, 5, args, w.len);
        CHECK(reply_to(&l, 5, &m, 2.0) && m.p[4] == GL_ACK_VALUE && gl_get_f64(m.p + 5) == 0.5,
              "SetDemand 0.5 rad/s refused");
    }
    end = now_s() + 1.5;
    {
        double beat = now_s();
        uint32_t id = 100;
        while (now_s() < end) {
            if (now_s() - beat > 0.05) {
                send_cmd(&l, 2, GL_CMD_HEARTBEAT, id++, NULL, 0);
                beat = now_s();
            }
            if (next_msg(&l, &m, 0.05) && m.type == GL_MSG_TELEMETRY && m.p[0] == config_id) {
                rate = (double)(int32_t)gl_get_u32(m.p + 9) * 1e-6;
            }
        }
    }
    printf("  traverse gyro rate after 1.5 s at 0.5 rad/s demand: %.4f rad/s\n", rate);
    CHECK(fabs(rate - 0.5) < 0.05, "the speed loop does not hold 0.5 rad/s (%.4f)", rate);

    kill(pid, SIGTERM);
    waitpid(pid, &status, 0);
    CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0, "did not exit 0 on SIGTERM");
    close(l.fd);
    return delay;
}

int main(int argc, char **argv)
{
    /* By default the two devices built beside this test (build/ or make test-float's
     * build/float/). */
    static char good_path[512], broken_path[512];
    const char *slash = strrchr(argv[0], '/');
    int dir = slash != NULL ? (int)(slash - argv[0]) : 1;
    const char *base = slash != NULL ? argv[0] : ".";
    const char *good, *broken;
    snprintf(good_path, sizeof good_path, "%.*s/reference-device", dir, base);
    snprintf(broken_path, sizeof broken_path, "%.*s/reference-device-broken", dir, base);
    good = argc > 1 ? argv[1] : good_path;
    broken = argc > 2 ? argv[2] : broken_path;
    uint32_t d;
    int before;
    d = script(good);
    CHECK(d == 250000u, "the reference device's watchdog tripped after %u us, want 250000",
          (unsigned)d);
    before = failures;
    d = script(broken);
    /* The broken build must differ in exactly this: everything else above passed. */
    CHECK(failures == before, "the broken build fails more than its watchdog");
    CHECK(d == 500000u, "the broken build's watchdog tripped after %u us, want 500000",
          (unsigned)d);
    if (failures > 0) {
        fprintf(stderr, "reference_device_test: FAILED %d checks\n", failures);
        return 1;
    }
    printf("reference_device_test: the reference device conforms; the broken build breaks "
           "exactly the watchdog (500 ms)\n");
    return 0;
}
