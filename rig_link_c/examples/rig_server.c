/*
 * rig_server: an example rig server on Linux over the rig_link library (C99 + POSIX).
 *
 * What a lab's real-time target does, in the form of one: SCHED_FIFO (--rt-priority),
 * mlockall, a clock_nanosleep(TIMER_ABSTIME) loop at 1 kHz (real time), a non-blocking UDP
 * socket, the key file checked as docs/rig_link.md says, nonces from getrandom, and the rig's
 * I/O behind two functions (rl_rig_io: write_setpoint, read_sensors). Its I/O here is the
 * virtual rig's linear case (test_rig_bridge/rig.py: the 10 ms delay, the linear spring, the
 * 170 Hz filter). Options are those of the Python emulator (test_rig_bridge.emulator), so the
 * orchestrator starts either (scenario field rig_server: python | c):
 *
 *   rig_server --port P --key-file K [--bind ADDR] [--clock lockstep|realtime]
 *              [--command-timeout-ms T] [--log FILE] [--ready FILE] [--rt-priority N]
 *              [--delay-ticks 10] [--stiffness N_PER_M] [--static-force N]
 *              [--travel-limit M] [--force-limit N] [--hold-ticks 200] [--ramp-speed MPS]
 *              [--watchdog-ticks 20] [--cutoff-hz 170] [--filter b0,b1,b2,a0,a1,a2]
 *              [--a-l0 M2]
 *
 * In lockstep the loop waits for a datagram or the next period (ppoll), so a COMMAND is
 * answered at once; in real time it sleeps to each period's due time and then serves what
 * arrived. The log is JSON lines (CLOCK_MONOTONIC ns), the emulator's events; its last line
 * ("exit") has the counters and the loop's release delay (real time).
 */
#define _GNU_SOURCE /* getrandom, ppoll */
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/random.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "rig_link.h"

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) {
    (void)sig;
    stop_requested = 1;
}

static FILE *logf_;

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void peer_text(const rl_peer *p, char *out, size_t n) {
    /* rl_peer holds family (2), port (2, network order), IPv4 address (4) */
    char ip[INET_ADDRSTRLEN] = "?";
    unsigned port = (unsigned)((p->addr[2] << 8) | p->addr[3]);
    inet_ntop(AF_INET, p->addr + 4, ip, sizeof ip);
    snprintf(out, n, "%s:%u", ip, port);
}

static void log_event(void *ctx, const rl_event *ev) {
    char peer[64];
    static const char *const names[] = {"",        "offer", "session",        "status",
                                        "rearmed", "bye",   "command_timeout", "replaced"};
    (void)ctx;
    switch (ev->kind) {
    case RL_EV_OFFER:
    case RL_EV_SESSION:
        peer_text(ev->peer, peer, sizeof peer);
        fprintf(logf_, "{\"t_ns\": %lld, \"event\": \"%s\", \"peer\": \"%s\"}\n",
                (long long)ev->t_ns, names[ev->kind], peer);
        break;
    case RL_EV_STATUS:
        fprintf(logf_,
                "{\"t_ns\": %lld, \"event\": \"status\", \"status\": \"%s\", \"fault\": \"%s\", "
                "\"tick\": %lld}\n",
                (long long)ev->t_ns, rl_status_name(ev->status), rl_fault_name(ev->fault),
                (long long)ev->tick);
        break;
    case RL_EV_REARMED:
        fprintf(logf_, "{\"t_ns\": %lld, \"event\": \"rearmed\"}\n", (long long)ev->t_ns);
        break;
    default:
        fprintf(logf_,
                "{\"t_ns\": %lld, \"event\": \"%s\", \"status\": \"%s\", \"last_command_ns\": "
                "%lld}\n",
                (long long)ev->t_ns, names[ev->kind], rl_status_name(ev->status),
                (long long)ev->last_command_ns);
        break;
    }
    fflush(logf_);
}

static int random_bytes(void *ctx, uint8_t *buf, size_t n) {
    (void)ctx;
    while (n > 0) {
        ssize_t got = getrandom(buf, n, 0);
        if (got < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        buf += got;
        n -= (size_t)got;
    }
    return 0;
}

/* the key file: a regular file, mode & 077 == 0, 64 hex characters with whitespace around */
static int load_key(const char *path, uint8_t key[RL_KEY_SIZE]) {
    char raw[4097], hex[65];
    struct stat st;
    ssize_t got;
    size_t n = 0, i = 0, j = 0;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        fprintf(stderr, "rig_server: cannot open rig link key file %s: %s\n", path,
                strerror(errno));
        return -1;
    }
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        fprintf(stderr, "rig_server: rig link key file %s is not a regular file\n", path);
        close(fd);
        return -1;
    }
    if (st.st_mode & 077) {
        fprintf(stderr,
                "rig_server: rig link key file %s has mode %04o: it is readable or writable by "
                "group or others; the key must be private (chmod 600 %s)\n",
                path, (unsigned)(st.st_mode & 07777), path);
        close(fd);
        return -1;
    }
    while (n < sizeof raw && (got = read(fd, raw + n, sizeof raw - n)) > 0) n += (size_t)got;
    close(fd);
    while (i < n && (raw[i] == ' ' || (raw[i] >= '\t' && raw[i] <= '\r'))) i++;
    while (i < n && j < 64 && ((raw[i] >= '0' && raw[i] <= '9') ||
                               ((raw[i] | 0x20) >= 'a' && (raw[i] | 0x20) <= 'f')))
        hex[j++] = raw[i++];
    while (i < n && (raw[i] == ' ' || (raw[i] >= '\t' && raw[i] <= '\r'))) i++;
    if (n >= sizeof raw || j != 64 || i != n) {
        fprintf(stderr, "rig_server: rig link key file %s must hold 64 hex characters "
                        "(whitespace around allowed)\n", path);
        return -1;
    }
    for (i = 0; i < RL_KEY_SIZE; i++) {
        unsigned v;
        char two[3] = {hex[2 * i], hex[2 * i + 1], 0};
        sscanf(two, "%2x", &v);
        key[i] = (uint8_t)v;
    }
    return 0;
}

typedef struct {
    const char *bind, *key_file, *log, *ready;
    int port, realtime, rt_priority, delay_ticks, have_filter;
    double timeout_ms, stiffness, static_force, cutoff_hz, filter[6], a_l0;
    rl_limits lim;
} options;

static int parse(int argc, char **argv, options *o) {
    memset(o, 0, sizeof *o);
    o->bind = "127.0.0.1";
    o->port = -1;
    o->timeout_ms = 50.0;
    o->delay_ticks = 10;
    o->stiffness = 10000.0;
    o->static_force = 2843.9285;
    o->cutoff_hz = 170.0;
    o->a_l0 = 0.0021959732648592634;
    o->lim.dt_s = 1e-3;
    o->lim.travel_limit_m = 0.07;
    o->lim.force_limit_n = 6000.0;
    o->lim.hold_ticks = 200;
    o->lim.ramp_speed_mps = 0.02;
    o->lim.watchdog_ticks = 20;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (v == NULL) {
            fprintf(stderr, "rig_server: %s needs a value\n", a);
            return -1;
        }
        i++;
        if (!strcmp(a, "--bind")) o->bind = v;
        else if (!strcmp(a, "--port")) o->port = atoi(v);
        else if (!strcmp(a, "--key-file")) o->key_file = v;
        else if (!strcmp(a, "--log")) o->log = v;
        else if (!strcmp(a, "--ready")) o->ready = v;
        else if (!strcmp(a, "--clock")) {
            if (strcmp(v, "lockstep") && strcmp(v, "realtime")) {
                fprintf(stderr, "rig_server: --clock is lockstep or realtime, not %s\n", v);
                return -1;
            }
            o->realtime = !strcmp(v, "realtime");
        } else if (!strcmp(a, "--command-timeout-ms")) o->timeout_ms = strtod(v, NULL);
        else if (!strcmp(a, "--rt-priority")) o->rt_priority = atoi(v);
        else if (!strcmp(a, "--delay-ticks")) o->delay_ticks = atoi(v);
        else if (!strcmp(a, "--stiffness")) o->stiffness = strtod(v, NULL);
        else if (!strcmp(a, "--static-force")) o->static_force = strtod(v, NULL);
        else if (!strcmp(a, "--travel-limit")) o->lim.travel_limit_m = strtod(v, NULL);
        else if (!strcmp(a, "--force-limit")) o->lim.force_limit_n = strtod(v, NULL);
        else if (!strcmp(a, "--hold-ticks")) o->lim.hold_ticks = atoll(v);
        else if (!strcmp(a, "--ramp-speed")) o->lim.ramp_speed_mps = strtod(v, NULL);
        else if (!strcmp(a, "--watchdog-ticks")) o->lim.watchdog_ticks = atoll(v);
        else if (!strcmp(a, "--cutoff-hz")) o->cutoff_hz = strtod(v, NULL);
        else if (!strcmp(a, "--a-l0")) o->a_l0 = strtod(v, NULL);
        else if (!strcmp(a, "--filter")) {
            /* %la reads the exact doubles the orchestrator writes with float.hex() */
            if (sscanf(v, "%la,%la,%la,%la,%la,%la", &o->filter[0], &o->filter[1],
                       &o->filter[2], &o->filter[3], &o->filter[4], &o->filter[5]) != 6) {
                fprintf(stderr, "rig_server: --filter needs b0,b1,b2,a0,a1,a2\n");
                return -1;
            }
            o->have_filter = 1;
        } else {
            fprintf(stderr, "rig_server: unknown option %s\n", a);
            return -1;
        }
    }
    if (o->port < 0 || o->port > 65535 || o->key_file == NULL) {
        fprintf(stderr, "usage: rig_server --port P --key-file K [options] (see the source)\n");
        return -1;
    }
    if (!(o->timeout_ms > 0) || !(o->cutoff_hz > 0) || !(o->cutoff_hz < 0.5 / o->lim.dt_s)) {
        fprintf(stderr, "rig_server: --command-timeout-ms and --cutoff-hz (below Nyquist) "
                        "must be > 0\n");
        return -1;
    }
    o->lim.a_l0_m2 = o->a_l0;
    return 0;
}

/* the loop's release delay in real time: a histogram of 1 us bins up to 100 ms */
#define HIST_BINS 100001
static uint32_t hist[HIST_BINS];
static uint64_t periods, late_1ms;
static int64_t worst_ns;

static void note_delay(int64_t late_ns) {
    int64_t us = late_ns < 0 ? 0 : late_ns / 1000;
    hist[us < HIST_BINS ? us : HIST_BINS - 1]++;
    periods++;
    late_1ms += late_ns >= 1000000;
    if (late_ns > worst_ns) worst_ns = late_ns;
}

static long percentile_us(double q) {
    uint64_t want = (uint64_t)ceil(q * (double)periods), seen = 0;
    for (long i = 0; i < HIST_BINS; i++) {
        seen += hist[i];
        if (seen >= want && want > 0) return i;
    }
    return -1;
}

static void send_replies(int fd, const rl_rig *rig) {
    for (int i = 0; i < rig->n_replies; i++) {
        struct sockaddr_in to;
        const rl_reply *r = &rig->replies[i];
        memset(&to, 0, sizeof to);
        to.sin_family = AF_INET;
        memcpy(&to.sin_port, r->peer.addr + 2, 2);
        memcpy(&to.sin_addr, r->peer.addr + 4, 4);
        /* a client that is gone: its timeout handles it (ECONNREFUSED and the like) */
        (void)sendto(fd, r->data, r->len, 0, (struct sockaddr *)&to, sizeof to);
    }
}

static void drain(int fd, rl_rig *rig) {
    uint8_t buf[RL_MAX_FRAME + 1]; /* one more: a datagram that fills it is oversized */
    for (;;) {
        struct sockaddr_in from;
        socklen_t len = sizeof from;
        rl_peer peer;
        ssize_t n = recvfrom(fd, buf, sizeof buf, MSG_TRUNC, (struct sockaddr *)&from, &len);
        if (n < 0) return; /* EAGAIN: drained (or an error the next period retries) */
        memset(&peer, 0, sizeof peer);
        peer.len = 8;
        peer.addr[1] = (uint8_t)from.sin_family;
        memcpy(peer.addr + 2, &from.sin_port, 2);
        memcpy(peer.addr + 4, &from.sin_addr, 4);
        rl_rig_on_datagram(rig, buf, n > (ssize_t)sizeof buf ? sizeof buf : (size_t)n, &peer,
                           now_ns());
        send_replies(fd, rig);
    }
}

static void serve(int fd, rl_rig *rig, int realtime) {
    struct timespec due;
    int64_t next = now_ns();
    while (!stop_requested) {
        if (realtime) { /* the 1 kHz loop: sleep to the due time, then serve what arrived */
            int64_t t;
            next += RL_PERIOD_NS;
            due.tv_sec = (time_t)(next / 1000000000LL);
            due.tv_nsec = (long)(next % 1000000000LL);
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &due, NULL) == EINTR)
                if (stop_requested) return;
            t = now_ns();
            note_delay(t - next);
            /* missed periods are missed; the loop stays on its grid (a timer's) */
            if (t - next > RL_PERIOD_NS) next += (t - next) / RL_PERIOD_NS * RL_PERIOD_NS;
        } else { /* lockstep: a datagram at once, else the next period */
            struct pollfd p = {fd, POLLIN, 0};
            int64_t wait = rl_rig_next_wake_ns(rig, now_ns()) - now_ns();
            struct timespec ts = {0, wait > 0 ? (long)wait : 0};
            (void)ppoll(&p, 1, &ts, NULL);
        }
        drain(fd, rig);
        /* real time: the step on the period's due time (the timer's grid), not on the wake-up's
         * latency after it, so that no step is skipped by a wake-up earlier than the first */
        rl_rig_on_clock(rig, realtime ? next : now_ns());
        send_replies(fd, rig);
    }
}

int main(int argc, char **argv) {
    options o;
    static rl_rig rig;
    static rl_linear_rig hw;
    uint8_t key[RL_KEY_SIZE];
    double b[3], a[3];
    rl_rig_io io;
    struct sockaddr_in addr;
    socklen_t alen = sizeof addr;
    struct sigaction sa;
    int fd;
    if (parse(argc, argv, &o) != 0) return 2;
    if (load_key(o.key_file, key) != 0) return 2;
    logf_ = o.log ? fopen(o.log, "a") : stderr;
    if (logf_ == NULL) {
        fprintf(stderr, "rig_server: cannot open the log %s: %s\n", o.log, strerror(errno));
        return 2;
    }
    if (o.have_filter) {
        memcpy(b, o.filter, sizeof b);
        memcpy(a, o.filter + 3, sizeof a);
    } else {
        rl_butterworth2(o.cutoff_hz, o.lim.dt_s, b, a);
    }
    if (rl_linear_rig_init(&hw, o.stiffness, o.static_force, o.delay_ticks, b, a) != 0) {
        fprintf(stderr, "rig_server: a rig parameter is out of range\n");
        return 2;
    }
    io = rl_linear_rig_io(&hw);
    if (rl_rig_init(&rig, key, &o.lim, &io, o.realtime, (int64_t)llround(o.timeout_ms * 1e6),
                    random_bytes, NULL, log_event, NULL) != 0) {
        fprintf(stderr, "rig_server: a rig limit is out of range\n");
        return 2;
    }
    fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((uint16_t)o.port);
    if (fd < 0 || inet_pton(AF_INET, o.bind, &addr.sin_addr) != 1 ||
        bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        getsockname(fd, (struct sockaddr *)&addr, &alen) != 0) {
        fprintf(stderr, "rig_server: cannot listen on %s:%d: %s\n", o.bind, o.port,
                strerror(errno));
        return 2;
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: a signal ends the sleep */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        fprintf(logf_, "{\"t_ns\": %lld, \"event\": \"mlockall_not_applied\", \"why\": \"%s\"}\n",
                (long long)now_ns(), strerror(errno));
    if (o.rt_priority > 0) {
        struct sched_param sp = {.sched_priority = o.rt_priority};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
            fprintf(logf_,
                    "{\"t_ns\": %lld, \"event\": \"rt_priority_not_applied\", \"why\": \"%s\"}\n",
                    (long long)now_ns(), strerror(errno));
    }
    fprintf(logf_, "{\"t_ns\": %lld, \"event\": \"listening\", \"port\": %u, \"server\": \"c\", "
                   "\"crypto\": \"%s\"}\n",
            (long long)now_ns(), (unsigned)ntohs(addr.sin_port), rl_crypto_backend());
    fflush(logf_);
    if (o.ready) { /* written last: the orchestrator reads it as "listening" */
        char tmp[4096];
        FILE *f;
        snprintf(tmp, sizeof tmp, "%s.part", o.ready);
        f = fopen(tmp, "w");
        if (f == NULL || fprintf(f, "%u", (unsigned)ntohs(addr.sin_port)) < 0 || fclose(f) != 0 ||
            rename(tmp, o.ready) != 0) {
            fprintf(stderr, "rig_server: cannot write %s\n", o.ready);
            return 2;
        }
    }
    serve(fd, &rig, o.realtime);
    fprintf(logf_, "{\"t_ns\": %lld, \"event\": \"exit\", \"status\": \"%s\", \"rejected\": {",
            (long long)now_ns(), rl_status_name(rig.status));
    for (int i = 1, first = 1; i < RL_N_REJECT; i++) {
        if (!rig.rx.counts[i]) continue;
        fprintf(logf_, "%s\"%s\": %llu", first ? "" : ", ", rl_reject_name((rl_reject)i),
                (unsigned long long)rig.rx.counts[i]);
        first = 0;
    }
    fprintf(logf_,
            "}, \"accepted\": %llu, \"hello_refused\": %llu, \"overruns\": %llu, "
            "\"release_delay_us\": {\"periods\": %llu, \"p50\": %ld, \"p99\": %ld, "
            "\"max\": %lld, \"late_1ms\": %llu}}\n",
            (unsigned long long)rig.rx.accepted, (unsigned long long)rig.hello_refused,
            (unsigned long long)rig.overruns, (unsigned long long)periods,
            percentile_us(0.5), percentile_us(0.99), (long long)(worst_ns / 1000),
            (unsigned long long)late_1ms);
    fclose(logf_);
    close(fd);
    return 0;
}
