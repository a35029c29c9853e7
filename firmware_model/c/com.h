/* The COM layer of the ECU: receive channels (rate, length, E2E, range, timeout) and
 * transmit channels (E2E protection). C twin of firmware_model/com.py.
 *
 * Receive path of one frame type per 1 ms task cycle (steps as in com.py):
 *   com_rx_begin(n)  step 0: the receive-rate leaky bucket in units of 1/16 task cycle
 *                    (each frame costs period_cycles * 16, refill 17 per cycle, cap
 *                    burst_frames * period_cycles * 16): n frames costing more than the
 *                    allowance -> none of them is used (rate_error);
 *   com_rx_frame()   per frame in arrival order: step 1 length, step 2 E2E check,
 *                    step 3 range check of a usable frame (newest valid frame kept);
 *   com_rx_end()     missed reception slots (an E2E "no new data" check every
 *                    period_cycles cycles without a checked frame), step 4 the cycles
 *                    since the last valid frame (saturating at ECU_GEN_AGE_CAP) and
 *                    the timeout.
 * The fields of com_rx_channel_t marked "this cycle" are the RxResult of com.py.
 */
#ifndef EMB_COM_H
#define EMB_COM_H

#include <stdint.h>

#include "e2e_p02.h"

#define COM_MAX_DLC 8u

/* 1 when every signal of a payload (of the channel's DLC) lies in its DBC [min|max]. */
typedef uint8_t (*com_in_range_fn)(const uint8_t *data);

/* Constant description of a receive channel (from the contract). */
typedef struct {
    uint32_t frame_id;            /* 11-bit identifier */
    uint16_t period_cycles;       /* frame period in task cycles, >= 1 */
    e2e_p02_config_t e2e;         /* E2E profile 2 parameters; e2e.length_bytes is the DLC */
    com_in_range_fn in_range;     /* range check of an unpacked payload */
} com_rx_config_t;

typedef struct {
    e2e_p02_check_state_t e2e;
    uint32_t timeout_cycles;      /* cycles without a valid frame -> timed out, >= 1 */
    int32_t rate_cap_units;       /* burst_frames * period_cycles * 16, 1/16 cycle */
    int32_t rate_allowance_units; /* 0..rate_cap_units, 1/16 cycle */
    uint32_t cycles_since_valid;  /* 0 = valid frame this cycle, saturates at ECU_GEN_AGE_CAP */
    uint16_t slot_cycles;         /* cycles without a checked frame, modulo period_cycles */
    /* this cycle (RxResult) */
    uint32_t frames;              /* frames of this identifier (saturating at UINT32_MAX) */
    uint32_t length_errors;       /* frames dropped for a wrong DLC */
    uint8_t status;               /* E2E status of the last check (NONEWDATA if none) */
    uint8_t e2e_error;            /* a frame was WRONGCRC, REPEATED or WRONGSEQUENCE */
    uint8_t range_error;          /* a usable frame had a signal outside [min|max] */
    uint8_t rate_error;           /* receive rate exceeded: no frame used */
    uint8_t timed_out;            /* cycles_since_valid >= timeout_cycles */
    uint8_t has_values;           /* a valid frame arrived: its payload is in values_data */
    uint8_t checked;              /* a frame of the right length was E2E-checked */
    uint8_t values_data[COM_MAX_DLC];  /* payload of the newest valid frame */
    /* totals since reset (saturating at UINT32_MAX) */
    uint32_t total_frames;
    uint32_t total_valid;
    uint32_t total_e2e_errors;
    uint32_t total_range_errors;
    uint32_t total_length_errors;
    uint32_t total_rate_errors;   /* cycles whose frames the rate check dropped */
} com_rx_channel_t;

typedef struct {
    uint8_t counter;              /* E2E protector counter, 0..15 */
} com_tx_channel_t;

/* Power-on state: timed out, nothing received, full rate allowance.
 * timeout_cycles >= 1; burst_frames >= 1 (the rate check's limit B). */
void com_rx_init(com_rx_channel_t *ch, const com_rx_config_t *cfg, uint32_t timeout_cycles,
                 uint32_t burst_frames);
/* Start a cycle in which n_frames frames of this identifier arrived (step 0). */
void com_rx_begin(com_rx_channel_t *ch, const com_rx_config_t *cfg, uint32_t n_frames);
/* One frame of this identifier, in arrival order (steps 1 to 3); dlc in bytes. */
void com_rx_frame(com_rx_channel_t *ch, const com_rx_config_t *cfg, uint8_t dlc, const uint8_t *data);
/* End the cycle (missed slots, age, timeout). */
void com_rx_end(com_rx_channel_t *ch, const com_rx_config_t *cfg);

/* Power-on state of a transmit channel (the first frame carries counter 1). */
void com_tx_init(com_tx_channel_t *ch);
/* Write counter and CRC into a packed payload of cfg->length_bytes bytes. */
void com_tx_protect(com_tx_channel_t *ch, const e2e_p02_config_t *cfg, uint8_t *data);

/* a + 1, saturated at UINT32_MAX */
uint32_t com_count_up(uint32_t count);

#endif /* EMB_COM_H */
