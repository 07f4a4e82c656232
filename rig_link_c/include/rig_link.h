/*
 * rig_link.h: the rig side of the rig link (docs/rig_link.md, protocol 1.1), in C99.
 *
 * For a rig's real-time target: no heap, no threads, no clock of its own (every call that
 * needs the time takes `now_ns`, the caller's monotonic clock), no I/O (the caller hands in
 * the datagrams it received and sends the replies it gets back), no random source of its own
 * (the caller's cryptographic generator fills the nonces). Every state lives in structures the
 * caller allocates (statically, on a target). HMAC-SHA256 comes from a vetted library behind
 * rl_hmac_sha256() (rl_crypto_openssl.c or rl_crypto_mbedtls.c, chosen at build time).
 *
 * Layers, as in the reference implementation test_rig_bridge/rig_link.py:
 *   rl_encode_* / rl_decode   one frame to / from bytes; the stateless checks 1..6
 *   rl_receiver               the session checks 7..8 and a counter per reason
 *   rl_rig                    the rig controller: offers, the session, the command timeout, the
 *                             safe-state sequence (hold, ramp, stop), the lockstep cache; the
 *                             rig's own hardware behind rl_rig_io (two functions)
 */
#ifndef RIG_LINK_H
#define RIG_LINK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define RL_VERSION 1
#define RL_KEY_SIZE 32
#define RL_NONCE_SIZE 16
#define RL_MAC_SIZE 32
#define RL_HEADER_SIZE 32
#define RL_MAX_FRAME 120
#define RL_MAX_OFFERS 8
#define RL_CACHE_TICKS 64
#define RL_MAX_REPLIES 8
#define RL_PEER_MAX 32
/* an offer nobody takes expires after this long [ns] (a graph's start-up may take seconds) */
#define RL_OFFER_GRACE_NS (120LL * 1000000000LL)
#define RL_PERIOD_NS 1000000LL

typedef enum { RL_HELLO = 1, RL_WELCOME = 2, RL_COMMAND = 3, RL_FEEDBACK = 4, RL_BYE = 5 } rl_kind;

/* frame sizes per kind [bytes] */
enum {
    RL_SIZE_HELLO = 80,
    RL_SIZE_WELCOME = 96,
    RL_SIZE_COMMAND = 112,
    RL_SIZE_FEEDBACK = 120,
    RL_SIZE_BYE = 64
};

/* why a datagram was dropped: the checks on receipt, in their order (0: accepted) */
typedef enum {
    RL_OK = 0,
    RL_REJECT_LENGTH = 1,
    RL_REJECT_MAGIC = 2,
    RL_REJECT_VERSION = 3,
    RL_REJECT_KIND = 4,
    RL_REJECT_HMAC = 5,
    RL_REJECT_FIELD = 6,
    RL_REJECT_SESSION = 7,
    RL_REJECT_SEQUENCE = 8
} rl_reject;
#define RL_N_REJECT 9 /* counters are indexed by rl_reject; [0] is unused */

typedef enum { RL_ROLE_CLIENT = 0, RL_ROLE_RIG = 1 } rl_role;

/* Command flags and feedback interlock bits */
enum { RL_CMD_ENABLE = 1, RL_CMD_ESTOP = 2, RL_CMD_REARM = 4, RL_CMD_ACTUATOR_FAULT = 8 };
enum {
    RL_IL_COMMAND_TIMEOUT = 1,
    RL_IL_TRAVEL_LIMIT = 2,
    RL_IL_FORCE_LIMIT = 4,
    RL_IL_ESTOP_LATCHED = 8
};

/* test_rig_bridge.rig.RigStatus and RigFault */
typedef enum { RL_RUNNING = 0, RL_SAFE_HOLD = 1, RL_SAFE_RAMP = 2, RL_STOPPED = 3 } rl_status;
typedef enum {
    RL_FAULT_NONE = 0,
    RL_FAULT_TRAVEL_LIMIT = 1,
    RL_FAULT_FORCE_LIMIT = 2,
    RL_FAULT_STALE_COMMAND = 3,
    RL_FAULT_INVALID_COMMAND = 4,
    RL_FAULT_EMERGENCY_STOP = 5,
    RL_FAULT_ACTUATOR_FAULT = 6,
    RL_FAULT_LINK_LOST = 7,
    RL_FAULT_FOREIGN_WRITER = 8
} rl_fault;
#define RL_MAX_STATUS 3
#define RL_MAX_FAULT 8

typedef struct {
    uint8_t client_nonce[RL_NONCE_SIZE];
    uint8_t rig_nonce[RL_NONCE_SIZE]; /* WELCOME only */
} rl_handshake;

typedef struct {
    uint64_t tick;
    double z_set_m, dz_set_mps, delta_f_act_n, a_l_m2;
    uint32_t command_age_ticks;
    uint32_t flags; /* reserved bits 4..31 cleared on receipt */
} rl_command;

typedef struct {
    uint64_t tick, echo_seq, echo_t_send_ns;
    double z_meas_m, f_meas_n, f_static_n;
    uint8_t status, fault;
    uint16_t interlock; /* reserved bits 4..15 cleared on receipt */
} rl_feedback;

/* a decoded, authentic datagram */
typedef struct {
    rl_kind kind;
    uint16_t flags;
    uint64_t session_id, seq, t_sender_ns;
    union {
        rl_handshake hs;
        rl_command cmd;
        rl_feedback fb;
    } body;
} rl_datagram;

/* ---- crypto: one small interface (rl_crypto_*.c) ---------------------------------------- */

/* HMAC-SHA256 of msg[0..n) under key[0..key_len); 0 on success. */
int rl_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *msg, size_t n,
                   uint8_t out[RL_MAC_SIZE]);
/* the back end's name ("openssl", "mbedtls") */
const char *rl_crypto_backend(void);
/* 1 when a[0..n) == b[0..n), in time independent of the contents */
int rl_ct_equal(const uint8_t *a, const uint8_t *b, size_t n);

/* ---- frames ------------------------------------------------------------------------------ */

/* Encoders write the whole frame (header, body, HMAC) into out and return its size, or 0 when
 * a field breaks a rule (seq 0, session id 0 outside HELLO or not 0 in HELLO). */
size_t rl_encode_hello(const uint8_t key[RL_KEY_SIZE], uint64_t seq, uint64_t t_ns,
                       const uint8_t nonce[RL_NONCE_SIZE], uint8_t out[RL_SIZE_HELLO]);
size_t rl_encode_welcome(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq,
                         uint64_t t_ns, const rl_handshake *hs, uint8_t out[RL_SIZE_WELCOME]);
size_t rl_encode_command(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq,
                         uint64_t t_ns, const rl_command *c, uint8_t out[RL_SIZE_COMMAND]);
size_t rl_encode_feedback(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq,
                          uint64_t t_ns, const rl_feedback *f, uint8_t out[RL_SIZE_FEEDBACK]);
size_t rl_encode_bye(const uint8_t key[RL_KEY_SIZE], uint64_t sid, uint64_t seq, uint64_t t_ns,
                     uint8_t out[RL_SIZE_BYE]);

/* The stateless checks 1..6 (LENGTH, MAGIC, VERSION, KIND for `role`, HMAC, FIELD) in order;
 * RL_OK and *out filled, or the first reason that failed. */
rl_reject rl_decode(const uint8_t key[RL_KEY_SIZE], const uint8_t *data, size_t n,
                    rl_role role, rl_datagram *out);

/* S(Nc, Nr): the first 8 bytes (little endian) of HMAC-SHA256(key, "session" || Nc || Nr) */
uint64_t rl_session_id_of(const uint8_t key[RL_KEY_SIZE], const uint8_t nc[RL_NONCE_SIZE],
                          const uint8_t nr[RL_NONCE_SIZE]);

/* ---- receiver: checks 1..8 and their counters -------------------------------------------- */

typedef struct {
    uint8_t key[RL_KEY_SIZE];
    rl_role role;
    int has_session;
    uint64_t session_id, last_seq;
    int has_pending; /* client: a HELLO is pending */
    uint8_t pending_nonce[RL_NONCE_SIZE];
    int n_offers; /* rig: sessions offered in a WELCOME, oldest first */
    uint64_t offers[RL_MAX_OFFERS];
    uint64_t counts[RL_N_REJECT];
    uint64_t accepted;
} rl_receiver;

void rl_receiver_init(rl_receiver *rx, const uint8_t key[RL_KEY_SIZE], rl_role role);
/* checks 1..8; RL_OK and *out filled, or the reason (counted; nothing else changes) */
rl_reject rl_receiver_accept(rl_receiver *rx, const uint8_t *data, size_t n, rl_datagram *out);
/* start session `sid` afresh (last seq 0); sid 0: no session */
void rl_receiver_set_session(rl_receiver *rx, uint64_t sid);
/* end the session, any pending handshake and every offer; the counters are kept */
void rl_receiver_reset(rl_receiver *rx);
/* rig: offer `sid` (moved to the newest); returns the offer withdrawn to make room, or 0 */
uint64_t rl_receiver_offer(rl_receiver *rx, uint64_t sid);
void rl_receiver_withdraw(rl_receiver *rx, uint64_t sid);
/* client: a HELLO with `nonce` was sent (ends the current session) */
void rl_receiver_expect_welcome(rl_receiver *rx, const uint8_t nonce[RL_NONCE_SIZE]);

/* ---- the rig controller ------------------------------------------------------------------ */

/* the source address of a datagram, as the caller's socket gives it (compared byte by byte) */
typedef struct {
    uint8_t len;
    uint8_t addr[RL_PEER_MAX];
} rl_peer;

/* The rig's limits and safe state (test_rig_bridge.rig.RigParams' safety part). */
typedef struct {
    double dt_s;           /* sample period, 1e-3 */
    double travel_limit_m; /* a set-point beyond +-this is clipped and trips the rig */
    double force_limit_n;  /* |F - F_0| above this trips the rig */
    int64_t hold_ticks;    /* safe state: hold before ramping [samples] */
    double ramp_speed_mps; /* safe state: speed of the ramp to zero compression */
    int64_t watchdog_ticks; /* a set-point older than this is stale */
    double a_l0_m2;        /* the area a self-stepping rig assumes without a command */
} rl_limits;

/* The rig's hardware, two functions (the example server's: the virtual rig's linear case).
 * write_setpoint: the checked set-point of this sample goes to the machine; returns the
 *   compression the machine reaches in this sample (the example: a 10-sample delay).
 * read_sensors: the axial force [N] measured at the applied compression (the safe state's
 *   hold or ramp overrides the machine's), with the simulated actuator's force and area of
 *   the command (an emulated spring uses them; real hardware ignores them).
 * reset: the rig is re-armed (its hardware back to its initial state); may be NULL. */
typedef struct {
    void *ctx;
    double (*write_setpoint)(void *ctx, double z_set_m);
    double (*read_sensors)(void *ctx, double z_applied_m, double delta_f_act_n, double a_l_m2);
    void (*reset)(void *ctx);
    double f_static_n; /* the static force F_0 the rig reports */
} rl_rig_io;

typedef enum {
    RL_EV_OFFER = 1,
    RL_EV_SESSION,
    RL_EV_STATUS,
    RL_EV_REARMED,
    RL_EV_BYE,
    RL_EV_COMMAND_TIMEOUT,
    RL_EV_REPLACED
} rl_event_kind;

/* one event of the rig's log (what a test of the safe stop reads) */
typedef struct {
    rl_event_kind kind;
    int64_t t_ns;
    const rl_peer *peer; /* OFFER, SESSION */
    rl_status status;    /* STATUS and the session's end */
    rl_fault fault;      /* STATUS */
    int64_t tick;        /* STATUS */
    int64_t last_command_ns; /* BYE, COMMAND_TIMEOUT, REPLACED */
} rl_event;

typedef struct {
    uint8_t data[RL_MAX_FRAME];
    size_t len;
    rl_peer peer;
} rl_reply;

typedef struct {
    uint64_t tick;
    rl_feedback fb;
} rl_cached;

typedef struct {
    uint64_t sid;
    rl_peer peer;
    int64_t t_ns;
} rl_offer;

typedef struct {
    /* configuration */
    uint8_t key[RL_KEY_SIZE];
    rl_limits lim;
    rl_rig_io io;
    int realtime;       /* 1: step on the own 1 kHz clock; 0: once per accepted COMMAND */
    int64_t timeout_ns; /* command timeout */
    /* fills n bytes of cryptographic randomness (the rig nonce); 0 on success */
    int (*random)(void *ctx, uint8_t *buf, size_t n);
    void *random_ctx;
    void (*log)(void *ctx, const rl_event *ev); /* may be NULL */
    void *log_ctx;
    /* link state */
    rl_receiver rx;
    int has_session; /* the current session: its id, client, FEEDBACK seq and last COMMAND */
    rl_peer peer;
    uint64_t sid, next_seq;
    int64_t last_valid_ns;
    rl_cached cache[RL_CACHE_TICKS]; /* ticks stepped in this session, oldest first (a ring) */
    int cache_head, cache_n;
    int n_offers;
    rl_offer offers[RL_MAX_OFFERS]; /* insertion order */
    int has_last_feedback;
    rl_feedback last_feedback;
    int64_t tick; /* the newest tick stepped (-1: none) */
    int has_newest;
    rl_command newest;
    uint64_t newest_seq, newest_t_send;
    int self_stepping;
    uint16_t interlock;
    uint64_t hello_refused, overruns, random_failures;
    rl_status last_status;
    int64_t next_step_ns;
    int64_t since_cmd;
    /* the safe-state machine and its applied compression */
    rl_status status;
    rl_fault fault;
    double z_applied;
    int64_t hold_left;
    /* the replies of the last call, for the caller to send */
    int n_replies;
    rl_reply replies[RL_MAX_REPLIES];
} rl_rig;

/* 0, or -1 when a parameter is out of range */
int rl_rig_init(rl_rig *rig, const uint8_t key[RL_KEY_SIZE], const rl_limits *lim,
                const rl_rig_io *io, int realtime, int64_t command_timeout_ns,
                int (*random)(void *, uint8_t *, size_t), void *random_ctx,
                void (*log)(void *, const rl_event *), void *log_ctx);
/* a datagram from `peer`; the replies are in rig->replies[0..n_replies) */
void rl_rig_on_datagram(rl_rig *rig, const uint8_t *data, size_t n, const rl_peer *peer,
                        int64_t now_ns);
/* at least every millisecond: the command timeout, offers' expiry, the own 1 kHz clock */
void rl_rig_on_clock(rl_rig *rig, int64_t now_ns);
/* when rl_rig_on_clock must run next (at most a period away) */
int64_t rl_rig_next_wake_ns(const rl_rig *rig, int64_t now_ns);
/* the safe state (latched; the first fault is kept) */
void rl_rig_trip(rl_rig *rig, rl_fault fault);

const char *rl_reject_name(rl_reject r);   /* "LENGTH", ... */
const char *rl_status_name(rl_status s);   /* "RUNNING", ... */
const char *rl_fault_name(rl_fault f);     /* "NONE", ... */

/* ---- the example I/O: the virtual rig's linear case (test_rig_bridge/rig.py) ------------- */

#define RL_MAX_DELAY 1000
typedef struct {
    double stiffness_n_per_m, static_force_n;
    int delay_ticks;
    double buf[RL_MAX_DELAY];
    int head;
    double b0, b1, b2, a1, a2, s1, s2; /* the force filter (direct form II transposed) */
    double b_init[3], a_init[2];
} rl_linear_rig;

/* The 2nd-order Butterworth low pass (bilinear, pre-warped) as scipy.signal.butter computes
 * it, to about 1e-16; b[3], a[3] with a[0] = 1. */
void rl_butterworth2(double cutoff_hz, double dt_s, double b[3], double a[3]);
/* -1 when a parameter is out of range; b and a: the filter (a[0] = 1) */
int rl_linear_rig_init(rl_linear_rig *r, double stiffness_n_per_m, double static_force_n,
                       int delay_ticks, const double b[3], const double a[3]);
/* an rl_rig_io over r */
rl_rig_io rl_linear_rig_io(rl_linear_rig *r);

#ifdef __cplusplus
}
#endif
#endif
