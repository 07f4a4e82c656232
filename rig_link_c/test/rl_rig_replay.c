/* rl_rig_replay: feeds a script of datagrams (each with its source and time) and clock ticks
 * to rl_rig over the example's linear rig, and prints every reply and log event, for
 * tests/test_rig_link_c.py to compare with test_rig_bridge.emulator.RigEmulator fed the same
 * script (with the same rig nonces).
 *
 * Script (stdin), one operation per line:
 *   K <64 hex>                    key
 *   P <name> <value>              a rig parameter (before I): delay stiffness static_force
 *                                 travel force_limit hold ramp watchdog a_l0 b0 b1 b2 a0 a1 a2
 *                                 (values as C99 hex or decimal floats)
 *   I <realtime 0|1> <timeout_ns> the rig, initialized
 *   N <32 hex>                    the next rig nonce the "random source" gives
 *   D <peer> <now_ns> <hex>       a datagram from peer number <peer>   -> replies, events
 *   T <now_ns>                    the clock                            -> replies, events
 *   S                             the state -> "S status fault interlock hello_refused
 *                                 overruns tick self_stepping session"
 * Output: "E <event> <status> <tick>" per log event, "R <peer> <hex>" per reply.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rig_link.h"

#define LINE_MAX_LEN 4096
#define MAX_NONCES 64

static uint8_t nonces[MAX_NONCES][RL_NONCE_SIZE];
static int n_nonces, next_nonce;

static size_t unhex(const char *hex, uint8_t *out, size_t max) {
    size_t n = 0;
    while (hex[0] && hex[1] && hex[0] != '\n' && hex[0] != ' ' && n < max) {
        unsigned v;
        if (sscanf(hex, "%2x", &v) != 1) break;
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

static int scripted_random(void *ctx, uint8_t *buf, size_t n) {
    (void)ctx;
    if (next_nonce == n_nonces || n != RL_NONCE_SIZE) return -1;
    memcpy(buf, nonces[next_nonce++ % MAX_NONCES], n);
    return 0;
}

static const char *const EVENTS[] = {"",        "offer", "session",        "status",
                                     "rearmed", "bye",   "command_timeout", "replaced"};

static void log_event(void *ctx, const rl_event *ev) {
    (void)ctx;
    printf("E %s %s %lld\n", EVENTS[ev->kind], rl_status_name(ev->status), (long long)ev->tick);
}

static void peer_of(int id, rl_peer *p) {
    memset(p, 0, sizeof *p);
    p->len = 4;
    memcpy(p->addr, &id, sizeof id);
}

static void replies(const rl_rig *rig) {
    for (int i = 0; i < rig->n_replies; i++) {
        int id;
        memcpy(&id, rig->replies[i].peer.addr, sizeof id);
        printf("R %d ", id);
        for (size_t j = 0; j < rig->replies[i].len; j++) printf("%02x", rig->replies[i].data[j]);
        printf("\n");
    }
}

int main(void) {
    static char line[LINE_MAX_LEN];
    static rl_rig rig;
    static rl_linear_rig hw;
    uint8_t key[RL_KEY_SIZE] = {0}, buf[LINE_MAX_LEN / 2];
    double f[6] = {0.16, 0.32, 0.16, 1.0, -0.59, 0.23};
    double stiffness = 10000.0, static_force = 2843.9285;
    int delay = 10;
    rl_limits lim = {1e-3, 0.07, 6000.0, 200, 0.02, 20, 0.0022};
    while (fgets(line, sizeof line, stdin) != NULL) {
        char name[32];
        char *rest;
        switch (line[0]) {
        case 'K': unhex(line + 2, key, RL_KEY_SIZE); break;
        case 'P': {
            double v;
            if (sscanf(line + 2, "%31s", name) != 1) break;
            v = strtod(line + 3 + strlen(name), NULL);
            if (!strcmp(name, "delay")) delay = (int)v;
            else if (!strcmp(name, "stiffness")) stiffness = v;
            else if (!strcmp(name, "static_force")) static_force = v;
            else if (!strcmp(name, "travel")) lim.travel_limit_m = v;
            else if (!strcmp(name, "force_limit")) lim.force_limit_n = v;
            else if (!strcmp(name, "hold")) lim.hold_ticks = (int64_t)v;
            else if (!strcmp(name, "ramp")) lim.ramp_speed_mps = v;
            else if (!strcmp(name, "watchdog")) lim.watchdog_ticks = (int64_t)v;
            else if (!strcmp(name, "a_l0")) lim.a_l0_m2 = v;
            else if (name[0] == 'b' || name[0] == 'a') f[(name[0] == 'a' ? 3 : 0) + (name[1] - '0')] = v;
            break;
        }
        case 'I': {
            int realtime = 0;
            long long timeout = 0;
            rl_rig_io io;
            sscanf(line + 2, "%d %lld", &realtime, &timeout);
            if (rl_linear_rig_init(&hw, stiffness, static_force, delay, f, f + 3) != 0) return 2;
            io = rl_linear_rig_io(&hw);
            if (rl_rig_init(&rig, key, &lim, &io, realtime, timeout, scripted_random, NULL,
                            log_event, NULL) != 0)
                return 2;
            break;
        }
        case 'N': /* a ring of the nonces not yet drawn */
            if (n_nonces - next_nonce < MAX_NONCES)
                unhex(line + 2, nonces[n_nonces++ % MAX_NONCES], RL_NONCE_SIZE);
            break;
        case 'D': {
            int id;
            long long now;
            rl_peer peer;
            size_t n;
            id = (int)strtol(line + 2, &rest, 10);
            now = strtoll(rest, &rest, 10);
            n = unhex(rest + 1, buf, sizeof buf);
            peer_of(id, &peer);
            rl_rig_on_datagram(&rig, buf, n, &peer, now);
            replies(&rig);
            break;
        }
        case 'T':
            rl_rig_on_clock(&rig, strtoll(line + 2, NULL, 10));
            replies(&rig);
            break;
        case 'S':
            printf("S %s %s %u %llu %llu %lld %d %d\n", rl_status_name(rig.status),
                   rl_fault_name(rig.fault), (unsigned)rig.interlock,
                   (unsigned long long)rig.hello_refused, (unsigned long long)rig.overruns,
                   (long long)rig.tick, rig.self_stepping, rig.has_session);
            break;
        default: break;
        }
        fflush(stdout);
    }
    return 0;
}
