/* rl_replay: feeds a script of datagrams and receiver operations to rl_receiver and prints
 * what it did, one line per operation, for tests/test_rig_link_c.py to compare with
 * test_rig_bridge.rig_link.Receiver fed the same script.
 *
 * Script (stdin), one operation per line:
 *   K <64 hex>          key, then
 *   R rig|client        a fresh receiver of that role
 *   A <hex>             accept a datagram        -> "A <reason> <session or -> <last_seq>"
 *   O <sid>             rig: offer (decimal)     -> "O <withdrawn, 0: none>"
 *   W <sid>             rig: withdraw
 *   E <32 hex>          client: expect_welcome
 *   S <sid>             set the session (0: none)
 *   X                   reset
 *   C                   the counters             -> "C <accepted> <LENGTH> ... <SEQUENCE>"
 * reason: 0 accepted, 1..8 the check that failed (docs/rig_link.md's order).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rig_link.h"

#define LINE_MAX_LEN 4096

static size_t unhex(const char *hex, uint8_t *out, size_t max) {
    size_t n = 0;
    while (hex[0] && hex[1] && hex[0] != '\n' && n < max) {
        unsigned v;
        if (sscanf(hex, "%2x", &v) != 1) break;
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

int main(void) {
    static char line[LINE_MAX_LEN];
    uint8_t key[RL_KEY_SIZE] = {0}, buf[LINE_MAX_LEN / 2], nonce[RL_NONCE_SIZE];
    rl_receiver rx;
    rl_datagram d;
    unsigned long long sid;
    rl_receiver_init(&rx, key, RL_ROLE_RIG);
    while (fgets(line, sizeof line, stdin) != NULL) {
        switch (line[0]) {
        case 'K': unhex(line + 2, key, RL_KEY_SIZE); break;
        case 'R':
            rl_receiver_init(&rx, key, strncmp(line + 2, "rig", 3) == 0 ? RL_ROLE_RIG
                                                                       : RL_ROLE_CLIENT);
            break;
        case 'A': {
            size_t n = unhex(line + 2, buf, sizeof buf);
            rl_reject r = rl_receiver_accept(&rx, buf, n, &d);
            if (rx.has_session)
                printf("A %d %llu %llu\n", (int)r, (unsigned long long)rx.session_id,
                       (unsigned long long)rx.last_seq);
            else
                printf("A %d - %llu\n", (int)r, (unsigned long long)rx.last_seq);
            break;
        }
        case 'O':
            sid = strtoull(line + 2, NULL, 10);
            printf("O %llu\n", (unsigned long long)rl_receiver_offer(&rx, sid));
            break;
        case 'W': rl_receiver_withdraw(&rx, strtoull(line + 2, NULL, 10)); break;
        case 'E':
            unhex(line + 2, nonce, RL_NONCE_SIZE);
            rl_receiver_expect_welcome(&rx, nonce);
            break;
        case 'S': rl_receiver_set_session(&rx, strtoull(line + 2, NULL, 10)); break;
        case 'X': rl_receiver_reset(&rx); break;
        case 'C':
            printf("C %llu", (unsigned long long)rx.accepted);
            for (int i = 1; i < RL_N_REJECT; i++) printf(" %llu", (unsigned long long)rx.counts[i]);
            printf("\n");
            break;
        default: break;
        }
    }
    return 0;
}
