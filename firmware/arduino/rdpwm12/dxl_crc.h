/* CRC-16/BUYPASS as used by Dynamixel Protocol 2.0. */
#ifndef DXL_CRC_H
#define DXL_CRC_H

#include <stdint.h>

#include "dxl_config.h"

#ifdef DXL_CRC_NIBBLE
/* 16-entry table, two lookups per byte: 32 bytes of flash instead of 512 (the AVR build). */
extern const uint16_t dxl_crc_table[16] DXL_PROGMEM;
#define DXL_CRC_NIB_(crc, n) ((uint16_t)((uint16_t)((crc) << 4) ^ DXL_PGM_U16(&dxl_crc_table[(uint8_t)(((crc) >> 12) ^ (n))])))
#define DXL_CRC_STEP_(crc, b) DXL_CRC_NIB_(DXL_CRC_NIB_((crc), (uint8_t)((b) >> 4)), (uint8_t)((b) & 15u))
#else
/* 256-entry table, one lookup per byte. */
extern const uint16_t dxl_crc_table[256] DXL_PROGMEM;
#define DXL_CRC_STEP_(crc, b)                                                                          \
    ((uint16_t)((uint16_t)((crc) << 8) ^ DXL_PGM_U16(&dxl_crc_table[(uint8_t)(((crc) >> 8) ^ (b))])))
#endif

/* Shift one byte into a running CRC, inline, for the per-byte loops (parameters received, data
 * sent); b and crc are evaluated more than once. Elsewhere dxl_crc_byte() keeps the code small. */
#define dxl_crc_step(crc, b) DXL_CRC_STEP_(crc, b)

/* Shift one byte into a running CRC. */
uint16_t dxl_crc_byte(uint16_t crc, uint8_t b);
/* CRC of len bytes, continuing from crc (0 to start a packet). */
uint16_t dxl_crc(uint16_t crc, const uint8_t *data, uint16_t len);

#endif
