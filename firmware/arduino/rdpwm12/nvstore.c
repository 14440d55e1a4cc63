/* EEPROM layout, two slots of SLOT bytes from address 0:
 *   'R' 'D' layout seq_lo seq_hi | dxl_nv_t | crc_lo crc_hi   (CRC-16 of everything before it)
 * A byte is written only if it differs (eeprom_update_byte), about 3.4 ms each (datasheet 8.4),
 * while the main loop keeps running. If the image changes during a save, the save restarts. */
#include "nvstore.h"

#include <avr/eeprom.h>

#include "dxl_crc.h"

#define HDR 5u
/* The layout byte: any change of dxl_nv_t's size makes older images invalid (the core then
 * starts from factory defaults; see DXL_NV_CHECK). Bump the base for a same-size change. */
#define VERSION ((uint8_t)(0x10u + sizeof(dxl_nv_t)))
#define SLOT ((uint16_t)(HDR + sizeof(dxl_nv_t) + 2u))
DXL_STATIC_ASSERT(2u * (HDR + sizeof(dxl_nv_t) + 2u) <= E2END + 1u, eeprom_holds_two_slots);

static uint8_t image_byte(const dxl_nv_t *nv, uint16_t pos, uint16_t seq, uint16_t crc)
{
    if (pos < 3u)
        return pos == 0 ? 'R' : (pos == 1 ? 'D' : VERSION);
    if (pos == 3u)
        return (uint8_t)seq;
    if (pos == 4u)
        return (uint8_t)(seq >> 8);
    if (pos < HDR + sizeof(dxl_nv_t))
        return ((const uint8_t *)nv)[pos - HDR];
    return pos == HDR + sizeof(dxl_nv_t) ? (uint8_t)crc : (uint8_t)(crc >> 8);
}

static uint16_t image_crc(const dxl_nv_t *nv, uint16_t seq)
{
    uint16_t p, crc = 0;
    for (p = 0; p < HDR + sizeof(dxl_nv_t); p++)
        crc = dxl_crc_byte(crc, image_byte(nv, p, seq, 0));
    return crc;
}

/* Sequence number of a valid slot, or -1. */
static int32_t slot_seq(uint8_t slot, dxl_nv_t *out)
{
    uint16_t base = (uint16_t)(slot * SLOT), p, crc = 0, seq, stored;
    uint8_t b;
    for (p = 0; p < HDR + sizeof(dxl_nv_t); p++) {
        b = eeprom_read_byte((const uint8_t *)(base + p));
        crc = dxl_crc_byte(crc, b);
        if (p < 3u && b != (p == 0 ? 'R' : p == 1 ? 'D' : VERSION))
            return -1;
        if (p >= HDR && out)
            ((uint8_t *)out)[p - HDR] = b;
    }
    stored = eeprom_read_word((const uint16_t *)(base + HDR + sizeof(dxl_nv_t)));
    seq = eeprom_read_word((const uint16_t *)(base + 3u));
    return stored == crc ? (int32_t)seq : -1;
}

int nvstore_load(nvstore_t *st, dxl_nv_t *nv)
{
    int32_t s0 = slot_seq(0, 0), s1 = slot_seq(1, 0);
    uint8_t slot;
    if (s0 < 0 && s1 < 0)
        return 0;
    /* Newer of the two, with wrap-around of the 16-bit sequence. */
    if (s0 < 0)
        slot = 1;
    else if (s1 < 0)
        slot = 0;
    else
        slot = (int16_t)((uint16_t)s1 - (uint16_t)s0) > 0 ? 1 : 0;
    st->last_slot = slot;
    st->last_seq = (uint16_t)(slot ? s1 : s0);
    (void)slot_seq(slot, nv);
    return 1;
}

int nvstore_service(nvstore_t *st, dxl_dev_t *d)
{
    if (d->flags & DXL_DEV_NV_DIRTY) {
        d->flags &= (uint8_t)~DXL_DEV_NV_DIRTY;
        st->active = 1;
        st->slot = (uint8_t)(st->last_slot ^ 1u);
        st->seq = (uint16_t)(st->last_seq + 1u);
        st->pos = 0;
        st->crc = image_crc(&d->nv, st->seq);
    }
    if (!st->active || !eeprom_is_ready())
        return st->active;
    eeprom_update_byte((uint8_t *)(st->slot * SLOT + st->pos), image_byte(&d->nv, st->pos, st->seq, st->crc));
    if (++st->pos >= SLOT) {
        st->active = 0;
        st->last_slot = st->slot;
        st->last_seq = st->seq;
    }
    return st->active;
}
