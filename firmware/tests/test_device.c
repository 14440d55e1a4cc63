/* The board on a simulated 1 Mbps wire: dispatch, reply timing, peers on a shared bus, faults. */
#include <stdlib.h>
#include <string.h>

#include "bench.h"
#include "check.h"
#include "dxl_crc.h"
#include "dxl_device.h"
#include "dxl_table.h"

static bench_t B;

static size_t ask(uint8_t id, uint8_t inst, const uint8_t *prm, size_t n)
{
    uint8_t pk[600];
    size_t len = pkt_build(pk, id, inst, prm, n);
    bench_clear(&B);
    return bench_exchange(&B, pk, len, 3000);
}

/* Status packets in B.out: count them, and check each one's ID/err; returns count. */
static int statuses(uint8_t *ids, uint8_t *errs, int max)
{
    size_t off = 0;
    int n = 0;
    while (off < B.nout) {
        uint8_t id, err;
        size_t len = pkt_status(B.out + off, B.nout - off, &id, &err, NULL, NULL);
        if (!len)
            return -1;
        if (n < max) {
            ids[n] = id;
            errs[n] = err;
        }
        n++;
        off += len;
    }
    return n;
}

static void w8(uint8_t id, uint8_t addr, uint8_t v)
{
    uint8_t p[3] = {addr, 0, v};
    ask(id, DXL_INST_WRITE, p, 3);
}

void test_dev_ping_and_broadcast(void)
{
    uint8_t ids[16], errs[16], data[8];
    size_t nd;
    bench_init(&B, 12);
    CHECK(ask(5, DXL_INST_PING, NULL, 0) > 0);
    CHECK_EQ(statuses(ids, errs, 16), 1);
    CHECK_EQ(ids[0], 5);
    CHECK(pkt_status(B.out, B.nout, ids, errs, data, &nd));
    CHECK_EQ(nd, 3);
    CHECK_EQ(data[0] | (data[1] << 8), 21060);
    CHECK_EQ(data[2], 1);
    CHECK_EQ(ask(13, DXL_INST_PING, NULL, 0), 0);
    /* Broadcast ping: all 12, in ID order even after renumbering. */
    w8(3, 7, 200);
    w8(12, 7, 2 + 100);
    ask(DXL_BROADCAST_ID, DXL_INST_PING, NULL, 0);
    CHECK_EQ(statuses(ids, errs, 16), 12);
    CHECK_EQ(ids[0], 1);
    CHECK_EQ(ids[1], 2);
    CHECK_EQ(ids[2], 4);
    CHECK_EQ(ids[9], 11);
    CHECK_EQ(ids[10], 102);
    CHECK_EQ(ids[11], 200);
    /* Back to back: 12 x 14 bytes without a gap, although IDs 3, 12 and 13-101 are missing. */
    CHECK_EQ(B.nout, 12 * 14);
    CHECK_EQ(B.out_t[B.nout - 1] - B.out_t[0], (B.nout - 1) * 10);
}

void test_dev_return_delay(void)
{
    uint8_t pk[32];
    size_t n;
    bench_init(&B, 2);
    /* RDT 0: the reply starts within a few us of the request's last stop bit (this host model
     * runs the device every us; the AVR adds its own processing, measured in simavr). */
    n = pkt_build(pk, 1, DXL_INST_PING, NULL, 0);
    bench_clear(&B);
    bench_exchange(&B, pk, n, 2000);
    CHECK(B.nout == 14);
    CHECK(B.out_t[0] - B.last_in <= 2);
    /* RDT 100 (200 us). */
    w8(1, 9, 100);
    bench_clear(&B);
    bench_exchange(&B, pk, n, 2000);
    CHECK(B.out_t[0] - B.last_in >= 200);
    CHECK(B.out_t[0] - B.last_in <= 202);
}

void test_dev_sync_read_back_to_back(void)
{
    uint8_t prm[4 + 12], ids[16], errs[16];
    int k;
    bench_init(&B, 12);
    prm[0] = 132;
    prm[1] = 0;
    prm[2] = 4;
    prm[3] = 0;
    for (k = 0; k < 12; k++)
        prm[4 + k] = (uint8_t)(12 - k); /* answered in list order, not ID order */
    ask(DXL_BROADCAST_ID, DXL_INST_SYNC_READ, prm, 16);
    CHECK_EQ(statuses(ids, errs, 16), 12);
    CHECK_EQ(ids[0], 12);
    CHECK_EQ(ids[11], 1);
    /* With RDT 0 the 180 bytes go out without a gap: 10 us per byte on the wire. */
    CHECK_EQ(B.nout, 12 * 15);
    CHECK_EQ(B.out_t[B.nout - 1] - B.out_t[0], (B.nout - 1) * 10);
    /* A range past the table: every listed channel answers Access Error, with the 10 bytes
     * asked for as zeros (as an XL430: the SDK's getData indexes them whatever the error). */
    prm[0] = 236;
    prm[2] = 10;
    ask(DXL_BROADCAST_ID, DXL_INST_SYNC_READ, prm, 6);
    CHECK_EQ(statuses(ids, errs, 16), 2);
    CHECK_EQ(errs[0], DXL_ERR_ACCESS);
    CHECK_EQ(B.nout, 2 * (11 + 10));
    CHECK_EQ(B.out[9], 0);
    CHECK_EQ(B.out[18], 0);
}

/* Bytes of a status packet another device would send. */
static size_t foreign_status(uint8_t *out, uint8_t id, const uint8_t *data, size_t n)
{
    size_t k, o = 0;
    uint16_t crc;
    out[o++] = 0xFF;
    out[o++] = 0xFF;
    out[o++] = 0xFD;
    out[o++] = 0x00;
    out[o++] = id;
    out[o++] = (uint8_t)(n + 4);
    out[o++] = 0;
    out[o++] = 0x55;
    out[o++] = 0;
    for (k = 0; k < n; k++)
        out[o++] = data[k];
    crc = dxl_crc(0, out, (uint16_t)o);
    out[o++] = (uint8_t)crc;
    out[o++] = (uint8_t)(crc >> 8);
    return o;
}

void test_dev_sync_read_foreign_peer(void)
{
    /* List 1 (ours), 50 (a Dynamixel on the same bus), 2 (ours). */
    uint8_t prm[] = {132, 0, 4, 0, 1, 50, 2}, pk[64], fs[32], ids[8], errs[8];
    static const uint8_t pos[4] = {0x10, 0x20, 0, 0};
    size_t n = pkt_build(pk, DXL_BROADCAST_ID, DXL_INST_SYNC_READ, prm, sizeof(prm)), m;
    uint32_t t_fs_end;
    bench_init(&B, 2);
    bench_send(&B, pk, n);
    bench_run(&B, 400); /* ID 1 answers (150 us); ID 2 must wait for ID 50 */
    CHECK_EQ(B.nout, 15);
    m = foreign_status(fs, 50, pos, 4);
    bench_send(&B, fs, m); /* ID 50 answers */
    t_fs_end = B.now;
    bench_run(&B, 400);
    CHECK_EQ(B.nout, 30);
    CHECK(B.out_t[15] >= t_fs_end);
    CHECK(B.out_t[15] - t_fs_end <= 3);
    CHECK(pkt_status(B.out + 15, 15, ids, errs, NULL, NULL));
    CHECK_EQ(ids[0], 2);
    /* ID 50 absent: ID 2 answers after DXL_PEER_TIMEOUT_US of silence. */
    bench_clear(&B);
    bench_send(&B, pk, n);
    bench_run(&B, 150 + DXL_PEER_TIMEOUT_US - 50);
    CHECK_EQ(B.nout, 15);
    bench_run(&B, 200);
    CHECK_EQ(B.nout, 30);
}

void test_dev_fast_sync_read_foreign(void)
{
    /* Fast Sync Read of 5 (another device), 1, 9 (another), 2: this board folds the others'
     * parts into the CRC it continues; the whole packet must check as one. */
    uint8_t prm[] = {132, 0, 4, 0, 5, 1, 9, 2}, pk[64], whole[128], seg[16];
    size_t n = pkt_build(pk, DXL_BROADCAST_ID, DXL_INST_FAST_SYNC_READ, prm, sizeof(prm)), w = 0, k;
    uint16_t crc;
    bench_init(&B, 2);
    dxl_table_poke(&B.dev, 0, 132, 4, 166);
    dxl_table_poke(&B.dev, 1, 132, 4, 2079);
    bench_send(&B, pk, n);
    /* Device 5 sends the header (LEN = 1 + 4 x 8) and its part. */
    whole[w++] = 0xFF;
    whole[w++] = 0xFF;
    whole[w++] = 0xFD;
    whole[w++] = 0x00;
    whole[w++] = 0xFE;
    whole[w++] = 33;
    whole[w++] = 0;
    whole[w++] = 0x55;
    whole[w++] = 0;
    whole[w++] = 5;
    whole[w++] = 0x11;
    whole[w++] = 0x22;
    whole[w++] = 0;
    whole[w++] = 0;
    crc = dxl_crc(0, whole, (uint16_t)w);
    whole[w++] = (uint8_t)crc;
    whole[w++] = (uint8_t)(crc >> 8);
    bench_send(&B, whole, w);
    bench_run(&B, 200);
    CHECK_EQ(B.nout, 8); /* ours for ID 1, at once */
    memcpy(whole + w, B.out, B.nout);
    w += B.nout;
    /* Device 9 appends its part, continuing the CRC. */
    seg[0] = 0;
    seg[1] = 9;
    seg[2] = 0x33;
    seg[3] = 0x44;
    seg[4] = 0;
    seg[5] = 0;
    crc = dxl_crc(dxl_crc(0, whole, (uint16_t)w), seg, 6);
    seg[6] = (uint8_t)crc;
    seg[7] = (uint8_t)(crc >> 8);
    bench_send(&B, seg, 8);
    memcpy(whole + w, seg, 8);
    w += 8;
    bench_run(&B, 200);
    CHECK_EQ(B.nout, 16);
    memcpy(whole + w, B.out + 8, 8);
    w += 8;
    CHECK_EQ(w, 8 + 4 * 8);
    crc = dxl_crc(0, whole, (uint16_t)(w - 2));
    CHECK_EQ(crc, whole[w - 2] | (whole[w - 1] << 8));
    CHECK_EQ(whole[17], 1);    /* our ID */
    CHECK_EQ(whole[18], 166);  /* our data */
    CHECK_EQ(whole[33], 2);
    CHECK_EQ(whole[34], 0x1F);
    /* If device 9 never answers, the chain is broken and ID 2 stays silent. */
    bench_clear(&B);
    bench_send(&B, pk, n);
    bench_send(&B, whole, 16);
    bench_run(&B, 5000);
    CHECK_EQ(B.nout, 8);
    CHECK(!dxl_dev_busy(&B.dev));
    /* All ours: one packet, header first, RDT once. */
    prm[4] = 2;
    prm[5] = 1;
    ask(DXL_BROADCAST_ID, DXL_INST_FAST_SYNC_READ, prm, 6);
    CHECK_EQ(B.nout, 8 + 2 * 8);
    CHECK_EQ(B.out[9], 2);
    crc = dxl_crc(0, B.out, (uint16_t)(B.nout - 2));
    CHECK_EQ(crc, B.out[B.nout - 2] | (B.out[B.nout - 1] << 8));
    for (k = 1; k < B.nout; k++)
        CHECK_EQ(B.out_t[k] - B.out_t[k - 1], 10);
}

void test_dev_bulk(void)
{
    /* Bulk write: ID 1 LED, ID 3 Goal Position; bulk read them back in one exchange. */
    uint8_t bw[] = {1, 65, 0, 1, 0, 1, 3, 116, 0, 4, 0, 0x00, 0x09, 0, 0};
    uint8_t br[] = {3, 116, 0, 4, 0, 1, 65, 0, 1, 0}, data[8], id, err;
    size_t nd, len;
    bench_init(&B, 3);
    CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_BULK_WRITE, bw, sizeof(bw)), 0);
    ask(DXL_BROADCAST_ID, DXL_INST_BULK_READ, br, sizeof(br));
    len = pkt_status(B.out, B.nout, &id, &err, data, &nd);
    CHECK(len > 0);
    CHECK_EQ(id, 3);
    CHECK_EQ(nd, 4);
    CHECK_EQ(data[0] | (data[1] << 8), 0x900);
    CHECK(pkt_status(B.out + len, B.nout - len, &id, &err, data, &nd));
    CHECK_EQ(id, 1);
    CHECK_EQ(nd, 1);
    CHECK_EQ(data[0], 1);
    /* Fast Bulk Read of different lengths. */
    ask(DXL_BROADCAST_ID, DXL_INST_FAST_BULK_READ, br, sizeof(br));
    CHECK_EQ(B.nout, 8 + (4 + 4) + (1 + 4));
    CHECK_EQ(B.out[5], 1 + 8 + 5);
    CHECK_EQ(dxl_crc(0, B.out, (uint16_t)(B.nout - 2)), B.out[B.nout - 2] | (B.out[B.nout - 1] << 8));
    /* Sync write with a truncated last block: whole blocks apply, the rest is ignored. */
    {
        uint8_t sw[] = {65, 0, 1, 0, 1, 0, 2, 1, 3};
        CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_SYNC_WRITE, sw, sizeof(sw)), 0);
        CHECK_EQ(B.dev.ch[0].led, 0);
        CHECK_EQ(B.dev.ch[1].led, 1);
        CHECK_EQ(B.dev.ch[2].led, 0);
    }
}

void test_dev_reg_write_action(void)
{
    uint8_t rw[] = {116, 0, 0x00, 0x0A, 0, 0}, ids[4], errs[4];
    bench_init(&B, 3);
    /* Broadcast REG_WRITE: everyone stages, nobody answers; broadcast ACTION applies. */
    CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_REG_WRITE, rw, sizeof(rw)), 0);
    CHECK_EQ(dxl_table_get(&B.dev, 2, 69, NULL), 1);
    CHECK_EQ(dxl_table_get(&B.dev, 2, 116, NULL), 2048);
    CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_ACTION, NULL, 0), 0);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 0xA00);
    CHECK_EQ(dxl_table_get(&B.dev, 2, 116, NULL), 0xA00);
    CHECK_EQ(dxl_table_get(&B.dev, 2, 69, NULL), 0);
    /* A REG_WRITE that would fail is refused at once. */
    rw[0] = 0;
    ask(1, DXL_INST_REG_WRITE, rw, sizeof(rw));
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(errs[0], DXL_ERR_ACCESS);
    ask(1, DXL_INST_ACTION, NULL, 0);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(errs[0], DXL_ERR_INSTRUCTION);
}

void test_dev_reboot_factory_reset(void)
{
    uint8_t opt, ids[4], errs[4];
    bench_init(&B, 3);
    w8(2, 7, 20);  /* channel 1: ID 20 */
    w8(20, 9, 7);  /* RDT 7 */
    w8(1, 65, 1);
    dxl_chan_latch(&B.dev, 0, DXL_HW_OVERHEATING);
    /* REBOOT: the status (still with Alert) then RAM defaults. */
    ask(1, DXL_INST_REBOOT, NULL, 0);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(errs[0], DXL_ALERT);
    CHECK_EQ(B.dev.ch[0].hw_error, 0);
    CHECK_EQ(B.dev.ch[0].led, 0);
    /* Factory reset 0x01 keeps the ID, resets the rest. */
    opt = 0x01;
    ask(20, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(ids[0], 20);
    CHECK_EQ(B.dev.nv.ch[1].id, 20);
    CHECK_EQ(B.dev.nv.ch[1].return_delay, 0);
    /* 0xFF resets the ID too (channel 1 -> ID 2); broadcast 0xFF is ignored. */
    w8(20, 9, 7);
    opt = 0xFF;
    CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_FACTORY_RESET, &opt, 1), 0);
    CHECK_EQ(B.dev.nv.ch[1].return_delay, 7);
    ask(20, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(ids[0], 20); /* answered from the old ID */
    CHECK_EQ(B.dev.nv.ch[1].id, 2);
    /* Not while torque is on: answered, not done. */
    w8(2, 9, 7);
    w8(2, 64, 1);
    ask(2, DXL_INST_FACTORY_RESET, &opt, 1);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(B.dev.nv.ch[1].return_delay, 7);
    /* Baud change by factory reset is applied later (flag for the HAL). */
    w8(2, 64, 0);
    B.dev.flags = 0;
    w8(3, 8, 1);
    CHECK(B.dev.flags & DXL_DEV_BAUD_PENDING);
}

void test_dev_status_return_level(void)
{
    uint8_t rd[] = {132, 0, 4, 0}, sr[] = {132, 0, 4, 0, 1, 2};
    bench_init(&B, 2);
    w8(1, 68, 0);
    CHECK_EQ(ask(1, DXL_INST_READ, rd, 4), 0);
    CHECK(ask(1, DXL_INST_PING, NULL, 0) > 0);
    w8(1, 68, 1); /* silent itself */
    CHECK_EQ(B.nout, 0);
    CHECK(ask(1, DXL_INST_READ, rd, 4) > 0);
    /* In a sync read a silent channel is skipped and the next one does not wait for it. */
    w8(1, 68, 0);
    ask(DXL_BROADCAST_ID, DXL_INST_SYNC_READ, sr, sizeof(sr));
    CHECK_EQ(B.nout, 15);
    CHECK(B.out_t[0] - B.last_in < 5);
}

void test_dev_bad_input(void)
{
    uint8_t ids[4], errs[4], prm[8] = {132, 0, 4, 0, 1, 2, 3, 4}, pk[32];
    size_t n;
    bench_init(&B, 2);
    ask(1, 0x07, NULL, 0); /* undefined instruction */
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(errs[0], DXL_ERR_INSTRUCTION);
    CHECK_EQ(ask(DXL_BROADCAST_ID, 0x07, NULL, 0), 0);
    ask(1, DXL_INST_READ, prm, 3); /* READ needs 4 parameters */
    CHECK_EQ(errs[0] = B.out[8], DXL_ERR_DATA_LENGTH);
    ask(1, DXL_INST_WRITE, prm, 2); /* WRITE needs address and data */
    CHECK_EQ(B.out[8], DXL_ERR_DATA_LENGTH);
    ask(1, DXL_INST_READ, (const uint8_t *)"\xEC\x00\x08\x00", 4); /* 236..243: past the table */
    CHECK_EQ(B.out[8], DXL_ERR_ACCESS);
    CHECK_EQ(B.nout, 11u + 8u); /* with 8 zeros */
    CHECK_EQ(B.out[5] | (B.out[6] << 8), 4 + 8);
    CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_READ, prm, 4), 0);
    CHECK_EQ(ask(1, DXL_INST_SYNC_READ, prm, 5), 0); /* sync read needs the broadcast ID */
    /* A bad CRC gets no answer and does not act. */
    n = pkt_build(pk, 1, DXL_INST_WRITE, (const uint8_t *)"\x41\x00\x01", 3);
    pk[n - 1] ^= 0x40;
    bench_clear(&B);
    CHECK_EQ(bench_exchange(&B, pk, n, 3000), 0);
    CHECK_EQ(B.dev.ch[0].led, 0);
    /* CLEAR with the right key is accepted, with another key Data Range. */
    ask(1, DXL_INST_CLEAR, (const uint8_t *)"\x01\x44\x58\x4c\x22", 5);
    CHECK_EQ(B.out[8], 0);
    ask(1, DXL_INST_CLEAR, (const uint8_t *)"\x01\x44\x58\x4c\x23", 5);
    CHECK_EQ(B.out[8], DXL_ERR_DATA_RANGE);
    /* A new instruction while replies are still pending cancels them. */
    n = pkt_build(pk, DXL_BROADCAST_ID, DXL_INST_SYNC_READ, prm, 6);
    w8(1, 9, 200); /* 400 us RDT */
    bench_clear(&B);
    bench_send(&B, pk, n);
    bench_run(&B, 100);
    n = pkt_build(pk, 2, DXL_INST_PING, NULL, 0);
    bench_exchange(&B, pk, n, 3000);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(ids[0], 2);
    /* A Fast Sync Read / Fast Bulk Read longer than the table gets no answer and leaves nothing
     * pending (fuzz finding: the part never fitted the TX ring and the plan waited forever). */
    {
        static const uint8_t fs[6] = {0xFF, 0xFD, 0x00, 0xFE, 1, 2};
        static const uint8_t fb[10] = {1, 0, 0, 4, 0, 2, 0, 0, 0x00, 0x02};
        CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_FAST_SYNC_READ, fs, 6), 0);
        CHECK(!dxl_dev_busy(&B.dev));
        CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_FAST_BULK_READ, fb, 10), 0);
        CHECK(!dxl_dev_busy(&B.dev));
        CHECK_EQ(ask(1, DXL_INST_PING, NULL, 0), 14);
    }
}

void test_dev_id_and_baud_change(void)
{
    uint8_t ids[4], errs[4];
    bench_init(&B, 2);
    /* The status of an ID write comes from the new ID (as a Dynamixel's does). */
    w8(1, 7, 9);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK_EQ(ids[0], 9);
    CHECK(ask(9, DXL_INST_PING, NULL, 0) > 0);
    CHECK_EQ(ask(1, DXL_INST_PING, NULL, 0), 0);
    /* Baud: answered first, the HAL switches once idle. */
    B.dev.flags = 0;
    w8(9, 8, 4);
    CHECK_EQ(statuses(ids, errs, 4), 1);
    CHECK(B.dev.flags & DXL_DEV_BAUD_PENDING);
    CHECK_EQ(dxl_dev_baud(&B.dev), 4);
}

void test_dev_mid_packet_host_stop(void)
{
    uint8_t pk[32];
    size_t n = pkt_build(pk, 1, DXL_INST_PING, NULL, 0);
    bench_init(&B, 1);
    /* The host dies after 5 bytes, comes back 3 ms later with a whole packet: answered. */
    bench_send(&B, pk, 5);
    bench_run(&B, 3000);
    bench_clear(&B);
    CHECK_EQ(bench_exchange(&B, pk, n, 2000), 14);
}

void test_dev_random_bytes_never_wedge(void)
{
    /* Random byte storms (with headers, stuffing and IDs of ours mixed in) at full speed, then a
     * pause: the board must answer a ping every time (no lock-up, no stuck plan). */
    uint8_t noise[300], pk[32];
    size_t n = pkt_build(pk, 4, DXL_INST_PING, NULL, 0), k;
    int t, ok = 1;
    srand(11);
    bench_init(&B, 12);
    B.frames = 1;
    for (t = 0; t < 200; t++) {
        size_t m = (size_t)(rand() % 300);
        for (k = 0; k < m; k++) {
            int r = rand() % 8;
            noise[k] = (uint8_t)(r == 0 ? 0xFF : r == 1 ? 0xFD : r == 2 ? 0x00 : r == 3 ? (rand() % 13) : rand());
        }
        bench_send(&B, noise, m);
        bench_run(&B, 4000);
        /* Undo what the noise may have configured: a sane ID 4 at 1 Mbps answering pings. */
        B.dev.nv.ch[3].id = 4;
        bench_clear(&B);
        if (bench_exchange(&B, pk, n, 3000) == 0) {
            int id4 = dxl_dev_find(&B.dev, 4);
            if (id4 == 3)
                ok = 0;
        }
    }
    CHECK(ok);
}

/* Status data of the one status in B (destuffed) into data; returns its error number. */
static uint8_t one_status(uint8_t *data, size_t *ndata)
{
    uint8_t id = 0, err = 0xFF;
    CHECK(pkt_status(B.out, B.nout, &id, &err, data, ndata) == B.nout);
    return err;
}

void test_dev_indirect_address(void)
{
    /* The SDK's indirect_address example: Goal Position (116..119) and LED (65) written through
     * Indirect Data 1..5, Moving (122) and Present Position (132..135) read through 6..10. */
    static const uint8_t to[10] = {116, 117, 118, 119, 65, 122, 132, 133, 134, 135};
    uint8_t prm[16], data[300];
    size_t n = 0;
    int k;
    bench_init(&B, 2);
    B.frames = 1;
    for (k = 0; k < 10; k++) {
        uint8_t w[4] = {(uint8_t)(168 + 2 * k), 0, to[k], 0};
        ask(1, DXL_INST_WRITE, w, 4);
        CHECK_EQ(one_status(data, &n), DXL_ERR_NONE);
    }
    w8(1, 64, 1);
    /* goal 3000 and LED on in one write of 5 bytes at 224 */
    prm[0] = 224; prm[1] = 0; prm[2] = 0xB8; prm[3] = 0x0B; prm[4] = 0; prm[5] = 0; prm[6] = 1;
    ask(1, DXL_INST_WRITE, prm, 7);
    CHECK_EQ(one_status(data, &n), DXL_ERR_NONE);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 3000);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 65, NULL), 1);
    CHECK_EQ(dxl_table_get(&B.dev, 1, 65, NULL), 0); /* channel 2's indirect table is its own */
    bench_run(&B, 2000000);
    /* read 5 bytes at 229: Moving, then Present Position */
    ask(1, DXL_INST_READ, (const uint8_t *)"\xE5\x00\x05\x00", 4);
    CHECK_EQ(one_status(data, &n), DXL_ERR_NONE);
    CHECK_EQ(n, 5);
    CHECK_EQ(data[0], 0);
    CHECK_EQ(data[1] | (data[2] << 8), 3000);
    CHECK_EQ(data[1] | (data[2] << 8), dxl_table_get(&B.dev, 0, 132, NULL));
    /* A goal beyond Max Position Limit through the indirect bytes: Data Limit (as an XL430),
     * nothing changes. */
    prm[2] = 0xFF; prm[3] = 0x1F;
    ask(1, DXL_INST_WRITE, prm, 7);
    CHECK_EQ(one_status(data, &n), DXL_ERR_DATA_LIMIT);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 3000);
    /* Indirect Address rules: only 64..146 or its own data byte; EEPROM (ID) is refused. */
    ask(1, DXL_INST_WRITE, (const uint8_t *)"\xA8\x00\x07\x00", 4);
    CHECK_EQ(one_status(data, &n), DXL_ERR_DATA_RANGE);
    ask(1, DXL_INST_WRITE, (const uint8_t *)"\xA8\x00\xA0\x00", 4); /* 160: nothing */
    CHECK_EQ(one_status(data, &n), DXL_ERR_DATA_RANGE);
    ask(1, DXL_INST_WRITE, (const uint8_t *)"\xA8\x00\xE0\x00", 4); /* 224: its own */
    CHECK_EQ(one_status(data, &n), DXL_ERR_NONE);
    ask(1, DXL_INST_WRITE, (const uint8_t *)"\xE0\x00\x05", 3); /* Indirect Data 1 names nothing */
    CHECK_EQ(one_status(data, &n), DXL_ERR_ACCESS);
    ask(1, DXL_INST_WRITE, (const uint8_t *)"\xC8\x00\x40\x00", 4); /* Indirect Address 17 */
    CHECK_EQ(one_status(data, &n), DXL_ERR_ACCESS);
    /* REBOOT puts the defaults back (RAM area). */
    ask(1, DXL_INST_REBOOT, NULL, 0);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 170, NULL), 225);
    /* The whole table in one READ: longer than the TX ring holds at once, sent in parts. */
    ask(1, DXL_INST_READ, (const uint8_t *)"\x00\x00\xF0\x00", 4);
    CHECK_EQ(one_status(data, &n), DXL_ERR_NONE);
    CHECK_EQ(n, DXL_TABLE_END);
    CHECK_EQ(data[0] | (data[1] << 8), 21060);
    CHECK_EQ(data[168], 224);
    CHECK_EQ(data[239], 0);
}

/* Writes through Indirect Data take every path to the fields they name (WRITE, SYNC_WRITE's
 * general path, BULK_WRITE), each all or nothing across its runs: a later run's error leaves
 * the earlier runs unapplied. */
void test_dev_indirect_write_all_or_nothing(void)
{
    static const uint8_t to[5] = {116, 117, 118, 119, 65}; /* Goal Position, then LED */
    uint8_t prm[32], data[8];
    size_t n = 0;
    uint8_t id;
    int k;
    bench_init(&B, 2);
    for (id = 1; id <= 2; id++)
        for (k = 0; k < 5; k++) {
            uint8_t w[4] = {(uint8_t)(168 + 2 * k), 0, to[k], 0};
            ask(id, DXL_INST_WRITE, w, 4);
            CHECK_EQ(one_status(data, &n), DXL_ERR_NONE);
        }
    CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 2048);
    /* WRITE: goal 3000 is fine, LED 2 is not (0..1): nothing changes */
    prm[0] = 224; prm[1] = 0; prm[2] = 0xB8; prm[3] = 0x0B; prm[4] = 0; prm[5] = 0; prm[6] = 2;
    ask(1, DXL_INST_WRITE, prm, 7);
    CHECK_EQ(one_status(data, &n), DXL_ERR_DATA_RANGE);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 2048);
    CHECK_EQ(dxl_table_get(&B.dev, 0, 65, NULL), 0);
    /* SYNC_WRITE of 5 bytes at 224: ID 1 goal 1500 + LED 1, ID 2 goal 2500 + LED 1 */
    {
        uint8_t sw[] = {224, 0, 5, 0, 1, 0xDC, 0x05, 0, 0, 1, 2, 0xC4, 0x09, 0, 0, 1};
        CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_SYNC_WRITE, sw, sizeof(sw)), 0);
        CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 1500);
        CHECK_EQ(dxl_table_get(&B.dev, 0, 65, NULL), 1);
        CHECK_EQ(dxl_table_get(&B.dev, 1, 116, NULL), 2500);
        CHECK_EQ(dxl_table_get(&B.dev, 1, 65, NULL), 1);
        /* ID 1 goal 1000 + LED 0 applies; ID 2's goal 3500 with LED 5 does not */
        sw[5] = 0xE8; sw[6] = 0x03; sw[9] = 0;
        sw[11] = 0xAC; sw[12] = 0x0D; sw[15] = 5;
        CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_SYNC_WRITE, sw, sizeof(sw)), 0);
        CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 1000);
        CHECK_EQ(dxl_table_get(&B.dev, 0, 65, NULL), 0);
        CHECK_EQ(dxl_table_get(&B.dev, 1, 116, NULL), 2500);
        CHECK_EQ(dxl_table_get(&B.dev, 1, 65, NULL), 1);
    }
    /* BULK_WRITE: ID 1 goal 1800 + LED 1 (5 bytes at 224), ID 2 goal 2600 alone (4 bytes) */
    {
        uint8_t bw[] = {1, 224, 0, 5, 0, 0x08, 0x07, 0, 0, 1, 2, 224, 0, 4, 0, 0x28, 0x0A, 0, 0};
        CHECK_EQ(ask(DXL_BROADCAST_ID, DXL_INST_BULK_WRITE, bw, sizeof(bw)), 0);
        CHECK_EQ(dxl_table_get(&B.dev, 0, 116, NULL), 1800);
        CHECK_EQ(dxl_table_get(&B.dev, 0, 65, NULL), 1);
        CHECK_EQ(dxl_table_get(&B.dev, 1, 116, NULL), 2600);
        CHECK_EQ(dxl_table_get(&B.dev, 1, 65, NULL), 1);
    }
    /* Past the table's end: Access Error (the fuzz finding behind
     * fuzz/regressions/indirect-beyond-table-fbb5870, where the indirect entries were indexed
     * before the range was checked, needs clang's sanitizers to show: make fuzz-regressions) */
    CHECK_EQ(dxl_table_write(&B.dev, 0, 264, prm, 1), DXL_ERR_ACCESS);
    CHECK_EQ(dxl_table_check(&B.dev, 0, 239, prm, 2), DXL_ERR_ACCESS);
    /* A check alone (REG_WRITE) refuses the same bad run and stages nothing */
    prm[6] = 2;
    ask(1, DXL_INST_REG_WRITE, prm, 7);
    CHECK_EQ(one_status(data, &n), DXL_ERR_DATA_RANGE);
    CHECK_EQ(B.dev.ch[0].reg_len, 0);
}
