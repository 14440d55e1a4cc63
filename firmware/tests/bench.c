#include "bench.h"

#include <string.h>

#include "dxl_crc.h"

static uint16_t room(const bench_t *b)
{
    uint16_t used = (uint16_t)((b->qt + BENCH_QUEUE - b->qh) % BENCH_QUEUE);
    return (uint16_t)(BENCH_QUEUE - 1u - used);
}

void bench_init_cold(bench_t *b, uint8_t nch)
{
    memset(b, 0, sizeof(*b));
    b->byte_us = 10;
    b->now = 1000;
    dxl_dev_init(&b->dev, nch, NULL, b->now);
    b->next_frame = b->now + DXL_FRAME_US;
}

void bench_init(bench_t *b, uint8_t nch)
{
    bench_init_cold(b, nch);
    /* The protocol tests (and the vectors recorded on ROBOTIS servos) are about the bus: the
     * channels start as after the board's first move. bench_init_cold keeps the power-up. */
    for (nch = 0; nch < b->dev.nch; nch++)
        b->dev.ch[nch].start = DXL_START_DONE;
}

void bench_clear(bench_t *b)
{
    b->nout = 0;
}

/* One microsecond of the world. */
static void tick(bench_t *b)
{
    b->now++;
    if (b->sending && (int32_t)(b->now - b->busy_until) >= 0) {
        b->sending = 0;
        b->idle_since = b->busy_until;
    }
    if (!b->sending && b->qh != b->qt) {
        if (b->nout < BENCH_OUT) {
            b->out[b->nout] = b->q[b->qh];
            b->out_t[b->nout] = b->now;
            b->nout++;
        }
        b->qh = (uint16_t)((b->qh + 1u) % BENCH_QUEUE);
        b->sending = 1;
        b->busy_until = b->now + b->byte_us;
    }
    if (b->frames && (int32_t)(b->now - b->next_frame) >= 0) {
        dxl_dev_frame(&b->dev, b->now);
        b->next_frame += DXL_FRAME_US;
    }
    {
        dxl_sink_t s;
        s.buf = b->q;
        s.pos = (uint8_t)b->qt;
        s.room = room(b);
        if (dxl_dev_tx(&b->dev, b->now, !b->sending && b->qh == b->qt, b->idle_since, &s))
            b->qt = s.pos;
    }
}

void bench_run(bench_t *b, uint32_t us)
{
    while (us--)
        tick(b);
}

void bench_send(bench_t *b, const uint8_t *p, size_t n)
{
    size_t k;
    for (k = 0; k < n; k++) {
        bench_run(b, b->byte_us);
        dxl_dev_rx(&b->dev, p[k], b->now);
        b->last_in = b->now;
    }
}

size_t bench_exchange(bench_t *b, const uint8_t *p, size_t n, uint32_t quiet_us)
{
    size_t before = b->nout;
    uint32_t quiet = 0;
    bench_send(b, p, n);
    while (quiet < quiet_us) {
        size_t had = b->nout;
        tick(b);
        quiet = (b->nout != had || b->sending || dxl_dev_busy(&b->dev)) ? 0 : quiet + 1;
    }
    return b->nout - before;
}

size_t pkt_build(uint8_t *out, uint8_t id, uint8_t inst, const uint8_t *params, size_t n)
{
    size_t k, o = 0, body;
    int run = 0;
    uint16_t crc, len;
    out[o++] = 0xFF;
    out[o++] = 0xFF;
    out[o++] = 0xFD;
    out[o++] = 0x00;
    out[o++] = id;
    o += 2; /* LEN */
    body = o;
    out[o++] = inst;
    for (k = 0; k < n; k++) {
        uint8_t c = params[k];
        out[o++] = c;
        if (c == 0xFF)
            run = (run == 1 || run == 2) ? 2 : 1;
        else if (c == 0xFD && run == 2) {
            out[o++] = 0xFD;
            run = 0;
        } else
            run = 0;
    }
    len = (uint16_t)(o - body + 2u);
    out[5] = (uint8_t)(len & 0xFF);
    out[6] = (uint8_t)(len >> 8);
    crc = dxl_crc(0, out, (uint16_t)o);
    out[o++] = (uint8_t)(crc & 0xFF);
    out[o++] = (uint8_t)(crc >> 8);
    return o;
}

size_t pkt_status(const uint8_t *p, size_t n, uint8_t *id, uint8_t *err, uint8_t *data, size_t *ndata)
{
    size_t len, k, total, nd = 0;
    int run = 0;
    uint16_t crc;
    if (n < 11 || p[0] != 0xFF || p[1] != 0xFF || p[2] != 0xFD || p[3] != 0 || p[7] != 0x55)
        return 0;
    len = (size_t)(p[5] | (p[6] << 8));
    total = 7 + len;
    if (total > n)
        return 0;
    crc = dxl_crc(0, p, (uint16_t)(total - 2));
    if (crc != (uint16_t)(p[total - 2] | (p[total - 1] << 8)))
        return 0;
    *id = p[4];
    *err = p[8];
    for (k = 7; k < total - 2; k++) { /* stuffing scope: INST to the last parameter */
        if (run == 3 && p[k] == 0xFD) {
            run = 0;
            continue;
        }
        if (k >= 9) {
            if (data)
                data[nd] = p[k];
            nd++;
        }
        if (p[k] == 0xFF)
            run = (run == 1 || run == 2) ? 2 : 1;
        else if (p[k] == 0xFD && run == 2)
            run = 3;
        else
            run = 0;
    }
    if (ndata)
        *ndata = nd;
    return total;
}
