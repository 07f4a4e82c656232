/* rl_crypto_mbedtls.c: HMAC-SHA256 from mbed TLS (mbedtls_md_hmac), what embedded targets
 * ship. */
#include <mbedtls/md.h>

#include "rig_link.h"

int rl_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *msg, size_t n,
                   uint8_t out[RL_MAC_SIZE]) {
    const mbedtls_md_info_t *md = mbedtls_md_info_from_type(MBEDTLS_MD_SHA256);
    if (md == NULL) return -1;
    return mbedtls_md_hmac(md, key, key_len, msg, n, out) == 0 ? 0 : -1;
}

const char *rl_crypto_backend(void) { return "mbedtls"; }
