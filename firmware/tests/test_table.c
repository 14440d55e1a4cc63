/* Control table: layout, read/write rules, EEPROM lock, persisted image. */
#include <string.h>

#include "bench.h"
#include "check.h"
#include "dxl_device.h"
#include "dxl_table.h"

static dxl_dev_t dev;

static void fresh(uint8_t nch)
{
    dxl_dev_init(&dev, nch, NULL, 0);
}

static dxl_err_t wr(uint8_t ch, uint16_t addr, int32_t v, uint16_t size)
{
    uint8_t b[4];
    uint16_t k;
    for (k = 0; k < size; k++)
        b[k] = (uint8_t)((uint32_t)v >> (8 * k));
    return dxl_table_write(&dev, ch, addr, b, size);
}

static int32_t rd(uint8_t ch, uint16_t addr, uint16_t size)
{
    uint8_t b[4] = {0, 0, 0, 0};
    uint32_t v = 0;
    uint16_t k;
    if (dxl_table_read(&dev, ch, addr, size, b) != DXL_ERR_NONE)
        return -999999;
    for (k = 0; k < size; k++)
        v |= (uint32_t)b[k] << (8 * k);
    if (size == 2 && (v & 0x8000))
        v |= 0xFFFF0000u;
    return (int32_t)v;
}

void test_table_read_layout(void)
{
    uint8_t all[DXL_TABLE_END];
    fresh(12);
    CHECK_EQ(rd(0, 0, 2), 21060);
    CHECK_EQ(rd(0, 6, 1), 1);
    CHECK_EQ(rd(0, 7, 1), 1);
    CHECK_EQ(rd(11, 7, 1), 12);
    CHECK_EQ(rd(0, 8, 1), 3);
    CHECK_EQ(rd(0, 11, 1), 3);
    CHECK_EQ(rd(0, 14, 2), -500);
    CHECK_EQ(rd(0, 16, 2), 3499);
    CHECK_EQ(rd(0, 48, 4), 4095);
    CHECK_EQ(rd(0, 52, 4), 0);
    CHECK_EQ(rd(0, 63, 1), 1);
    CHECK_EQ(rd(0, 68, 1), 2);
    CHECK_EQ(rd(0, 132, 4), 2048); /* unknown at power-up: the middle of the limits */
    CHECK_EQ(rd(0, 116, 4), 2048); /* goal starts at present */
    /* Gaps read as zero; the whole table reads; beyond it is an Access Error. */
    CHECK_EQ(dxl_table_read(&dev, 0, 0, DXL_TABLE_END, all), DXL_ERR_NONE);
    CHECK_EQ(all[12], 0);
    CHECK_EQ(all[18], 0);
    CHECK_EQ(all[100], 0);
    CHECK_EQ(all[0], 0x44);
    CHECK_EQ(all[1], 0x52);
    CHECK_EQ(all[150], 0);                    /* 147..167: nothing there */
    CHECK_EQ(all[168], 224);                  /* Indirect Address 1 names its own data byte */
    CHECK_EQ(all[169], 0);
    CHECK_EQ(all[168 + 2 * 15], 239);         /* Indirect Address 16 */
    CHECK_EQ(all[205], 0);                    /* Indirect Address 17-28: not on this board */
    CHECK_EQ(dxl_table_read(&dev, 0, 146, 2, all), DXL_ERR_NONE);
    CHECK_EQ(dxl_table_read(&dev, 0, DXL_TABLE_END - 1, 2, all), DXL_ERR_ACCESS);
    CHECK_EQ(dxl_table_read(&dev, 0, 240, 1, all), DXL_ERR_ACCESS); /* Indirect Data 17 */
    CHECK_EQ(dxl_table_read(&dev, 0, 10, 0, all), DXL_ERR_ACCESS);
    /* Reading from the middle of a field gives its upper bytes. */
    CHECK_EQ(rd(0, 17, 1), 3499 >> 8);
}

void test_table_write_rules(void)
{
    uint8_t b[8] = {0};
    fresh(2);
    CHECK_EQ(wr(0, 0, 1060, 2), DXL_ERR_ACCESS);   /* read-only */
    CHECK_EQ(wr(0, 12, 1, 1), DXL_ERR_ACCESS);     /* undefined */
    CHECK_EQ(wr(0, 132, 5, 4), DXL_ERR_ACCESS);    /* read-only */
    CHECK_EQ(wr(0, 116, 100, 2), DXL_ERR_DATA_LENGTH); /* part of Goal Position */
    CHECK_EQ(wr(0, 117, 100, 1), DXL_ERR_DATA_LENGTH); /* starts inside a field */
    CHECK_EQ(dxl_table_write(&dev, 0, 146, b, 2), DXL_ERR_ACCESS); /* past the end */
    CHECK_EQ(dxl_table_write(&dev, 0, 65, b, 0), DXL_ERR_ACCESS);
    CHECK_EQ(wr(0, 11, 1, 1), DXL_ERR_DATA_RANGE); /* only Position Control Mode */
    CHECK_EQ(wr(0, 11, 3, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 8, 5, 1), DXL_ERR_DATA_RANGE);  /* 3 Mbps is beyond a 16 MHz UART */
    CHECK_EQ(wr(0, 10, 2, 1), DXL_ERR_DATA_RANGE); /* unused drive-mode bit */
    CHECK_EQ(wr(0, 10, 5, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 64, 2, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ(wr(0, 112, 40000, 4), DXL_ERR_DATA_RANGE);
    CHECK_EQ(wr(0, 98, 128, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ(wr(0, 14, -20000, 2), DXL_ERR_DATA_RANGE);
    CHECK_EQ(wr(0, 14, 1000, 2), DXL_ERR_NONE);
    CHECK_EQ(rd(0, 14, 2), 1000);
    CHECK_EQ(wr(0, 104, 438, 4), DXL_ERR_DATA_LIMIT); /* beyond Velocity Limit 437 */
    CHECK_EQ(wr(0, 104, -437, 4), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 48, 3000, 4), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 116, 3001, 4), DXL_ERR_DATA_LIMIT);
    CHECK_EQ(wr(0, 116, 3000, 4), DXL_ERR_NONE);
    /* All or nothing: LED ok but Status Return Level bad leaves LED unchanged. */
    b[0] = 1; /* LED (65) */
    b[1] = 0; /* 66, 67 undefined */
    CHECK_EQ(dxl_table_write(&dev, 0, 65, b, 2), DXL_ERR_ACCESS);
    CHECK_EQ(rd(0, 65, 1), 0);
    /* A write covering several fields: Torque Enable + LED. */
    b[0] = 0;
    b[1] = 1;
    CHECK_EQ(dxl_table_write(&dev, 0, 64, b, 2), DXL_ERR_NONE);
    CHECK_EQ(rd(0, 65, 1), 1);
    /* The other channel is untouched. */
    CHECK_EQ(rd(1, 65, 1), 0);
    CHECK_EQ(rd(1, 48, 4), 4095);
}

void test_table_eeprom_lock(void)
{
    fresh(3);
    CHECK_EQ(wr(1, 64, 1, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 48, 3000, 4), DXL_ERR_ACCESS); /* own EEPROM locked */
    CHECK_EQ(wr(0, 48, 3000, 4), DXL_ERR_NONE);   /* another channel's is not */
    CHECK_EQ(wr(0, 8, 1, 1), DXL_ERR_ACCESS);     /* board-level Baud Rate: locked by any torque */
    CHECK_EQ(wr(0, 32, 55, 2), DXL_ERR_ACCESS);
    CHECK_EQ(wr(1, 116, 2000, 4), DXL_ERR_NONE);  /* RAM still writable */
    CHECK_EQ(wr(1, 64, 0, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 48, 3000, 4), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 8, 1, 1), DXL_ERR_NONE);
    CHECK(dev.flags & DXL_DEV_BAUD_PENDING);
    CHECK(dev.flags & DXL_DEV_NV_DIRTY);
    CHECK_EQ(rd(2, 8, 1), 1); /* one UART: every channel reads the same Baud Rate */
}

void test_table_limits_in_same_write(void)
{
    uint8_t b[72];
    fresh(1);
    memset(b, 0, sizeof(b));
    /* 48..119: Max/Min Position Limit then, further on, Goal Position 3500 (limit 4000 new). */
    b[0] = (uint8_t)(4000 & 0xFF);
    b[1] = (uint8_t)(4000 >> 8);
    b[4] = 0xB8; /* min 3000 */
    b[5] = 0x0B;
    CHECK_EQ(dxl_table_check(&dev, 0, 48, b, 8), DXL_ERR_NONE);
    CHECK_EQ(dxl_table_write(&dev, 0, 48, b, 8), DXL_ERR_NONE);
    CHECK_EQ(rd(0, 52, 4), 3000);
    CHECK_EQ(wr(0, 116, 2999, 4), DXL_ERR_DATA_LIMIT);
}

void test_table_id_rules(void)
{
    fresh(4);
    CHECK_EQ(wr(0, 7, 2, 1), DXL_ERR_DATA_RANGE); /* channel 1 has ID 2 */
    CHECK_EQ(wr(0, 7, 253, 1), DXL_ERR_DATA_RANGE);
    CHECK_EQ(wr(0, 7, 40, 1), DXL_ERR_NONE);
    CHECK_EQ(dxl_dev_find(&dev, 40), 0);
    CHECK_EQ(dxl_dev_find(&dev, 1), -1);
    CHECK_EQ(wr(1, 7, 1, 1), DXL_ERR_NONE); /* ID 1 is free now */
}

void test_nv_valid(void)
{
    static dxl_nv_t nv;
    dxl_nv_defaults(&nv, 12);
    nv.ch[0].id = 77;
    dxl_dev_init(&dev, 12, &nv, 0);
    CHECK_EQ(dxl_dev_find(&dev, 77), 0); /* a valid image is used as is */
    nv.ch[3].id = nv.ch[5].id;            /* two channels with one ID */
    dxl_dev_init(&dev, 12, &nv, 0);
    CHECK_EQ(dxl_dev_find(&dev, 77), -1);
    CHECK_EQ(dev.nv.ch[3].id, 4);
    dxl_nv_defaults(&nv, 12);
    nv.ch[0].operating_mode = 1; /* a value its write would refuse */
    nv.ch[0].id = 77;
    dxl_dev_init(&dev, 12, &nv, 0);
    CHECK_EQ(dev.nv.ch[0].id, 1);
    dxl_nv_defaults(&nv, 12);
    nv.ch[0].drive_mode = 2;
    nv.ch[0].id = 77;
    dxl_dev_init(&dev, 12, &nv, 0);
    CHECK_EQ(dev.nv.ch[0].id, 1);
    /* An erased EEPROM (all 0xFF) is not a valid image: the board starts from defaults. */
    memset(&nv, 0xFF, sizeof(nv));
    dxl_dev_init(&dev, 12, &nv, 0);
    CHECK_EQ(dev.nv.ch[11].id, 12);
    CHECK_EQ(dev.nv.board.baud, 3);
    /* In place (the AVR loads the EEPROM straight into the device). */
    dxl_nv_defaults(&dev.nv, 12);
    dev.nv.ch[2].id = 99;
    dxl_dev_init(&dev, 12, &dev.nv, 0);
    CHECK_EQ(dxl_dev_find(&dev, 99), 2);
}

/* The Sync Write path for one RAM field (dxl_table_prepare / _write_prepared) gives the same
 * result and error as the general dxl_table_write, for every field and awkward values. */
void test_table_prepared_write_matches_general(void)
{
    static const uint8_t addrs[] = {0, 7, 14, 63, 64, 65, 68, 69, 70, 98, 104, 108, 112, 116, 120, 132, 146};
    static const int32_t values[] = {0, 1, 2, -1, 127, 128, 255, 1000, 2048, 4095, 4096, 32767, 32768, -4096};
    static dxl_dev_t a, b;
    size_t i, j;
    int t;
    for (t = 0; t < 3; t++) /* torque off; on; watchdog tripped */
        for (i = 0; i < sizeof(addrs); i++) {
            uint8_t size = 0;
            dxl_prep_t prep;
            fresh(2);
            (void)dxl_table_get(&dev, 0, addrs[i], &size);
            if (!dxl_table_prepare(addrs[i], size, &prep))
                continue;
            CHECK(addrs[i] >= 64 && addrs[i] != 104);
            if (t >= 1)
                CHECK_EQ(wr(0, 64, 1, 1), DXL_ERR_NONE);
            CHECK_EQ(wr(0, 48, 3000, 4) == DXL_ERR_NONE || t >= 1, 1);
            if (t == 2) {
                dev.ch[0].watchdog = 0xFF;
            }
            for (j = 0; j < sizeof(values) / sizeof(values[0]); j++) {
                uint8_t buf[4];
                uint8_t k;
                dxl_err_t e1, e2;
                for (k = 0; k < 4; k++)
                    buf[k] = (uint8_t)((uint32_t)values[j] >> (8 * k));
                memcpy(&a, &dev, sizeof(dev));
                memcpy(&b, &dev, sizeof(dev));
                e1 = dxl_table_write(&a, 0, addrs[i], buf, size);
                e2 = dxl_table_write_prepared(&b, 0, &prep, buf);
                CHECK_EQ(e2, e1);
                CHECK(memcmp(&a.ch, &b.ch, sizeof(a.ch)) == 0);
                CHECK(memcmp(&a.nv, &b.nv, sizeof(a.nv)) == 0);
                CHECK_EQ(b.flags, a.flags);
            }
        }
    /* Not for EEPROM, Goal Velocity (its limit), partial or multi-field writes. */
    {
        dxl_prep_t prep;
        CHECK(!dxl_table_prepare(7, 1, &prep));
        CHECK(!dxl_table_prepare(104, 4, &prep));
        CHECK(!dxl_table_prepare(116, 2, &prep));
        CHECK(!dxl_table_prepare(108, 8, &prep));
        CHECK(dxl_table_prepare(116, 4, &prep));
    }
}
