/* The ECU's frames on the codec: range checks of the inputs and packing of the outputs.
 *
 * Binds the cantools codec (emb.h / emb.c, generated from dbc/emb.dbc) to the COM layer.
 * The range check of a frame is every signal's generated *_is_in_range on its raw value
 * (the DBC's [min|max] converted to raw, FrameLayout.out_of_range of firmware_model/frames.py).
 */
#ifndef EMB_ECU_IO_H
#define EMB_ECU_IO_H

#include <stdint.h>

/* 1 when every signal of the payload is in range (payload of the frame's DLC). */
uint8_t ecu_io_clamp_force_in_range(const uint8_t *data);
uint8_t ecu_io_motor_state_in_range(const uint8_t *data);
uint8_t ecu_io_brake_request_in_range(const uint8_t *data);

/* Raw values of a valid input payload. */
int32_t ecu_io_clamp_force_measured_raw(const uint8_t *data);  /* 1 N, 0..50000 */
uint8_t ecu_io_motor_state_driver_status(const uint8_t *data); /* DriverStatus 0..4 */
int32_t ecu_io_motor_state_spindle_raw(const uint8_t *data);   /* 0.1 um, -30000..30000 */
int32_t ecu_io_brake_request_raw(const uint8_t *data);         /* 1 N, 0..50000 */

/* ECU_VoltageCmd payload (4 bytes, CRC and counter 0): drive_enable 0/1,
 * voltage_raw 0.01 V in -2400..2400. */
void ecu_io_pack_voltage_cmd(uint8_t *data, uint8_t drive_enable, int16_t voltage_raw);

/* ECU_Status signals (raw, as the DBC). */
typedef struct {
    uint8_t ecu_state;            /* EcuState 0..4 */
    uint8_t flt_force_timeout;
    uint8_t flt_force_e2e;
    uint8_t flt_force_range;
    uint8_t flt_motor_state_timeout;
    uint8_t flt_motor_state_invalid;
    uint8_t flt_driver_fault;
    uint8_t flt_driver_watchdog;
    uint8_t flt_request_timeout;
    uint8_t flt_request_invalid;
    uint8_t voltage_saturated;
    uint8_t flt_force_rate;
    uint8_t flt_force_plausibility;
    uint8_t flt_actuator_lost;
    uint8_t force_estimated;      /* DEGRADED on the estimated force */
    uint16_t clamp_force_raw;     /* 1 N, 0..50000: the believed force (the estimate then) */
    uint16_t force_request_raw;   /* 1 N, 0..50000 */
} ecu_io_status_t;

/* ECU_Status payload (8 bytes, CRC and counter 0). */
void ecu_io_pack_status(uint8_t *data, const ecu_io_status_t *status);

#endif /* EMB_ECU_IO_H */
