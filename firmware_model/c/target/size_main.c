/* Entry point of the size build: the firmware alone (no start-up, no harness), linked
 * with --gc-sections from this function, which calls ecu_init and ecu_step once so
 * everything the task needs is kept. The state and frame buffers are static: they are
 * the RAM a product build needs too. */
#include <stddef.h>

#include "ecu.h"

#define SIZE_MAIN_RX_FRAMES 8u

void size_main(void);

static ecu_state_t g_state;
static can_frame_t g_rx[SIZE_MAIN_RX_FRAMES];
static can_frame_t g_tx[ECU_MAX_TX_FRAMES];

void size_main(void)
{
    size_t n_tx = 0u;
    if (ecu_init(&g_state, &ECU_DEFAULT_PARAMS) == 0) {
        for (;;) {
            ecu_step(&g_state, g_rx, SIZE_MAIN_RX_FRAMES, g_tx, &n_tx);
        }
    }
    for (;;) {
    }
}
