/* libFuzzer harness: the whole core (parser, dispatcher, control table, servo model, replies)
 * behind a simulated 1 Mbps half-duplex wire, driven by an arbitrary byte stream.
 *
 * Input format (any input is valid):
 *   byte 0      flags: bits 0-3 channels - 1 (mod 12), bit 4 feed byte by byte (else in chunks
 *               as the AVR's ring hands them over), bit 5 fix up CRCs (a chunk that starts with
 *               a header gets the right CRC for its LEN, so the fuzzer goes past the CRC check)
 *   then chunks: one control byte c, then (c & 0x3F) bytes sent back to back at 1 Mbps.
 *               c >> 6 is the silence before the chunk: 0 none, 1 300 us, 2 3 ms (over the
 *               byte timeout), 3 60 ms (frames run). A chunk of length 0 is a HAL event
 *               instead: the next byte sets the input voltage (bit 7 clear, value 0..127 -> 0..
 *               12.7 V x 5) or the temperature (bit 7 set, low 7 bits deg C).
 *
 * Invariants checked (abort() = a finding):
 *   - dxl_dev_tx writes within the room it was given (the bytes still queued are untouched), and
 *     says how much it wrote;
 *   - the persisted image always passes its own validation (IDs unique and <= 252, ranges);
 *   - every pulse is 0 or inside [DXL_PULSE_MIN_US, DXL_PULSE_MAX_US], and inside what the
 *     channel's Min/Max Position Limit map to;
 *   - the reply plan stays inside its array;
 *   - every complete status packet on the wire has a good CRC (unless a Fast Sync/Bulk Read,
 *     whose packet is shared with foreign IDs, was answered, or an instruction arrived while a
 *     status was half-built: it cancels that status);
 *   - liveness: after the input, the bus quiets down within 200 ms and the first channel
 *     answers a PING from its (possibly new) ID with a good status packet.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dxl_crc.h"
#include "dxl_device.h"
#include "dxl_parser.h"
#include "dxl_proto.h"
#include "dxl_table.h"

/* A broken invariant: say which, then crash (libFuzzer keeps the input). */
#define FAIL(why)                                                                                  \
    do {                                                                                           \
        fprintf(stderr, "fuzz_dxl: %s (line %d)\n", why, __LINE__);                                \
        abort();                                                                                   \
    } while (0)

#define QSIZE 256u
#define BYTE_US 10u

typedef struct {
    dxl_dev_t dev;
    uint32_t now;
    uint8_t q[QSIZE];
    uint8_t snap[QSIZE];
    uint16_t qh, qt;
    uint32_t busy_until;
    int sending;
    uint32_t idle_since;
    uint32_t next_frame;
    /* a listener on the wire */
    dxl_parser_t mon;
    uint8_t mon_buf[512];
    int fast_seen;
    int cut;     /* an instruction came in while a status was half-built: it may be cut off */
    int replies; /* status packets the listener saw */
    uint8_t last_id;
    uint8_t last_inst;
} world_t;

static uint16_t qroom(const world_t *w)
{
    return (uint16_t)(QSIZE - 1u - ((w->qt + QSIZE - w->qh) % QSIZE));
}

static void check_state(const world_t *w, int full)
{
    const dxl_dev_t *d = &w->dev;
    uint8_t k;
    if (full && !dxl_table_nv_ok(d))
        FAIL("image fails validation");
    if (d->plan.n > DXL_MAX_CHANNELS || d->plan.i > d->plan.n)
        FAIL("plan out of bounds");
    for (k = 0; k < d->nch; k++) {
        uint16_t p = dxl_dev_pulse_q3(d, k);
        if (p != 0 && (p < DXL_PULSE_MIN_US * 8u || p > DXL_PULSE_MAX_US * 8u))
            FAIL("pulse out of range");
        if (p != 0) {
            /* inside what Min/Max Position Limit map to (half a tick and an 1/8 us of slack), or
             * at an end of 500..2500 us where the limits lie beyond what those reach */
            const dxl_chan_nv_t *nv = &d->nv.ch[k];
            int32_t h = (nv->homing_offset >= -1024 && nv->homing_offset <= 1024) ? nv->homing_offset : 0;
            double a = (nv->drive_mode & 1) ? nv->pulse_at_4095 : nv->pulse_at_0;
            double b = (nv->drive_mode & 1) ? nv->pulse_at_0 : nv->pulse_at_4095;
            double ua = a + (b - a) * ((double)nv->min_position - h) / 4095.0;
            double ub = a + (b - a) * ((double)nv->max_position - h) / 4095.0;
            double slack = (b > a ? b - a : a - b) / 8190.0 + 0.25, us = p / 8.0;
            double l = ua < ub ? ua : ub, u = ua < ub ? ub : ua;
            int reach = l <= DXL_PULSE_MAX_US && u >= DXL_PULSE_MIN_US;
            if (reach && (us < l - slack || us > u + slack))
                FAIL("pulse outside the position limits");
        }
    }
}

static void on_wire(world_t *w, uint8_t b)
{
    dxl_parse_result_t r = dxl_parser_feed(&w->mon, b, w->now, 0xFFFFFFFFu);
    if (r == DXL_PARSE_PACKET) {
        w->replies++;
        w->last_id = w->mon.id;
        w->last_inst = w->mon.inst;
    } else if (r == DXL_PARSE_BAD_CRC && !w->fast_seen && !w->cut)
        FAIL("status packet with a bad CRC on the wire");
}

/* One byte time on the wire. */
static void step(world_t *w, uint32_t us)
{
    dxl_sink_t s;
    uint16_t before, room, n, used, k;
    w->now += us;
    if (w->sending && (int32_t)(w->now - w->busy_until) >= 0) {
        w->sending = 0;
        w->idle_since = w->busy_until;
    }
    if (!w->sending && w->qh != w->qt) {
        on_wire(w, w->q[w->qh]);
        w->qh = (uint16_t)((w->qh + 1u) % QSIZE);
        w->sending = 1;
        w->busy_until = w->now + BYTE_US;
    }
    while ((int32_t)(w->now - w->next_frame) >= 0) {
        dxl_dev_frame(&w->dev, w->now);
        w->next_frame += DXL_FRAME_US;
    }
    if (w->dev.plan.kind == DXL_PLAN_FAST)
        w->fast_seen = 1;
    room = qroom(w);
    before = w->qt;
    /* the bytes queued and not yet sent must survive the call */
    used = (uint16_t)((w->qt + QSIZE - w->qh) % QSIZE);
    for (k = 0; k < used; k++)
        w->snap[k] = w->q[(w->qh + k) % QSIZE];
    s.buf = w->q;
    s.pos = (uint8_t)w->qt;
    s.room = room;
    n = dxl_dev_tx(&w->dev, w->now, !w->sending && w->qh == w->qt, w->idle_since, &s);
    if (n > room || (uint8_t)(s.pos - before) != n || s.room != room - n)
        FAIL("tx wrote outside its room");
    for (k = 0; k < used; k++)
        if (w->snap[k] != w->q[(w->qh + k) % QSIZE])
            FAIL("tx overwrote bytes still queued");
    w->qt = s.pos;
    if (n)
        check_state(w, 0);
}

/* Let time pass: byte by byte while anything is happening, in jumps while all is quiet. */
static void pass(world_t *w, uint32_t us)
{
    uint32_t end = w->now + us;
    while ((int32_t)(end - w->now) > 0) {
        uint32_t dt = BYTE_US;
        if (!w->sending && w->qh == w->qt && !dxl_dev_busy(&w->dev)) {
            uint32_t to_frame = w->next_frame - w->now, to_end = end - w->now;
            dt = to_frame < to_end ? to_frame : to_end;
            if (dt == 0)
                dt = 1;
        } else if (end - w->now < dt)
            dt = end - w->now;
        step(w, dt);
    }
}

/* A new instruction cancels the replies still due, a status whose header is out included (the
 * host talks over it: on a half-duplex bus that is a collision anyway). */
static void note_cut(world_t *w)
{
    if (w->dev.plan.kind != DXL_PLAN_NONE && w->dev.plan.phase)
        w->cut = 1;
}

static void send(world_t *w, const uint8_t *p, uint16_t n, int bytewise)
{
    uint16_t k;
    if (bytewise) {
        for (k = 0; k < n; k++) {
            step(w, BYTE_US);
            note_cut(w);
            dxl_dev_rx(&w->dev, p[k], w->now);
        }
    } else if (n) {
        /* the bytes pile up in the ring while the main loop is busy, then go in together */
        for (k = 0; k < n; k++)
            step(w, BYTE_US);
        note_cut(w);
        dxl_dev_rx_buf(&w->dev, p, n, w->now);
    }
    if (n)
        check_state(w, 1);
}

static void fix_crc(uint8_t *p, uint16_t n)
{
    uint16_t len, crc;
    if (n < 10 || p[0] != 0xFF || p[1] != 0xFF || p[2] != 0xFD)
        return;
    len = (uint16_t)(p[5] | (p[6] << 8));
    if (len < 3 || 7u + len > n)
        return;
    crc = dxl_crc(0, p, (uint16_t)(5u + len));
    p[5u + len] = (uint8_t)(crc & 0xFF);
    p[6u + len] = (uint8_t)(crc >> 8);
}

static world_t g_world; /* large: keep it off the stack */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const uint32_t gaps[4] = {0u, 300u, 3000u, 60000u};
    world_t *w = &g_world;
    size_t i = 1;
    uint8_t flags, nch, chunk[64], ping[10];
    int bytewise, fixcrc, before;
    uint32_t waited;
    if (size < 1)
        return 0;
    flags = data[0];
    nch = (uint8_t)(1u + (flags & 0x0Fu) % DXL_MAX_CHANNELS);
    bytewise = (flags >> 4) & 1;
    fixcrc = (flags >> 5) & 1;

    memset(w, 0, sizeof(*w));
    w->now = 1000u;
    w->next_frame = w->now + DXL_FRAME_US;
    dxl_dev_init(&w->dev, nch, NULL, w->now);
    dxl_parser_init(&w->mon, w->mon_buf, sizeof(w->mon_buf));
    check_state(w, 1);

    while (i < size) {
        uint8_t c = data[i++];
        uint16_t n = (uint16_t)(c & 0x3Fu);
        pass(w, gaps[c >> 6]);
        if (n == 0) {
            if (i < size) {
                uint8_t e = data[i++];
                if (e & 0x80u)
                    dxl_dev_set_temperature(&w->dev, (uint8_t)(e & 0x7Fu));
                else
                    dxl_dev_set_input_voltage(&w->dev, (uint16_t)(e * 5u));
                check_state(w, 1);
            }
            continue;
        }
        if (n > size - i)
            n = (uint16_t)(size - i);
        memcpy(chunk, data + i, n);
        i += n;
        if (fixcrc)
            fix_crc(chunk, n);
        send(w, chunk, n, bytewise);
    }

    /* Liveness: the bus quiets down, then channel 0 answers a PING. */
    for (waited = 0; waited < 200000u && (w->sending || w->qh != w->qt || dxl_dev_busy(&w->dev)); waited += BYTE_US)
        step(w, BYTE_US);
    if (w->sending || w->qh != w->qt || dxl_dev_busy(&w->dev))
        FAIL("bus never quiets down");
    pass(w, 5000u); /* over any byte timeout: a half-sent packet is forgotten */
    dxl_parser_reset(&w->mon);
    w->fast_seen = 0;
    w->cut = 0;
    before = w->replies;
    ping[0] = 0xFF;
    ping[1] = 0xFF;
    ping[2] = 0xFD;
    ping[3] = 0x00;
    ping[4] = w->dev.nv.ch[0].id;
    ping[5] = 3;
    ping[6] = 0;
    ping[7] = DXL_INST_PING;
    {
        uint16_t crc = dxl_crc(0, ping, 8);
        ping[8] = (uint8_t)(crc & 0xFF);
        ping[9] = (uint8_t)(crc >> 8);
    }
    send(w, ping, 10, 1);
    pass(w, 2000u); /* Return Delay Time is at most 508 us */
    if (w->replies != before + 1 || w->last_id != w->dev.nv.ch[0].id || w->last_inst != DXL_INST_STATUS)
        FAIL("no answer to PING after the input");
    return 0;
}
