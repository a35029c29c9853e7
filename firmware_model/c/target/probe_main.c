/* Instruction-counter proof: calls the probes of known_loop.S (known counts) through
 * their call sites in probe.c and writes n and each result to TARGET_VECTORS_OUT:
 * "EMBP", u32 number of n values, then per n: u32 n, u32 loop result, u32 nested result.
 * The calls happen in this order: for each n, target_probe_loop then target_probe_nested. */
#include <stdint.h>

#include "semihost.h"
#include "probe.h"
#include "vector_format.h"

static const uint32_t PROBE_N[] = {1u, 2u, 3u, 10u, 100u, 1000u, 12345u};
#define PROBE_COUNT (sizeof PROBE_N / sizeof PROBE_N[0])

static void put_le32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)(v & 0xFFu);
    b[1] = (uint8_t)((v >> 8) & 0xFFu);
    b[2] = (uint8_t)((v >> 16) & 0xFFu);
    b[3] = (uint8_t)((v >> 24) & 0xFFu);
}

int main(void)
{
    uint8_t out[8u + 12u * PROBE_COUNT];
    uint32_t i;
    const int32_t handle = sh_open(TARGET_VECTORS_OUT, SH_MODE_WRITE_BINARY);
    if (handle < 0) {
        return (int)TARGET_EXIT_NO_OUTPUT;
    }
    out[0] = 'E';
    out[1] = 'M';
    out[2] = 'B';
    out[3] = 'P';
    put_le32(&out[4], (uint32_t)PROBE_COUNT);
    for (i = 0u; i < PROBE_COUNT; i++) {
        put_le32(&out[8u + 12u * i], PROBE_N[i]);
        put_le32(&out[12u + 12u * i], target_probe_loop(PROBE_N[i]));
        put_le32(&out[16u + 12u * i], target_probe_nested(PROBE_N[i]));
    }
    if (sh_write(handle, out, (uint32_t)sizeof out) != 0u) {
        return (int)TARGET_EXIT_WRITE_FAILED;
    }
    (void)sh_close(handle);
    return (int)TARGET_EXIT_OK;
}
