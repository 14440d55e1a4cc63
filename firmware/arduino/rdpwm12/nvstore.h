/* The persisted control-table image (dxl_nv_t) in the ATmega's EEPROM: two slots written in
 * turn, each with a sequence number and a CRC, so a power cut while saving keeps the older one. */
#ifndef NVSTORE_H
#define NVSTORE_H

#include "dxl_device.h"

typedef struct {
    uint8_t active;    /* save in progress */
    uint8_t slot;      /* slot being written */
    uint16_t pos;      /* next byte of it */
    uint16_t seq;      /* sequence number of the save */
    uint16_t crc;      /* CRC of header + image, computed when the save starts */
    uint16_t last_seq; /* newest valid slot's sequence */
    uint8_t last_slot;
} nvstore_t;

/* Load the newest valid slot into nv; returns 0 (nv untouched) if there is none. */
int nvstore_load(nvstore_t *st, dxl_nv_t *nv);
/* Background save: call often; starts a save when the device flags DXL_DEV_NV_DIRTY and writes
 * at most one byte per call, never waiting for the EEPROM. Nonzero while a save is in progress. */
int nvstore_service(nvstore_t *st, dxl_dev_t *d);

#endif
