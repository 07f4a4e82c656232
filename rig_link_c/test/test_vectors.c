/* test_vectors: RFC 4231's HMAC-SHA256 vectors for the crypto back end, and the rig link
 * page's test vectors (session id, COMMAND, FEEDBACK) encoded and decoded. Exit code 0: all
 * passed; each failure is printed. */
#include <stdio.h>
#include <string.h>

#include "rig_link.h"

static int failures = 0;

static void check(int ok, const char *what) {
    if (!ok) {
        failures++;
        printf("FAIL %s\n", what);
    }
}

static size_t unhex(const char *hex, uint8_t *out) {
    size_t n = 0;
    while (hex[0] && hex[1]) {
        unsigned v;
        if (sscanf(hex, "%2x", &v) != 1) break;
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

static void fill(uint8_t *p, uint8_t v, size_t n) { memset(p, v, n); }

static void rfc4231(void) {
    static const char *const tc7 =
        "This is a test using a larger than block-size key and a larger than block-size data. "
        "The key needs to be hashed before being used by the HMAC algorithm.";
    struct {
        uint8_t key[131];
        size_t key_len;
        uint8_t data[200];
        size_t data_len;
        const char *mac;
    } c[7];
    uint8_t want[32], got[32];
    memset(c, 0, sizeof c);
    fill(c[0].key, 0x0b, c[0].key_len = 20);
    memcpy(c[0].data, "Hi There", c[0].data_len = 8);
    c[0].mac = "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7";
    memcpy(c[1].key, "Jefe", c[1].key_len = 4);
    memcpy(c[1].data, "what do ya want for nothing?", c[1].data_len = 28);
    c[1].mac = "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843";
    fill(c[2].key, 0xaa, c[2].key_len = 20);
    fill(c[2].data, 0xdd, c[2].data_len = 50);
    c[2].mac = "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe";
    for (int i = 0; i < 25; i++) c[3].key[i] = (uint8_t)(i + 1);
    c[3].key_len = 25;
    fill(c[3].data, 0xcd, c[3].data_len = 50);
    c[3].mac = "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b";
    fill(c[4].key, 0x0c, c[4].key_len = 20);
    memcpy(c[4].data, "Test With Truncation", c[4].data_len = 20);
    c[4].mac = "a3b6167473100ee06e0c796c2955552b"; /* truncated to 128 bits */
    fill(c[5].key, 0xaa, c[5].key_len = 131);
    memcpy(c[5].data, "Test Using Larger Than Block-Size Key - Hash Key First",
           c[5].data_len = 54);
    c[5].mac = "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54";
    fill(c[6].key, 0xaa, c[6].key_len = 131);
    memcpy(c[6].data, tc7, c[6].data_len = strlen(tc7));
    c[6].mac = "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2";
    for (int i = 0; i < 7; i++) {
        char what[64];
        size_t n = unhex(c[i].mac, want);
        int rc = rl_hmac_sha256(c[i].key, c[i].key_len, c[i].data, c[i].data_len, got);
        snprintf(what, sizeof what, "RFC 4231 test case %d (%s)", i + 1, rl_crypto_backend());
        check(rc == 0 && memcmp(got, want, n) == 0, what);
    }
}

static const char *const COMMAND_HEX =
    "4153524c01030000d3c3a2e8c8f85c3c070000000000000000ca9a3b00000000"
    "d2040000000000009a9999999999893f000000000000e0bf0000000000c06240"
    "3255302aa913a03f0000000001000000627fa79beda67e4b8c46068e54be5350"
    "418dfa5c456eba5b0457e4545587aa57";
static const char *const FEEDBACK_HEX =
    "4153524c01040000d3c3a2e8c8f85c3c0300000000000000404b4c0000000000"
    "d2040000000000000700000000000000" "00ca9a3b00000000fa7e6abc7493883f"
    "000000000089a340000000000029a34002020c0000000000166a7b5337bc3ada"
    "10dcdad2644e86b198bf2d3a755f706f779b2905f0502ea8";

static void page_vectors(void) {
    uint8_t key[32], nc[16], nr[16], want[RL_MAX_FRAME], got[RL_MAX_FRAME];
    uint64_t sid;
    rl_command cmd = {1234, 0.0125, -0.5, 150.0, 0.0314, 0, RL_CMD_ENABLE};
    rl_feedback fb = {1234, 7, 1000000000ULL, 0.012, 2500.5, 2452.5, 2, 2, 0x000c};
    rl_datagram d;
    rl_receiver rx;
    for (int i = 0; i < 32; i++) key[i] = (uint8_t)i;
    for (int i = 0; i < 16; i++) nc[i] = (uint8_t)(0x10 + i), nr[i] = (uint8_t)(0x20 + i);
    sid = rl_session_id_of(key, nc, nr);
    check(sid == 0x3c5cf8c8e8a2c3d3ULL, "session id");
    check(unhex(COMMAND_HEX, want) == RL_SIZE_COMMAND, "COMMAND vector length");
    check(rl_encode_command(key, sid, 7, 1000000000ULL, &cmd, got) == RL_SIZE_COMMAND &&
              memcmp(got, want, RL_SIZE_COMMAND) == 0,
          "COMMAND encodes to the page's bytes");
    check(rl_decode(key, want, RL_SIZE_COMMAND, RL_ROLE_RIG, &d) == RL_OK && d.seq == 7 &&
              d.session_id == sid && d.body.cmd.tick == 1234 && d.body.cmd.z_set_m == 0.0125 &&
              d.body.cmd.dz_set_mps == -0.5 && d.body.cmd.a_l_m2 == 0.0314 &&
              d.body.cmd.flags == RL_CMD_ENABLE,
          "COMMAND decodes to the page's fields");
    check(rl_decode(key, want, RL_SIZE_COMMAND, RL_ROLE_CLIENT, &d) == RL_REJECT_KIND,
          "a COMMAND reflected to the client is KIND");
    check(unhex(FEEDBACK_HEX, want) == RL_SIZE_FEEDBACK, "FEEDBACK vector length");
    check(rl_encode_feedback(key, sid, 3, 5000000ULL, &fb, got) == RL_SIZE_FEEDBACK &&
              memcmp(got, want, RL_SIZE_FEEDBACK) == 0,
          "FEEDBACK encodes to the page's bytes");
    check(rl_decode(key, want, RL_SIZE_FEEDBACK, RL_ROLE_CLIENT, &d) == RL_OK &&
              d.body.fb.f_meas_n == 2500.5 && d.body.fb.interlock == 0x000c &&
              d.body.fb.status == 2 && d.body.fb.fault == 2,
          "FEEDBACK decodes to the page's fields");
    /* a flipped HMAC byte, a wrong key, a short frame */
    want[RL_SIZE_FEEDBACK - 1] ^= 1;
    check(rl_decode(key, want, RL_SIZE_FEEDBACK, RL_ROLE_CLIENT, &d) == RL_REJECT_HMAC,
          "a flipped HMAC byte is HMAC");
    check(rl_decode(key, want, 31, RL_ROLE_CLIENT, &d) == RL_REJECT_LENGTH, "31 bytes: LENGTH");
    /* the receiver: an offered session opens on its first COMMAND, a replay is SEQUENCE */
    rl_receiver_init(&rx, key, RL_ROLE_RIG);
    unhex(COMMAND_HEX, want);
    check(rl_receiver_accept(&rx, want, RL_SIZE_COMMAND, &d) == RL_REJECT_SESSION,
          "a COMMAND of no offered session is SESSION");
    rl_receiver_offer(&rx, sid);
    check(rl_receiver_accept(&rx, want, RL_SIZE_COMMAND, &d) == RL_OK && rx.has_session &&
              rx.session_id == sid && rx.n_offers == 0,
          "the first COMMAND of an offer opens it");
    check(rl_receiver_accept(&rx, want, RL_SIZE_COMMAND, &d) == RL_REJECT_SEQUENCE,
          "the same COMMAND again is SEQUENCE");
    check(rx.counts[RL_REJECT_SESSION] == 1 && rx.counts[RL_REJECT_SEQUENCE] == 1 &&
              rx.accepted == 1,
          "one counter per reason");
}

int main(void) {
    rfc4231();
    page_vectors();
    printf("%s: %s\n", rl_crypto_backend(), failures ? "FAILED" : "all vectors passed");
    return failures ? 1 : 0;
}
