/* AUTOSAR E2E profile 2: see e2e_p02.h and firmware_model/e2e.py. */
#include "e2e_p02.h"

#include <stddef.h>

#include "ecu_generated.h"

#define NO_NEW_DATA_COUNTER_MAX 14u

uint8_t e2e_p02_crc(const uint8_t *data, uint8_t length_bytes, const uint8_t *data_id_list)
{
    uint8_t reg = 0xFFu;
    uint8_t i;
    for (i = 1u; i < length_bytes; ++i) {
        reg = ECU_GEN_CRC8H2F_TABLE[(uint8_t)(reg ^ data[i])];
    }
    reg = ECU_GEN_CRC8H2F_TABLE[(uint8_t)(reg ^ data_id_list[data[1] & 0x0Fu])];
    return (uint8_t)(reg ^ 0xFFu);
}

void e2e_p02_protect(uint8_t *counter, uint8_t *data, const e2e_p02_config_t *cfg)
{
    *counter = (*counter >= E2E_P02_COUNTER_MAX) ? 0u : (uint8_t)(*counter + 1u);
    data[1] = (uint8_t)((data[1] & 0xF0u) | *counter);
    data[0] = e2e_p02_crc(data, cfg->length_bytes, cfg->data_id_list);
}

void e2e_p02_check_init(e2e_p02_check_state_t *st)
{
    st->last_valid_counter = 0u;
    st->max_delta_counter = 0u;
    st->wait_for_first_data = 1u;
    st->lost_data = 0u;
    st->status = E2E_P02_STATUS_NONEWDATA;
    st->no_new_or_repeated_data_counter = 0u;
    st->sync_counter = 0u;
}

static void count_no_new_data(e2e_p02_check_state_t *st)
{
    if (st->no_new_or_repeated_data_counter < NO_NEW_DATA_COUNTER_MAX) {
        st->no_new_or_repeated_data_counter++;
    }
}

/* A counter step within MaxDeltaCounter: OK / OKSOMELOST, or SYNC while re-synchronising. */
static void accept(e2e_p02_check_state_t *st, const e2e_p02_config_t *cfg, uint8_t status)
{
    if (st->no_new_or_repeated_data_counter <= cfg->max_no_new_or_repeated_data) {
        st->no_new_or_repeated_data_counter = 0u;
        if (st->sync_counter > 0u) {
            st->sync_counter--;
            st->status = E2E_P02_STATUS_SYNC;
        } else {
            st->status = status;
        }
    } else {
        st->no_new_or_repeated_data_counter = 0u;
        st->sync_counter = cfg->sync_counter_init;
        st->status = E2E_P02_STATUS_SYNC;
    }
}

uint8_t e2e_p02_check(e2e_p02_check_state_t *st, const e2e_p02_config_t *cfg, const uint8_t *data)
{
    uint8_t counter;
    uint8_t delta;
    if (st->max_delta_counter < E2E_P02_COUNTER_MAX) {
        st->max_delta_counter++;
    }
    if (data == NULL) {
        count_no_new_data(st);
        st->status = E2E_P02_STATUS_NONEWDATA;
        return st->status;
    }
    counter = (uint8_t)(data[1] & 0x0Fu);
    if (e2e_p02_crc(data, cfg->length_bytes, cfg->data_id_list) != data[0]) {
        st->status = E2E_P02_STATUS_WRONGCRC;
        return st->status;
    }
    if (st->wait_for_first_data != 0u) {
        st->wait_for_first_data = 0u;
        st->max_delta_counter = cfg->max_delta_counter_init;
        st->last_valid_counter = counter;
        st->status = E2E_P02_STATUS_INITIAL;
        return st->status;
    }
    delta = (uint8_t)((uint8_t)(counter - st->last_valid_counter) & 0x0Fu);
    if (delta == 0u) {
        count_no_new_data(st);
        st->status = E2E_P02_STATUS_REPEATED;
    } else if (delta <= st->max_delta_counter) {
        st->max_delta_counter = cfg->max_delta_counter_init;
        st->last_valid_counter = counter;
        st->lost_data = (uint8_t)(delta - 1u);
        accept(st, cfg, (delta == 1u) ? E2E_P02_STATUS_OK : E2E_P02_STATUS_OKSOMELOST);
    } else {
        st->no_new_or_repeated_data_counter = 0u;
        st->sync_counter = cfg->sync_counter_init;
        if (st->sync_counter > 0u) {
            st->max_delta_counter = cfg->max_delta_counter_init;
            st->last_valid_counter = counter;
        }
        st->status = E2E_P02_STATUS_WRONGSEQUENCE;
    }
    return st->status;
}

uint8_t e2e_p02_usable(uint8_t status)
{
    return (uint8_t)(status == E2E_P02_STATUS_OK || status == E2E_P02_STATUS_OKSOMELOST
                     || status == E2E_P02_STATUS_INITIAL);
}

uint8_t e2e_p02_error(uint8_t status)
{
    return (uint8_t)(status == E2E_P02_STATUS_WRONGCRC || status == E2E_P02_STATUS_REPEATED
                     || status == E2E_P02_STATUS_WRONGSEQUENCE);
}
