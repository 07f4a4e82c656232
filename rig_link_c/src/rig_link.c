/*
 * rig_link.c: frames, checks, the receiver and the rig controller of the rig link (C99).
 * The specification is docs/rig_link.md; every rule here mirrors the reference implementation
 * (test_rig_bridge/rig_link.py, emulator.py, rig.py), and tests/test_rig_link_c.py feeds both
 * the same datagrams.
 */
#include "rig_link.h"

#include <math.h>
#include <string.h>

/* ---- little-endian loads and stores (never a struct cast over the buffer) ---------------- */

static uint16_t ld16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t ld32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}
static uint64_t ld64(const uint8_t *p) {
    return (uint64_t)ld32(p) | ((uint64_t)ld32(p + 4) << 32);
}
static double ldf64(const uint8_t *p) {
    uint64_t u = ld64(p);
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}
static void st16(uint8_t *p, uint16_t v) {
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}
static void st32(uint8_t *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}
static void st64(uint8_t *p, uint64_t v) {
    for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i));
}
static void stf64(uint8_t *p, double d) {
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    st64(p, u);
}

static const uint8_t MAGIC[4] = {'A', 'S', 'R', 'L'};

static size_t frame_size(unsigned kind) {
    switch (kind) {
    case RL_HELLO: return RL_SIZE_HELLO;
    case RL_WELCOME: return RL_SIZE_WELCOME;
    case RL_COMMAND: return RL_SIZE_COMMAND;
    case RL_FEEDBACK: return RL_SIZE_FEEDBACK;
    case RL_BYE: return RL_SIZE_BYE;
    default: return 0;
    }
}

int rl_ct_equal(const uint8_t *a, const uint8_t *b, size_t n) {
    volatile uint8_t acc = 0;
    for (size_t i = 0; i < n; i++) acc |= (uint8_t)(a[i] ^ b[i]);
    return acc == 0;
}

/* ---- frames ------------------------------------------------------------------------------ */

static size_t finish(const uint8_t *key, rl_kind kind, uint64_t sid, uint64_t seq,
                     uint64_t t_ns, uint8_t *out) {
    size_t n = frame_size(kind);
    if (seq == 0 || (sid == 0) != (kind == RL_HELLO)) return 0;
    memcpy(out, MAGIC, 4);
    out[4] = RL_VERSION;
    out[5] = (uint8_t)kind;
    st16(out + 6, 0);
    st64(out + 8, sid);
    st64(out + 16, seq);
    st64(out + 24, t_ns);
    if (rl_hmac_sha256(key, RL_KEY_SIZE, out, n - RL_MAC_SIZE, out + n - RL_MAC_SIZE) != 0)
        return 0;
    return n;
}

size_t rl_encode_hello(const uint8_t key[RL_KEY_SIZE], uint64_t seq, uint64_t t_ns,
                       const uint8_t nonce[RL_NONCE_SIZE], uint8_t out[RL_SIZE_HELLO]) {
    memcpy(out + 32, nonce, RL_NONCE_SIZE);
    return finish(key, RL_HELLO, 0, seq, t_ns, out);
}

size_t rl_encode_welcome(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq,
                         uint64_t t_ns, const rl_handshake *hs, uint8_t out[RL_SIZE_WELCOME]) {
    memcpy(out + 32, hs->client_nonce, RL_NONCE_SIZE);
    memcpy(out + 48, hs->rig_nonce, RL_NONCE_SIZE);
    return finish(key, RL_WELCOME, sid, seq, t_ns, out);
}

size_t rl_encode_command(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq,
                         uint64_t t_ns, const rl_command *c, uint8_t out[RL_SIZE_COMMAND]) {
    st64(out + 32, c->tick);
    stf64(out + 40, c->z_set_m);
    stf64(out + 48, c->dz_set_mps);
    stf64(out + 56, c->delta_f_act_n);
    stf64(out + 64, c->a_l_m2);
    st32(out + 72, c->command_age_ticks);
    st32(out + 76, c->flags);
    return finish(key, RL_COMMAND, sid, seq, t_ns, out);
}

size_t rl_encode_feedback(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq,
                          uint64_t t_ns, const rl_feedback *f, uint8_t out[RL_SIZE_FEEDBACK]) {
    st64(out + 32, f->tick);
    st64(out + 40, f->echo_seq);
    st64(out + 48, f->echo_t_send_ns);
    stf64(out + 56, f->z_meas_m);
    stf64(out + 64, f->f_meas_n);
    stf64(out + 72, f->f_static_n);
    out[80] = f->status;
    out[81] = f->fault;
    st16(out + 82, f->interlock);
    st32(out + 84, 0);
    return finish(key, RL_FEEDBACK, sid, seq, t_ns, out);
}

size_t rl_encode_bye(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq, uint64_t t_ns,
                     uint8_t out[RL_SIZE_BYE]) {
    return finish(key, RL_BYE, sid, seq, t_ns, out);
}

static int travels_to(rl_role role, unsigned kind) {
    if (role == RL_ROLE_RIG) return kind == RL_HELLO || kind == RL_COMMAND || kind == RL_BYE;
    return kind == RL_WELCOME || kind == RL_FEEDBACK;
}

rl_reject rl_decode(const uint8_t key[RL_KEY_SIZE], const uint8_t *data, size_t n,
                    rl_role role, rl_datagram *out) {
    uint8_t mac[RL_MAC_SIZE];
    size_t expected;
    unsigned kind;
    /* 1 LENGTH */
    if (n < RL_HEADER_SIZE || n > RL_MAX_FRAME) return RL_REJECT_LENGTH;
    expected = frame_size(data[5]);
    if (expected != 0 && n != expected) return RL_REJECT_LENGTH;
    /* 2 MAGIC, 3 VERSION */
    if (memcmp(data, MAGIC, 4) != 0) return RL_REJECT_MAGIC;
    if (data[4] != RL_VERSION) return RL_REJECT_VERSION;
    /* 4 KIND */
    kind = data[5];
    if (expected == 0 || !travels_to(role, kind)) return RL_REJECT_KIND;
    /* 5 HMAC, compared in constant time */
    if (rl_hmac_sha256(key, RL_KEY_SIZE, data, n - RL_MAC_SIZE, mac) != 0 ||
        !rl_ct_equal(mac, data + n - RL_MAC_SIZE, RL_MAC_SIZE))
        return RL_REJECT_HMAC;
    memset(out, 0, sizeof *out);
    out->kind = (rl_kind)kind;
    out->flags = ld16(data + 6);
    out->session_id = ld64(data + 8);
    out->seq = ld64(data + 16);
    out->t_sender_ns = ld64(data + 24);
    switch (kind) {
    case RL_HELLO: memcpy(out->body.hs.client_nonce, data + 32, RL_NONCE_SIZE); break;
    case RL_WELCOME:
        memcpy(out->body.hs.client_nonce, data + 32, RL_NONCE_SIZE);
        memcpy(out->body.hs.rig_nonce, data + 48, RL_NONCE_SIZE);
        break;
    case RL_COMMAND: {
        rl_command *c = &out->body.cmd;
        c->tick = ld64(data + 32);
        c->z_set_m = ldf64(data + 40);
        c->dz_set_mps = ldf64(data + 48);
        c->delta_f_act_n = ldf64(data + 56);
        c->a_l_m2 = ldf64(data + 64);
        c->command_age_ticks = ld32(data + 72);
        c->flags = ld32(data + 76) & 0xFu;
        break;
    }
    case RL_FEEDBACK: {
        rl_feedback *f = &out->body.fb;
        /* 6 FIELD */
        if (data[80] > RL_MAX_STATUS || data[81] > RL_MAX_FAULT) return RL_REJECT_FIELD;
        f->tick = ld64(data + 32);
        f->echo_seq = ld64(data + 40);
        f->echo_t_send_ns = ld64(data + 48);
        f->z_meas_m = ldf64(data + 56);
        f->f_meas_n = ldf64(data + 64);
        f->f_static_n = ldf64(data + 72);
        f->status = data[80];
        f->fault = data[81];
        f->interlock = (uint16_t)(ld16(data + 82) & 0xFu);
        break;
    }
    default: break; /* BYE: no body */
    }
    return RL_OK;
}

uint64_t rl_session_id_of(const uint8_t key[RL_KEY_SIZE], const uint8_t nc[RL_NONCE_SIZE],
                          const uint8_t nr[RL_NONCE_SIZE]) {
    uint8_t msg[7 + 2 * RL_NONCE_SIZE], mac[RL_MAC_SIZE];
    memcpy(msg, "session", 7);
    memcpy(msg + 7, nc, RL_NONCE_SIZE);
    memcpy(msg + 7 + RL_NONCE_SIZE, nr, RL_NONCE_SIZE);
    if (rl_hmac_sha256(key, RL_KEY_SIZE, msg, sizeof msg, mac) != 0) return 0;
    return ld64(mac);
}

/* ---- receiver ---------------------------------------------------------------------------- */

void rl_receiver_init(rl_receiver *rx, const uint8_t key[RL_KEY_SIZE], rl_role role) {
    memset(rx, 0, sizeof *rx);
    memcpy(rx->key, key, RL_KEY_SIZE);
    rx->role = role;
}

void rl_receiver_set_session(rl_receiver *rx, uint64_t sid) {
    rx->has_session = sid != 0;
    rx->session_id = sid;
    rx->last_seq = 0;
    rx->has_pending = 0;
}

void rl_receiver_reset(rl_receiver *rx) {
    rl_receiver_set_session(rx, 0);
    rx->n_offers = 0;
}

static int offer_index(const rl_receiver *rx, uint64_t sid) {
    for (int i = 0; i < rx->n_offers; i++)
        if (rx->offers[i] == sid) return i;
    return -1;
}

void rl_receiver_withdraw(rl_receiver *rx, uint64_t sid) {
    int i = offer_index(rx, sid);
    if (i < 0) return;
    memmove(rx->offers + i, rx->offers + i + 1, (size_t)(rx->n_offers - i - 1) * sizeof(uint64_t));
    rx->n_offers--;
}

uint64_t rl_receiver_offer(rl_receiver *rx, uint64_t sid) {
    uint64_t oldest = 0;
    if (sid == 0 || rx->role != RL_ROLE_RIG) return 0;
    rl_receiver_withdraw(rx, sid);
    if (rx->n_offers == RL_MAX_OFFERS) {
        oldest = rx->offers[0];
        rl_receiver_withdraw(rx, oldest);
    }
    rx->offers[rx->n_offers++] = sid;
    return oldest;
}

void rl_receiver_expect_welcome(rl_receiver *rx, const uint8_t nonce[RL_NONCE_SIZE]) {
    rl_receiver_set_session(rx, 0);
    rx->has_pending = 1;
    memcpy(rx->pending_nonce, nonce, RL_NONCE_SIZE);
}

static rl_reject check_session(rl_receiver *rx, const rl_datagram *d) {
    if (d->kind == RL_HELLO) return d->session_id != 0 ? RL_REJECT_SESSION : RL_OK;
    if (d->kind == RL_WELCOME) {
        uint64_t sid;
        if (!rx->has_pending) return RL_REJECT_SESSION;
        if (!rl_ct_equal(d->body.hs.client_nonce, rx->pending_nonce, RL_NONCE_SIZE))
            return RL_REJECT_SESSION;
        sid = rl_session_id_of(rx->key, rx->pending_nonce, d->body.hs.rig_nonce);
        if (d->session_id != sid || sid == 0) return RL_REJECT_SESSION;
        rx->has_session = 1;
        rx->session_id = sid;
        rx->last_seq = d->seq;
        rx->has_pending = 0;
        return RL_OK;
    }
    if (d->kind == RL_COMMAND && offer_index(rx, d->session_id) >= 0) {
        if (d->seq == 0) return RL_REJECT_SEQUENCE;
        /* every check passed: the offered session opens, the other offers are withdrawn */
        rl_receiver_set_session(rx, d->session_id);
        rx->n_offers = 0;
        rx->last_seq = d->seq;
        return RL_OK;
    }
    if (!rx->has_session || d->session_id != rx->session_id) return RL_REJECT_SESSION;
    if (d->seq <= rx->last_seq) return RL_REJECT_SEQUENCE;
    rx->last_seq = d->seq;
    if (d->kind == RL_BYE) rl_receiver_reset(rx);
    return RL_OK;
}

rl_reject rl_receiver_accept(rl_receiver *rx, const uint8_t *data, size_t n, rl_datagram *out) {
    rl_datagram d;
    rl_reject r = rl_decode(rx->key, data, n, rx->role, &d);
    if (r == RL_OK) r = check_session(rx, &d);
    if (r != RL_OK) {
        rx->counts[r]++;
        return r;
    }
    rx->accepted++;
    if (out) *out = d;
    return RL_OK;
}

/* ---- names ------------------------------------------------------------------------------- */

const char *rl_reject_name(rl_reject r) {
    static const char *const names[RL_N_REJECT] = {"OK",   "LENGTH", "MAGIC",   "VERSION", "KIND",
                                                   "HMAC", "FIELD",  "SESSION", "SEQUENCE"};
    return (unsigned)r < RL_N_REJECT ? names[r] : "?";
}

const char *rl_status_name(rl_status s) {
    static const char *const names[] = {"RUNNING", "SAFE_HOLD", "SAFE_RAMP", "STOPPED"};
    return (unsigned)s <= RL_MAX_STATUS ? names[s] : "?";
}

const char *rl_fault_name(rl_fault f) {
    static const char *const names[] = {"NONE",           "TRAVEL_LIMIT",   "FORCE_LIMIT",
                                        "STALE_COMMAND",  "INVALID_COMMAND", "EMERGENCY_STOP",
                                        "ACTUATOR_FAULT", "LINK_LOST",      "FOREIGN_WRITER"};
    return (unsigned)f <= RL_MAX_FAULT ? names[f] : "?";
}

/* ---- the rig controller ------------------------------------------------------------------ */

static void emit(rl_rig *rig, rl_event_kind kind, int64_t now_ns, const rl_peer *peer,
                 int64_t last_command_ns) {
    rl_event ev;
    if (!rig->log) return;
    memset(&ev, 0, sizeof ev);
    ev.kind = kind;
    ev.t_ns = now_ns;
    ev.peer = peer;
    ev.status = rig->status;
    ev.fault = rig->fault;
    ev.tick = rig->tick;
    ev.last_command_ns = last_command_ns;
    rig->log(rig->log_ctx, &ev);
}

static int same_peer(const rl_peer *a, const rl_peer *b) {
    return a->len == b->len && memcmp(a->addr, b->addr, a->len) == 0;
}

static rl_reply *next_reply(rl_rig *rig, const rl_peer *peer) {
    rl_reply *r;
    if (rig->n_replies == RL_MAX_REPLIES) return NULL;
    r = &rig->replies[rig->n_replies];
    r->peer = *peer;
    return r;
}

static void send_feedback(rl_rig *rig, const rl_feedback *fb, int64_t now_ns) {
    rl_reply *r = next_reply(rig, &rig->peer);
    if (r == NULL || !rig->has_session) return;
    r->len = rl_encode_feedback(rig->key, rig->sid, rig->next_seq, (uint64_t)now_ns, fb,
                                r->data);
    if (r->len) {
        rig->next_seq++;
        rig->n_replies++;
    }
}

int rl_rig_init(rl_rig *rig, const uint8_t key[RL_KEY_SIZE], const rl_limits *lim,
                const rl_rig_io *io, int realtime, int64_t command_timeout_ns,
                int (*random)(void *, uint8_t *, size_t), void *random_ctx,
                void (*log)(void *, const rl_event *), void *log_ctx) {
    if (!(lim->dt_s > 0) || !(lim->travel_limit_m > 0) || !(lim->force_limit_n > 0) ||
        lim->hold_ticks < 0 || !(lim->ramp_speed_mps > 0) || lim->watchdog_ticks < 1 ||
        command_timeout_ns <= 0 || random == NULL || io->write_setpoint == NULL ||
        io->read_sensors == NULL)
        return -1;
    memset(rig, 0, sizeof *rig);
    memcpy(rig->key, key, RL_KEY_SIZE);
    rig->lim = *lim;
    rig->io = *io;
    rig->realtime = realtime;
    rig->timeout_ns = command_timeout_ns;
    rig->random = random;
    rig->random_ctx = random_ctx;
    rig->log = log;
    rig->log_ctx = log_ctx;
    rl_receiver_init(&rig->rx, key, RL_ROLE_RIG);
    rig->tick = -1;
    rig->status = RL_RUNNING;
    rig->last_status = RL_RUNNING;
    return 0;
}

void rl_rig_trip(rl_rig *rig, rl_fault fault) {
    if (rig->status == RL_RUNNING) {
        rig->status = RL_SAFE_HOLD;
        rig->fault = fault;
        rig->hold_left = rig->lim.hold_ticks;
    }
}

/* the set-point for the machine, clipped to the travel limit; trips on every fault */
static double checked_setpoint(rl_rig *rig, double z_set, int64_t age, double df, double a_l,
                               int actuator_fault, int estop) {
    double z_cmd;
    if (estop) rl_rig_trip(rig, RL_FAULT_EMERGENCY_STOP);
    if (!(isfinite(z_set) && isfinite(df) && isfinite(a_l))) {
        rl_rig_trip(rig, RL_FAULT_INVALID_COMMAND);
        z_cmd = rig->z_applied;
    } else {
        z_cmd = z_set;
    }
    if (age > rig->lim.watchdog_ticks) rl_rig_trip(rig, RL_FAULT_STALE_COMMAND);
    if (actuator_fault) rl_rig_trip(rig, RL_FAULT_ACTUATOR_FAULT);
    if (fabs(z_cmd) > rig->lim.travel_limit_m) {
        rl_rig_trip(rig, RL_FAULT_TRAVEL_LIMIT);
        z_cmd = copysign(rig->lim.travel_limit_m, z_cmd);
    }
    return z_cmd;
}

/* the applied compression: the machine's, or the safe state's hold and ramp */
static double safe_move(rl_rig *rig, double z_machine) {
    if (rig->status == RL_RUNNING) {
        rig->z_applied = z_machine;
    } else if (rig->status == RL_SAFE_HOLD) {
        if (rig->hold_left <= 0) rig->status = RL_SAFE_RAMP;
        rig->hold_left -= 1;
    }
    if (rig->status == RL_SAFE_RAMP) {
        double step = rig->lim.ramp_speed_mps * rig->lim.dt_s;
        if (fabs(rig->z_applied) <= step) {
            rig->z_applied = 0.0;
            rig->status = RL_STOPPED;
        } else {
            rig->z_applied -= copysign(step, rig->z_applied);
        }
    }
    return rig->z_applied;
}

static void cache_put(rl_rig *rig, const rl_feedback *fb) {
    for (int i = 0; i < rig->cache_n; i++) {
        rl_cached *c = &rig->cache[(rig->cache_head + i) % RL_CACHE_TICKS];
        if (c->tick == fb->tick) { /* updated in place, as an OrderedDict's existing key */
            c->fb = *fb;
            return;
        }
    }
    if (rig->cache_n == RL_CACHE_TICKS) { /* the oldest goes */
        rig->cache_head = (rig->cache_head + 1) % RL_CACHE_TICKS;
        rig->cache_n--;
    }
    rl_cached *c = &rig->cache[(rig->cache_head + rig->cache_n) % RL_CACHE_TICKS];
    c->tick = fb->tick;
    c->fb = *fb;
    rig->cache_n++;
}

static const rl_feedback *cache_get(const rl_rig *rig, uint64_t tick) {
    for (int i = 0; i < rig->cache_n; i++) {
        const rl_cached *c = &rig->cache[(rig->cache_head + i) % RL_CACHE_TICKS];
        if (c->tick == tick) return &c->fb;
    }
    return NULL;
}

/* one sample of the rig (emulator.RigEmulator._step with TestRig.step) */
static rl_feedback step(rl_rig *rig, const rl_command *cmd, int64_t age, int64_t now_ns) {
    double z, df, a_l, z_cmd, z_app, f_meas;
    int fault = 0, estop = 0;
    rl_feedback fb;
    if (cmd == NULL || rig->self_stepping) {
        z = 0.0;
        df = 0.0;
        a_l = rig->lim.a_l0_m2;
        age = (int64_t)1 << 31;
        if (cmd != NULL) {
            z = cmd->z_set_m;
            df = cmd->delta_f_act_n;
            a_l = cmd->a_l_m2;
        }
    } else {
        z = cmd->z_set_m;
        df = cmd->delta_f_act_n;
        a_l = cmd->a_l_m2;
        fault = (cmd->flags & RL_CMD_ACTUATOR_FAULT) != 0;
        estop = (cmd->flags & RL_CMD_ESTOP) != 0;
    }
    z_cmd = checked_setpoint(rig, z, age, df, a_l, fault, estop);
    z_app = safe_move(rig, rig->io.write_setpoint(rig->io.ctx, z_cmd));
    /* the actuator belongs to the air spring, not to the rig: its force acts in every state */
    f_meas = rig->io.read_sensors(rig->io.ctx, z_app, df, a_l);
    if (fabs(f_meas - rig->io.f_static_n) > rig->lim.force_limit_n)
        rl_rig_trip(rig, RL_FAULT_FORCE_LIMIT);
    /* the interlocks the fault names, and the status change on the log */
    if (rig->fault == RL_FAULT_TRAVEL_LIMIT) rig->interlock |= RL_IL_TRAVEL_LIMIT;
    if (rig->fault == RL_FAULT_FORCE_LIMIT) rig->interlock |= RL_IL_FORCE_LIMIT;
    if (rig->fault == RL_FAULT_EMERGENCY_STOP) rig->interlock |= RL_IL_ESTOP_LATCHED;
    if (rig->status != rig->last_status) {
        rig->last_status = rig->status;
        emit(rig, RL_EV_STATUS, now_ns, NULL, 0);
    }
    memset(&fb, 0, sizeof fb);
    fb.tick = rig->tick > 0 ? (uint64_t)rig->tick : 0;
    fb.echo_seq = rig->newest_seq;
    fb.echo_t_send_ns = rig->newest_t_send;
    fb.z_meas_m = z_app;
    fb.f_meas_n = isfinite(f_meas) ? f_meas : 0.0;
    fb.f_static_n = rig->io.f_static_n;
    fb.status = (uint8_t)rig->status;
    fb.fault = (uint8_t)rig->fault;
    fb.interlock = rig->interlock;
    rig->last_feedback = fb;
    rig->has_last_feedback = 1;
    if (rig->has_session && !rig->self_stepping) cache_put(rig, &fb);
    return fb;
}

static int live(const rl_rig *rig, int64_t now_ns) {
    return rig->has_session && now_ns - rig->last_valid_ns <= rig->timeout_ns;
}

static void end_session(rl_rig *rig, int64_t now_ns, rl_event_kind why, int reset_receiver) {
    int64_t last = rig->has_session ? rig->last_valid_ns : now_ns;
    rig->has_session = 0;
    rig->cache_n = 0;
    rig->cache_head = 0;
    if (reset_receiver) rl_receiver_reset(&rig->rx);
    rl_rig_trip(rig, RL_FAULT_STALE_COMMAND);
    rig->self_stepping = 1;
    /* the safe stop steps on the rig's own clock: in real time its grid runs on */
    if (!rig->realtime || rig->next_step_ns == 0) rig->next_step_ns = now_ns;
    emit(rig, why, now_ns, NULL, last);
}

static void drop_offer(rl_rig *rig, int i) {
    memmove(rig->offers + i, rig->offers + i + 1,
            (size_t)(rig->n_offers - i - 1) * sizeof(rl_offer));
    rig->n_offers--;
}

static int rig_offer_index(const rl_rig *rig, uint64_t sid) {
    for (int i = 0; i < rig->n_offers; i++)
        if (rig->offers[i].sid == sid) return i;
    return -1;
}

static void hello(rl_rig *rig, const rl_datagram *d, const rl_peer *peer, int64_t now_ns) {
    rl_handshake hs;
    uint64_t sid = 0, withdrawn;
    rl_reply *r;
    if (live(rig, now_ns)) {
        rig->hello_refused++;
        return;
    }
    memcpy(hs.client_nonce, d->body.hs.client_nonce, RL_NONCE_SIZE);
    while (sid == 0) { /* a rig nonce whose session id would be 0 is drawn again */
        if (rig->random(rig->random_ctx, hs.rig_nonce, RL_NONCE_SIZE) != 0) {
            rig->random_failures++;
            return; /* no fresh nonce, no offer */
        }
        sid = rl_session_id_of(rig->key, hs.client_nonce, hs.rig_nonce);
    }
    /* one offer per address: a new HELLO from there replaces that address's offer */
    for (int i = rig->n_offers - 1; i >= 0; i--) {
        if (same_peer(&rig->offers[i].peer, peer)) {
            rl_receiver_withdraw(&rig->rx, rig->offers[i].sid);
            drop_offer(rig, i);
        }
    }
    withdrawn = rl_receiver_offer(&rig->rx, sid);
    if (withdrawn != 0) {
        int i = rig_offer_index(rig, withdrawn);
        if (i >= 0) drop_offer(rig, i);
    }
    {
        int i = rig_offer_index(rig, sid);
        if (i >= 0) drop_offer(rig, i);
    }
    if (rig->n_offers == RL_MAX_OFFERS) drop_offer(rig, 0);
    rig->offers[rig->n_offers].sid = sid;
    rig->offers[rig->n_offers].peer = *peer;
    rig->offers[rig->n_offers].t_ns = now_ns;
    rig->n_offers++;
    emit(rig, RL_EV_OFFER, now_ns, peer, 0);
    r = next_reply(rig, peer);
    if (r == NULL) return;
    r->len = rl_encode_welcome(rig->key, sid, 1, (uint64_t)now_ns, &hs, r->data);
    if (r->len) rig->n_replies++;
}

/* the receiver opened offered session `sid` on its first valid COMMAND */
static void open_session(rl_rig *rig, uint64_t sid, int64_t now_ns) {
    int i = rig_offer_index(rig, sid);
    rl_peer peer;
    if (i >= 0) peer = rig->offers[i].peer;
    rig->n_offers = 0;
    if (i < 0 || !rig->rx.has_session || rig->rx.session_id != sid) return;
    if (rig->has_session) end_session(rig, now_ns, RL_EV_REPLACED, 0);
    rig->has_session = 1;
    rig->peer = peer;
    rig->sid = sid;
    rig->last_valid_ns = now_ns;
    rig->cache_n = 0;
    rig->cache_head = 0;
    rig->next_seq = 2; /* the WELCOME was seq 1 */
    emit(rig, RL_EV_SESSION, now_ns, &peer, 0);
}

static void command(rl_rig *rig, const rl_datagram *d, int64_t now_ns) {
    const rl_command *cmd = &d->body.cmd;
    const rl_feedback *cached;
    int rearm = (cmd->flags & RL_CMD_REARM) && !(cmd->flags & RL_CMD_ESTOP);
    if (rearm && rig->status == RL_STOPPED) {
        rig->status = RL_RUNNING; /* a new rig: the safe state, the machine, the filter */
        rig->fault = RL_FAULT_NONE;
        rig->z_applied = 0.0;
        rig->hold_left = 0; /* (the log's last status stays: RUNNING is logged at the next step) */
        if (rig->io.reset) rig->io.reset(rig->io.ctx);
        rig->interlock = 0;
        rig->self_stepping = 0; /* the safe-state sequence ends here, and only here */
        emit(rig, RL_EV_REARMED, now_ns, NULL, 0);
    }
    rig->newest = *cmd;
    rig->has_newest = 1;
    rig->newest_seq = d->seq;
    rig->newest_t_send = d->t_sender_ns;
    if (rig->realtime) {
        rig->since_cmd = 0;
        return;
    }
    if (rig->self_stepping) { /* answered with the rig's state; nothing is stepped */
        if (rig->has_last_feedback) send_feedback(rig, &rig->last_feedback, now_ns);
        return;
    }
    cached = cache_get(rig, cmd->tick);
    if (cached != NULL) { /* a retransmission: the same answer again, nothing stepped */
        rl_feedback fb = *cached;
        send_feedback(rig, &fb, now_ns);
        return;
    }
    if ((int64_t)cmd->tick <= rig->tick) return; /* older than the newest stepped */
    rig->tick = (int64_t)cmd->tick;
    {
        rl_feedback fb = step(rig, cmd, (int64_t)cmd->command_age_ticks, now_ns);
        send_feedback(rig, &fb, now_ns);
    }
}

void rl_rig_on_datagram(rl_rig *rig, const uint8_t *data, size_t n, const rl_peer *peer,
                        int64_t now_ns) {
    rl_datagram d;
    rig->n_replies = 0;
    if (rl_receiver_accept(&rig->rx, data, n, &d) != RL_OK) return;
    if (d.kind == RL_HELLO) {
        hello(rig, &d, peer, now_ns);
        return;
    }
    if (!rig->has_session || !rig->rx.has_session || rig->sid != rig->rx.session_id)
        open_session(rig, d.session_id, now_ns);
    if (!rig->has_session || !same_peer(peer, &rig->peer)) return;
    if (d.kind == RL_BYE) {
        end_session(rig, now_ns, RL_EV_BYE, 1);
        return;
    }
    rig->last_valid_ns = now_ns;
    command(rig, &d, now_ns);
}

void rl_rig_on_clock(rl_rig *rig, int64_t now_ns) {
    int own;
    rig->n_replies = 0;
    if (rig->has_session && !live(rig, now_ns)) {
        rig->interlock |= RL_IL_COMMAND_TIMEOUT;
        end_session(rig, now_ns, RL_EV_COMMAND_TIMEOUT, 1);
    }
    for (int i = rig->n_offers - 1; i >= 0; i--) {
        if (now_ns - rig->offers[i].t_ns > RL_OFFER_GRACE_NS) { /* an offer nobody took */
            rl_receiver_withdraw(&rig->rx, rig->offers[i].sid);
            drop_offer(rig, i);
        }
    }
    own = rig->self_stepping || (rig->realtime && rig->has_newest);
    if (!own || (rig->status == RL_STOPPED && rig->self_stepping)) return;
    while (now_ns >= rig->next_step_ns && rig->n_replies < RL_MAX_REPLIES) {
        rl_feedback fb;
        if (rig->next_step_ns == 0) {
            rig->next_step_ns = now_ns; /* the first step: the clock's grid starts here */
        } else if (now_ns - rig->next_step_ns > RL_PERIOD_NS) {
            /* late by more than a period: the missed cycles are missed, no catch-up burst,
             * and the steps stay on the clock's grid (as a timer interrupt's do) */
            rig->overruns++;
            rig->next_step_ns += (now_ns - rig->next_step_ns) / RL_PERIOD_NS * RL_PERIOD_NS;
        }
        rig->next_step_ns += RL_PERIOD_NS;
        if (!rig->self_stepping && rig->has_newest) rig->tick = (int64_t)rig->newest.tick;
        fb = step(rig, rig->has_newest ? &rig->newest : NULL,
                  rig->has_newest ? (int64_t)rig->newest.command_age_ticks + rig->since_cmd : 0,
                  now_ns);
        rig->since_cmd++;
        if (rig->has_session && (rig->realtime || !rig->self_stepping))
            send_feedback(rig, &fb, now_ns);
    }
}

int64_t rl_rig_next_wake_ns(const rl_rig *rig, int64_t now_ns) {
    int stepping = rig->self_stepping && rig->status != RL_STOPPED;
    if (stepping || (rig->realtime && rig->has_newest && !rig->self_stepping)) {
        int64_t t = rig->next_step_ns > now_ns ? rig->next_step_ns : now_ns;
        return t < now_ns + RL_PERIOD_NS ? t : now_ns + RL_PERIOD_NS;
    }
    return now_ns + RL_PERIOD_NS;
}

/* ---- the example I/O: the virtual rig's linear case -------------------------------------- */

void rl_butterworth2(double cutoff_hz, double dt_s, double b[3], double a[3]) {
    /* analog prototype s^2 + sqrt2 s + 1 at the pre-warped frequency, bilinear transform */
    const double pi = 3.14159265358979323846;
    double fs = 1.0 / dt_s;
    double warped = 2.0 * fs * tan(pi * cutoff_hz / fs);
    double k = warped / (2.0 * fs);
    double k2 = k * k, sq2k = sqrt(2.0) * k, norm = 1.0 + sq2k + k2;
    b[0] = k2 / norm;
    b[1] = 2.0 * b[0];
    b[2] = b[0];
    a[0] = 1.0;
    a[1] = 2.0 * (k2 - 1.0) / norm;
    a[2] = (1.0 - sq2k + k2) / norm;
}

static void filter_start(rl_linear_rig *r) {
    const double *b = r->b_init, *a = r->a_init;
    double x0 = r->static_force_n, dc, y0;
    r->b0 = b[0];
    r->b1 = b[1];
    r->b2 = b[2];
    r->a1 = a[0];
    r->a2 = a[1];
    /* states such that a constant input x0 gives the constant output dc * x0 */
    dc = (r->b0 + r->b1 + r->b2) / (1 + r->a1 + r->a2);
    y0 = dc * x0;
    r->s2 = r->b2 * x0 - r->a2 * y0;
    r->s1 = r->b1 * x0 - r->a1 * y0 + r->s2;
}

static void linear_reset(void *ctx) {
    rl_linear_rig *r = ctx;
    for (int i = 0; i < r->delay_ticks; i++) r->buf[i] = 0.0;
    r->head = 0;
    filter_start(r);
}

int rl_linear_rig_init(rl_linear_rig *r, double stiffness_n_per_m, double static_force_n,
                       int delay_ticks, const double b[3], const double a[3]) {
    if (delay_ticks < 0 || delay_ticks > RL_MAX_DELAY || !(stiffness_n_per_m >= 0) ||
        !(static_force_n >= 0) || !(a[0] != 0))
        return -1;
    memset(r, 0, sizeof *r);
    r->stiffness_n_per_m = stiffness_n_per_m;
    r->static_force_n = static_force_n;
    r->delay_ticks = delay_ticks;
    for (int i = 0; i < 3; i++) r->b_init[i] = b[i] / a[0];
    r->a_init[0] = a[1] / a[0];
    r->a_init[1] = a[2] / a[0];
    linear_reset(r);
    return 0;
}

/* the machine: out_k = in_{k - delay} (0 for the first `delay` samples) */
static double linear_write_setpoint(void *ctx, double z_set_m) {
    rl_linear_rig *r = ctx;
    double out;
    if (r->delay_ticks == 0) return z_set_m;
    out = r->buf[r->head];
    r->buf[r->head] = z_set_m;
    r->head = (r->head + 1) % r->delay_ticks;
    return out;
}

/* eq. (7), F = F_0 + c z + dF_Act, through the 170 Hz filter (the same operations, in the
 * same order, as rig.py: built with -ffp-contract=off, so no fused multiply-add) */
static double linear_read_sensors(void *ctx, double z, double df, double a_l) {
    rl_linear_rig *r = ctx;
    double x = r->static_force_n + r->stiffness_n_per_m * z + df, y;
    (void)a_l;
    y = r->b0 * x + r->s1;
    r->s1 = r->b1 * x - r->a1 * y + r->s2;
    r->s2 = r->b2 * x - r->a2 * y;
    return y;
}

rl_rig_io rl_linear_rig_io(rl_linear_rig *r) {
    rl_rig_io io;
    io.ctx = r;
    io.write_setpoint = linear_write_setpoint;
    io.read_sensors = linear_read_sensors;
    io.reset = linear_reset;
    io.f_static_n = r->static_force_n;
    return io;
}
