/* The control table of one channel: field descriptors, streaming reads, checked writes.
 * (Declarations of the public table functions are in dxl_device.h.) */
#ifndef DXL_TABLE_H
#define DXL_TABLE_H

#include <stdint.h>

#include "dxl_device.h"

/* Reads a range byte by byte without a buffer (status packets are built from it twice: once to
 * count stuffing bytes, once to send). Undefined addresses inside the table read as 0. */
typedef struct {
    const dxl_dev_t *d;
    uint8_t ch;
    uint8_t addr;   /* next address */
    uint8_t fi;     /* index of the first field that does not end before addr */
    uint8_t fstart; /* start of the cached field (0xFF: none cached) */
    uint8_t fsize;
    int32_t value;  /* its value */
} dxl_reader_t;

void dxl_reader_init(dxl_reader_t *r, const dxl_dev_t *d, uint8_t ch, uint8_t addr);
uint8_t dxl_reader_next(dxl_reader_t *r);

/* dxl_table_write for many channels in a row (Sync Write): *hint (start with 0xFF) keeps the
 * field lookup of the first call for the next ones. */
dxl_err_t dxl_table_write_hint(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len,
                               uint8_t *hint);

/* A Sync Write of one whole RAM field to many channels (Torque Enable, Bus Watchdog, profiles,
 * Goal Position: what a host sends every cycle): dxl_table_prepare looks the field up once
 * (returns 0 where the general path is needed: EEPROM, several fields, a partial field, Goal
 * Velocity), dxl_table_write_prepared then checks and applies it per channel with the same rules
 * and errors as dxl_table_write. */
typedef struct {
    int32_t lo, hi; /* valid range */
    uint8_t i;      /* field index */
    uint8_t addr;
    uint8_t size;
    uint8_t is_signed;
    uint8_t off;    /* offset in dxl_chan_t */
    uint8_t wide;   /* stored as 16 bits (else 8) */
} dxl_prep_t;

int dxl_table_prepare(uint16_t addr, uint16_t len, dxl_prep_t *p);
dxl_err_t dxl_table_write_prepared(dxl_dev_t *d, uint8_t ch, const dxl_prep_t *p, const uint8_t *data);

/* Nonzero if every persisted field of d holds a value its write would accept (a loaded EEPROM
 * image is checked this way before use). */
int dxl_table_nv_ok(const dxl_dev_t *d);

/* Homing Offset in effect: the XL430 ignores values outside +-1024 in Position Control Mode
 * (e-Manual XL430-W250, Homing Offset (20) note). */
int32_t dxl_homing_in_effect(const dxl_chan_nv_t *nv);
/* The board ticks (no Homing Offset) a channel's pulse may take: Min/Max Position Limit within
 * what the pulse map reaches in 500..2500 us. The pulse and the profile stay inside it. */
void dxl_tick_range(const dxl_chan_nv_t *nv, int32_t *lo, int32_t *hi);
/* Ticks x 256 -> the nearest tick. */
int32_t dxl_q8_round(int32_t q8);
/* Ticks x 256 per 20 ms frame -> 0.229 rev/min (the velocity unit of the table). */
int32_t dxl_q8_per_frame_to_units(int32_t v);

#endif
