/* libFuzzer harness: input = type byte + payload into fin_msg_decode; what decodes must encode and decode stably. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fin_messages.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static uint8_t p1[FIN_MAX_PAYLOAD];
    static uint8_t p2[FIN_MAX_PAYLOAD];
    fin_msg_t a;
    fin_msg_t b;
    size_t n1 = 0;
    size_t n2 = 0;
    if (size < 1) {
        return 0;
    }
    fin_status_t st = fin_msg_decode(data[0], data + 1, size - 1, &a);
    if (st == FIN_ERR_TYPE) {
        if (fin_msg_name(data[0]) != NULL) {
            abort();
        }
        return 0;
    }
    if (fin_msg_name(data[0]) == NULL || (st != FIN_OK && st != FIN_ERR_LENGTH)) {
        abort();
    }
    if (st != FIN_OK) {
        return 0;
    }
    /* strings stop at their first NUL, so compare encode(decode(x)) with encode(decode(encode(decode(x)))) */
    if (fin_msg_encode(&a, p1, sizeof p1, &n1) != FIN_OK || n1 != size - 1) {
        abort();
    }
    if (fin_msg_decode(data[0], p1, n1, &b) != FIN_OK || fin_msg_encode(&b, p2, sizeof p2, &n2) != FIN_OK ||
        n1 != n2 || memcmp(p1, p2, n1) != 0) {
        abort();
    }
    if (n1 > 0 && fin_msg_encode(&a, p2, n1 - 1, &n2) != FIN_ERR_NOSPACE) {
        abort();
    }
    return 0;
}
