/* AUTOSAR E2E profile 2 (E2E_P02Protect / E2E_P02Check) and CRC-8H2F, integers only.
 *
 * C twin of firmware_model/e2e.py and firmware_model/crc.py (the executable
 * specification). Frame layout: byte 0 = CRC, low nibble of byte 1 = counter 0..15,
 * the rest is payload. The CRC is CRC-8H2F (poly 0x2F, init 0xFF, final XOR 0xFF,
 * table driven) over bytes 1..N-1 and then the Data ID DataIDList[counter].
 */
#ifndef EMB_E2E_P02_H
#define EMB_E2E_P02_H

#include <stdint.h>

/* E2E_P02CheckStatusType, with the standard's codes (E2EStatus in e2e.py). */
#define E2E_P02_STATUS_OK 0x00u
#define E2E_P02_STATUS_NONEWDATA 0x01u
#define E2E_P02_STATUS_WRONGCRC 0x02u
#define E2E_P02_STATUS_SYNC 0x03u
#define E2E_P02_STATUS_INITIAL 0x04u
#define E2E_P02_STATUS_REPEATED 0x08u
#define E2E_P02_STATUS_OKSOMELOST 0x20u
#define E2E_P02_STATUS_WRONGSEQUENCE 0x40u

#define E2E_P02_COUNTER_MAX 15u

/* E2E_P02ConfigType plus the receiver's init values. */
typedef struct {
    const uint8_t *data_id_list;          /* 16 Data IDs (bytes), indexed by the counter */
    uint8_t length_bytes;                 /* frame length, 2..8 bytes */
    uint8_t max_delta_counter_init;       /* 0..15 */
    uint8_t max_no_new_or_repeated_data;  /* 0..14 */
    uint8_t sync_counter_init;            /* 0..15 */
} e2e_p02_config_t;

/* E2E_P02CheckStateType (all counts 0..15). */
typedef struct {
    uint8_t last_valid_counter;
    uint8_t max_delta_counter;
    uint8_t wait_for_first_data;          /* 1 until the first frame with a right CRC */
    uint8_t lost_data;
    uint8_t status;                       /* E2E_P02_STATUS_* of the last check */
    uint8_t no_new_or_repeated_data_counter;  /* 0..14 */
    uint8_t sync_counter;
} e2e_p02_check_state_t;

/* CRC-8H2F of a profile 2 frame of length_bytes (2..8) bytes. */
uint8_t e2e_p02_crc(const uint8_t *data, uint8_t length_bytes, const uint8_t *data_id_list);

/* Sender: counter (0..15, the protector's state) incremented with wrap 15 -> 0, written to
 * the low nibble of data[1], then the CRC to data[0]. data holds cfg->length_bytes bytes. */
void e2e_p02_protect(uint8_t *counter, uint8_t *data, const e2e_p02_config_t *cfg);

/* Receiver: the check state of a fresh receiver (NONEWDATA, waiting for the first data). */
void e2e_p02_check_init(e2e_p02_check_state_t *st);

/* One reception slot: data is a frame of exactly cfg->length_bytes bytes, or NULL when no
 * frame arrived in the slot. Returns the new status (E2E_P02_STATUS_*). */
uint8_t e2e_p02_check(e2e_p02_check_state_t *st, const e2e_p02_config_t *cfg, const uint8_t *data);

/* 1 for the statuses whose data may be used (OK, OKSOMELOST, INITIAL), else 0. */
uint8_t e2e_p02_usable(uint8_t status);

/* 1 for a frame that arrived but was rejected as erroneous (WRONGCRC, REPEATED,
 * WRONGSEQUENCE), else 0. */
uint8_t e2e_p02_error(uint8_t status);

#endif /* EMB_E2E_P02_H */
