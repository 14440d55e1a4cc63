/* Dynamixel Protocol 2.0 constants (ROBOTIS e-Manual, Protocol 2.0) and the control-table
 * addresses of the RD-PWM12 board, which follow the XL430-W250 wherever the field exists. */
#ifndef DXL_PROTO_H
#define DXL_PROTO_H

#define DXL_BROADCAST_ID 0xFEu
#define DXL_MAX_ID 252u

/* Instructions (e-Manual Protocol 2.0, Instruction). */
enum {
    DXL_INST_PING = 0x01,
    DXL_INST_READ = 0x02,
    DXL_INST_WRITE = 0x03,
    DXL_INST_REG_WRITE = 0x04,
    DXL_INST_ACTION = 0x05,
    DXL_INST_FACTORY_RESET = 0x06,
    DXL_INST_REBOOT = 0x08,
    DXL_INST_CLEAR = 0x10,
    DXL_INST_STATUS = 0x55,
    DXL_INST_SYNC_READ = 0x82,
    DXL_INST_SYNC_WRITE = 0x83,
    DXL_INST_FAST_SYNC_READ = 0x8A,
    DXL_INST_BULK_READ = 0x92,
    DXL_INST_BULK_WRITE = 0x93,
    DXL_INST_FAST_BULK_READ = 0x9A
};

/* Status packet error numbers (bits 0-6) and the Alert flag (bit 7). */
typedef enum {
    DXL_ERR_NONE = 0,
    DXL_ERR_RESULT_FAIL = 1,
    DXL_ERR_INSTRUCTION = 2,
    DXL_ERR_CRC = 3,
    DXL_ERR_DATA_RANGE = 4,
    DXL_ERR_DATA_LENGTH = 5,
    DXL_ERR_DATA_LIMIT = 6,
    DXL_ERR_ACCESS = 7
} dxl_err_t;
#define DXL_ALERT 0x80u

/* Hardware Error Status (70) / Shutdown (63) bits. */
#define DXL_HW_INPUT_VOLTAGE 0x01u
#define DXL_HW_OVERHEATING 0x04u

/* Control table addresses. 14 and 16 are the board's own (unused on every X-series servo). */
enum {
    DXL_ADDR_MODEL_NUMBER = 0,
    DXL_ADDR_MODEL_INFORMATION = 2,
    DXL_ADDR_FIRMWARE_VERSION = 6,
    DXL_ADDR_ID = 7,
    DXL_ADDR_BAUD_RATE = 8,
    DXL_ADDR_RETURN_DELAY = 9,
    DXL_ADDR_DRIVE_MODE = 10,
    DXL_ADDR_OPERATING_MODE = 11,
    DXL_ADDR_PULSE_AT_0 = 14,
    DXL_ADDR_PULSE_AT_4095 = 16,
    DXL_ADDR_HOMING_OFFSET = 20,
    DXL_ADDR_MOVING_THRESHOLD = 24,
    DXL_ADDR_TEMPERATURE_LIMIT = 31,
    DXL_ADDR_MAX_VOLTAGE = 32,
    DXL_ADDR_MIN_VOLTAGE = 34,
    DXL_ADDR_VELOCITY_LIMIT = 44,
    DXL_ADDR_MAX_POSITION = 48,
    DXL_ADDR_MIN_POSITION = 52,
    DXL_ADDR_SHUTDOWN = 63,
    DXL_ADDR_TORQUE_ENABLE = 64,
    DXL_ADDR_LED = 65,
    DXL_ADDR_STATUS_RETURN_LEVEL = 68,
    DXL_ADDR_REGISTERED = 69,
    DXL_ADDR_HW_ERROR = 70,
    DXL_ADDR_BUS_WATCHDOG = 98,
    DXL_ADDR_GOAL_VELOCITY = 104,
    DXL_ADDR_PROFILE_ACCELERATION = 108,
    DXL_ADDR_PROFILE_VELOCITY = 112,
    DXL_ADDR_GOAL_POSITION = 116,
    DXL_ADDR_REALTIME_TICK = 120,
    DXL_ADDR_MOVING = 122,
    DXL_ADDR_MOVING_STATUS = 123,
    DXL_ADDR_PRESENT_VELOCITY = 128,
    DXL_ADDR_PRESENT_POSITION = 132,
    DXL_ADDR_VELOCITY_TRAJECTORY = 136,
    DXL_ADDR_POSITION_TRAJECTORY = 140,
    DXL_ADDR_PRESENT_INPUT_VOLTAGE = 144,
    DXL_ADDR_PRESENT_TEMPERATURE = 146,
    DXL_ADDR_INDIRECT_ADDRESS = 168, /* Indirect Address k (k = 0..DXL_INDIRECT_N-1) at 168 + 2k */
    DXL_ADDR_INDIRECT_DATA = 224     /* Indirect Data k at 224 + k */
};
#define DXL_EEPROM_END 64u /* addresses below are EEPROM, locked while torque is on */

#endif
