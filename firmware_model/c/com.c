/* The COM layer: see com.h and firmware_model/com.py. */
#include "com.h"

#include <stddef.h>

#include "ecu_generated.h"

uint32_t com_count_up(uint32_t count)
{
    return (count < UINT32_MAX) ? count + 1u : count;
}

void com_rx_init(com_rx_channel_t *ch, const com_rx_config_t *cfg, uint32_t timeout_cycles,
                 uint32_t burst_frames)
{
    uint8_t i;
    e2e_p02_check_init(&ch->e2e);
    ch->timeout_cycles = timeout_cycles;
    ch->rate_cap_units = (int32_t)(burst_frames * cfg->period_cycles) * ECU_GEN_RATE_UNITS_PER_CYCLE;
    ch->rate_allowance_units = ch->rate_cap_units;
    ch->cycles_since_valid = timeout_cycles;
    ch->slot_cycles = 0u;
    ch->frames = 0u;
    ch->length_errors = 0u;
    ch->status = E2E_P02_STATUS_NONEWDATA;
    ch->e2e_error = 0u;
    ch->range_error = 0u;
    ch->rate_error = 0u;
    ch->timed_out = 1u;
    ch->has_values = 0u;
    ch->checked = 0u;
    for (i = 0u; i < COM_MAX_DLC; ++i) {
        ch->values_data[i] = 0u;
    }
    ch->total_frames = 0u;
    ch->total_valid = 0u;
    ch->total_e2e_errors = 0u;
    ch->total_range_errors = 0u;
    ch->total_length_errors = 0u;
    ch->total_rate_errors = 0u;
}

void com_rx_begin(com_rx_channel_t *ch, const com_rx_config_t *cfg, uint32_t n_frames)
{
    int32_t allowance = ch->rate_allowance_units + ECU_GEN_RATE_REFILL_UNITS;
    /* a frame's cost in 1/16 cycle: period_cycles * 16 (<= 65535 * 16) */
    uint32_t cost_units = (uint32_t)cfg->period_cycles * (uint32_t)ECU_GEN_RATE_UNITS_PER_CYCLE;
    if (allowance > ch->rate_cap_units) {
        allowance = ch->rate_cap_units;
    }
    ch->frames = n_frames;
    ch->length_errors = 0u;
    ch->status = E2E_P02_STATUS_NONEWDATA;
    ch->e2e_error = 0u;
    ch->range_error = 0u;
    ch->has_values = 0u;
    ch->checked = 0u;
    /* n * cost > allowance  <=>  n > floor(allowance / cost): no overflow for any n */
    ch->rate_error = (uint8_t)(n_frames > (uint32_t)allowance / cost_units);
    if (ch->rate_error != 0u) {
        ch->rate_allowance_units = 0;
    } else {
        ch->rate_allowance_units = allowance - (int32_t)(n_frames * cost_units);
    }
}

void com_rx_frame(com_rx_channel_t *ch, const com_rx_config_t *cfg, uint8_t dlc, const uint8_t *data)
{
    uint8_t status;
    if (ch->rate_error != 0u) {
        return;
    }
    if (dlc != cfg->e2e.length_bytes) {
        ch->length_errors = com_count_up(ch->length_errors);
        return;
    }
    ch->checked = 1u;
    status = e2e_p02_check(&ch->e2e, &cfg->e2e, data);
    ch->status = status;
    if (e2e_p02_usable(status) != 0u) {
        if (cfg->in_range(data) == 0u) {
            ch->range_error = 1u;
        } else {
            uint8_t i;
            ch->has_values = 1u;
            for (i = 0u; i < dlc; ++i) {
                ch->values_data[i] = data[i];
            }
        }
    } else if (e2e_p02_error(status) != 0u) {
        ch->e2e_error = 1u;
    }
}

void com_rx_end(com_rx_channel_t *ch, const com_rx_config_t *cfg)
{
    if (ch->checked != 0u) {
        ch->slot_cycles = 0u;
    } else {
        ch->slot_cycles++;
        if (ch->slot_cycles >= cfg->period_cycles) {
            ch->slot_cycles = 0u;
            ch->status = e2e_p02_check(&ch->e2e, &cfg->e2e, NULL);
        }
    }
    if (ch->has_values != 0u) {
        ch->cycles_since_valid = 0u;
        ch->total_valid = com_count_up(ch->total_valid);
    } else if (ch->cycles_since_valid < ECU_GEN_AGE_CAP) {
        ch->cycles_since_valid++;
    }
    ch->timed_out = (uint8_t)(ch->cycles_since_valid >= ch->timeout_cycles);
    ch->total_frames = (ch->total_frames > UINT32_MAX - ch->frames) ? UINT32_MAX
                                                                      : ch->total_frames + ch->frames;
    if (ch->e2e_error != 0u) {
        ch->total_e2e_errors = com_count_up(ch->total_e2e_errors);
    }
    if (ch->range_error != 0u) {
        ch->total_range_errors = com_count_up(ch->total_range_errors);
    }
    ch->total_length_errors = (ch->total_length_errors > UINT32_MAX - ch->length_errors)
                                  ? UINT32_MAX : ch->total_length_errors + ch->length_errors;
    if (ch->rate_error != 0u) {
        ch->total_rate_errors = com_count_up(ch->total_rate_errors);
    }
}

void com_tx_init(com_tx_channel_t *ch)
{
    ch->counter = 0u;
}

void com_tx_protect(com_tx_channel_t *ch, const e2e_p02_config_t *cfg, uint8_t *data)
{
    e2e_p02_protect(&ch->counter, data, cfg);
}
