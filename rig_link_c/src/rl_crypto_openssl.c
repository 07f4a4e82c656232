/* rl_crypto_openssl.c: HMAC-SHA256 from OpenSSL's libcrypto (HMAC(), one shot). */
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include "rig_link.h"

int rl_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *msg, size_t n,
                   uint8_t out[RL_MAC_SIZE]) {
    unsigned int len = 0;
    if (HMAC(EVP_sha256(), key, (int)key_len, msg, n, out, &len) == NULL) return -1;
    return len == RL_MAC_SIZE ? 0 : -1;
}

const char *rl_crypto_backend(void) { return "openssl"; }
