/* The ECU's frames on the cantools codec: see ecu_io.h. */
#include "ecu_io.h"

#include "ecu_generated.h"
#include "emb.h"

uint8_t ecu_io_clamp_force_in_range(const uint8_t *data)
{
    struct emb_corner_clamp_force_t m;
    (void)emb_corner_clamp_force_unpack(&m, data, ECU_GEN_CORNER_CLAMP_FORCE_DLC);
    return (uint8_t)(emb_corner_clamp_force_clamp_force_crc_is_in_range(m.clamp_force_crc)
                     && emb_corner_clamp_force_clamp_force_counter_is_in_range(m.clamp_force_counter)
                     && emb_corner_clamp_force_clamp_force_measured_is_in_range(m.clamp_force_measured));
}

uint8_t ecu_io_motor_state_in_range(const uint8_t *data)
{
    struct emb_corner_motor_state_t m;
    (void)emb_corner_motor_state_unpack(&m, data, ECU_GEN_CORNER_MOTOR_STATE_DLC);
    return (uint8_t)(emb_corner_motor_state_motor_state_crc_is_in_range(m.motor_state_crc)
                     && emb_corner_motor_state_motor_state_counter_is_in_range(m.motor_state_counter)
                     && emb_corner_motor_state_motor_state_driver_status_is_in_range(m.motor_state_driver_status)
                     && emb_corner_motor_state_motor_state_speed_is_in_range(m.motor_state_speed)
                     && emb_corner_motor_state_motor_state_current_is_in_range(m.motor_state_current)
                     && emb_corner_motor_state_motor_state_spindle_pos_is_in_range(m.motor_state_spindle_pos));
}

uint8_t ecu_io_brake_request_in_range(const uint8_t *data)
{
    struct emb_vcu_brake_request_t m;
    (void)emb_vcu_brake_request_unpack(&m, data, ECU_GEN_VCU_BRAKE_REQUEST_DLC);
    return (uint8_t)(emb_vcu_brake_request_brake_request_crc_is_in_range(m.brake_request_crc)
                     && emb_vcu_brake_request_brake_request_counter_is_in_range(m.brake_request_counter)
                     && emb_vcu_brake_request_brake_request_clamp_force_is_in_range(m.brake_request_clamp_force));
}

int32_t ecu_io_clamp_force_measured_raw(const uint8_t *data)
{
    struct emb_corner_clamp_force_t m;
    (void)emb_corner_clamp_force_unpack(&m, data, ECU_GEN_CORNER_CLAMP_FORCE_DLC);
    return (int32_t)m.clamp_force_measured;
}

uint8_t ecu_io_motor_state_driver_status(const uint8_t *data)
{
    struct emb_corner_motor_state_t m;
    (void)emb_corner_motor_state_unpack(&m, data, ECU_GEN_CORNER_MOTOR_STATE_DLC);
    return m.motor_state_driver_status;
}

int32_t ecu_io_motor_state_spindle_raw(const uint8_t *data)
{
    struct emb_corner_motor_state_t m;
    (void)emb_corner_motor_state_unpack(&m, data, ECU_GEN_CORNER_MOTOR_STATE_DLC);
    return (int32_t)m.motor_state_spindle_pos;
}

int32_t ecu_io_brake_request_raw(const uint8_t *data)
{
    struct emb_vcu_brake_request_t m;
    (void)emb_vcu_brake_request_unpack(&m, data, ECU_GEN_VCU_BRAKE_REQUEST_DLC);
    return (int32_t)m.brake_request_clamp_force;
}

void ecu_io_pack_voltage_cmd(uint8_t *data, uint8_t drive_enable, int16_t voltage_raw)
{
    struct emb_ecu_voltage_cmd_t m;
    (void)emb_ecu_voltage_cmd_init(&m);
    m.voltage_cmd_drive_enable = drive_enable;
    m.voltage_cmd_motor_voltage = voltage_raw;
    (void)emb_ecu_voltage_cmd_pack(data, &m, ECU_GEN_ECU_VOLTAGE_CMD_DLC);
}

void ecu_io_pack_status(uint8_t *data, const ecu_io_status_t *status)
{
    struct emb_ecu_status_t m;
    (void)emb_ecu_status_init(&m);
    m.status_ecu_state = status->ecu_state;
    m.status_flt_force_timeout = status->flt_force_timeout;
    m.status_flt_force_e2_e = status->flt_force_e2e;
    m.status_flt_force_range = status->flt_force_range;
    m.status_flt_motor_state_timeout = status->flt_motor_state_timeout;
    m.status_flt_motor_state_invalid = status->flt_motor_state_invalid;
    m.status_flt_driver_fault = status->flt_driver_fault;
    m.status_flt_driver_watchdog = status->flt_driver_watchdog;
    m.status_flt_request_timeout = status->flt_request_timeout;
    m.status_flt_request_invalid = status->flt_request_invalid;
    m.status_voltage_saturated = status->voltage_saturated;
    m.status_flt_force_rate = status->flt_force_rate;
    m.status_flt_force_plausibility = status->flt_force_plausibility;
    m.status_flt_actuator_lost = status->flt_actuator_lost;
    m.status_force_estimated = status->force_estimated;
    m.status_clamp_force = status->clamp_force_raw;
    m.status_force_request = status->force_request_raw;
    (void)emb_ecu_status_pack(data, &m, ECU_GEN_ECU_STATUS_DLC);
}
