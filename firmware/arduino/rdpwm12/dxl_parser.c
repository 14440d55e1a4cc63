/* Protocol 2.0 reception (e-Manual Protocol 2.0, "Processing Order of Reception"): find the
 * header FF FF FD 00, read ID and LEN, then LEN bytes (instruction, parameters and CRC) counted
 * after stuffing. The CRC covers the raw (stuffed) bytes from the header on; the parameters are
 * destuffed on the fly (FF FF FD FD -> FF FF FD). Stuffing also guarantees that no valid packet
 * body contains a header, so hunting for a header inside a dropped packet cannot lock on to a
 * false one.
 */
#include "dxl_parser.h"

#include "dxl_crc.h"

enum {
    S_H1 = 0, /* want FF */
    S_H2,     /* have FF, want FF */
    S_H3,     /* have FF FF, want FD */
    S_RSRV,   /* have FF FF FD, want 00 */
    S_ID,
    S_LEN_L,
    S_LEN_H,
    S_INST,
    S_PARAM, /* = DXL_PARSER_PARAMS */
    S_CRC_L,
    S_CRC_H
};

DXL_STATIC_ASSERT(S_PARAM == DXL_PARSER_PARAMS, params_state_exported);

/* CRC of FF FF FD 00, where every packet's CRC starts. */
#define CRC_OF_HEADER 0x0E28u

void dxl_parser_init(dxl_parser_t *p, uint8_t *buf, uint16_t cap)
{
    p->buf = buf;
    p->cap = cap;
    /* Longest LEN accepted: every parameter could need a stuffing byte per 3, plus INST and CRC. */
    p->max_len = (uint16_t)(cap + cap / 3u + 4u);
    p->last_us = 0;
    dxl_parser_reset(p);
}

void dxl_parser_reset(dxl_parser_t *p)
{
    p->state = S_H1;
    p->nparam = 0;
    p->left = 0;
    p->crc = 0;
    p->run = 0;
}

int dxl_parser_busy(const dxl_parser_t *p)
{
    return p->state != S_H1;
}

/* Header hunting: where a byte leaves us when it does not continue the header. */
static uint8_t restart(uint8_t b)
{
    return b == 0xFF ? S_H2 : S_H1;
}

/* One byte of a header, ID, LEN, INST or CRC (parameters have their own loop). */
static dxl_parse_result_t step(dxl_parser_t *p, uint8_t b)
{
    uint8_t s = p->state;
    if (s >= S_ID && s <= S_INST)
        p->crc = dxl_crc_byte(p->crc, b);
    switch (s) {
    case S_H1: p->state = restart(b); break;
    case S_H2: p->state = b == 0xFF ? S_H3 : S_H1; break;
    case S_H3:
        /* FF FF FF...: still two FFs in hand. */
        p->state = b == 0xFD ? S_RSRV : (b == 0xFF ? S_H3 : S_H1);
        break;
    case S_RSRV:
        p->crc = CRC_OF_HEADER;
        p->state = b == 0x00 ? S_ID : restart(b);
        break;
    case S_ID:
        /* 0xFD and 0xFF are never IDs (e-Manual, Packet ID). */
        p->id = b;
        p->state = (b == 0xFD || b == 0xFF) ? restart(b) : S_LEN_L;
        break;
    case S_LEN_L:
        p->len_lo = b;
        p->state = S_LEN_H;
        break;
    case S_LEN_H: {
        uint16_t len = (uint16_t)(p->len_lo | ((uint16_t)b << 8));
        if (len < 3u || len > p->max_len) {
            dxl_parser_reset(p);
            return DXL_PARSE_DROPPED;
        }
        p->left = (uint16_t)(len - 2u); /* INST + stuffed params */
        p->state = S_INST;
        break;
    }
    case S_INST:
        p->inst = b;
        /* Stuffing scope starts at INST: an instruction byte FF begins a possible FF FF FD. */
        p->run = b == 0xFF ? 1u : 0u;
        p->left--;
        p->nparam = 0;
        p->state = p->left ? S_PARAM : S_CRC_L;
        break;
    case S_CRC_L:
        p->rx_crc = b;
        p->state = S_CRC_H;
        break;
    default: /* S_CRC_H */
        p->state = S_H1;
        return (uint16_t)(p->rx_crc | ((uint16_t)b << 8)) == p->crc ? DXL_PARSE_PACKET : DXL_PARSE_BAD_CRC;
    }
    return DXL_PARSE_MORE;
}

dxl_parse_result_t dxl_parser_byte(dxl_parser_t *p, uint8_t b)
{
    uint8_t run;
    if (p->state != S_PARAM)
        return step(p, b);
    /* A parameter: destuffed into the caller's buffer. */
    p->crc = dxl_crc_step(p->crc, b);
    if (--p->left == 0)
        p->state = S_CRC_L;
    run = p->run;
    if (run == 3u && b == 0xFD) {
        p->run = 0; /* the stuffing byte after FF FF FD: drop it */
        return DXL_PARSE_MORE;
    }
    if (p->nparam >= p->cap) {
        dxl_parser_reset(p);
        return DXL_PARSE_DROPPED;
    }
    p->buf[p->nparam++] = b;
    p->run = b == 0xFF ? ((run == 1u || run == 2u) ? 2u : 1u) : ((b == 0xFD && run == 2u) ? 3u : 0u);
    return DXL_PARSE_MORE;
}

uint16_t dxl_parser_params(dxl_parser_t *p, const uint8_t *b, uint16_t n)
{
    /* The hot path: the state in registers, nothing per byte but CRC, destuffing and a store. */
    uint16_t crc, left, np, cap, k = 0;
    uint8_t run, *buf;
    if (p->state != S_PARAM)
        return 0;
    crc = p->crc;
    left = p->left;
    np = p->nparam;
    cap = p->cap;
    run = p->run;
    buf = p->buf;
    while (k < n && left) {
        uint8_t c = b[k++];
        crc = dxl_crc_step(crc, c);
        left--;
        if (run == 3u && c == 0xFD) {
            run = 0; /* the stuffing byte after FF FF FD: drop it */
            continue;
        }
        if (np >= cap)
            break;
        buf[np++] = c;
        if (c == 0xFF)
            run = (run == 1u || run == 2u) ? 2u : 1u;
        else if (c == 0xFD && run == 2u)
            run = 3u;
        else
            run = 0;
    }
    if (np >= cap && left) {
        dxl_parser_reset(p); /* longer than the buffer: drop it */
        return k;
    }
    p->crc = crc;
    p->left = left;
    p->nparam = np;
    p->run = run;
    if (!left)
        p->state = S_CRC_L;
    return k;
}

void dxl_parser_tick(dxl_parser_t *p, uint32_t now_us, uint32_t timeout_us)
{
    if (p->state != S_H1 && (uint32_t)(now_us - p->last_us) > timeout_us)
        dxl_parser_reset(p);
    p->last_us = now_us;
}

dxl_parse_result_t dxl_parser_feed(dxl_parser_t *p, uint8_t b, uint32_t now_us, uint32_t timeout_us)
{
    dxl_parser_tick(p, now_us, timeout_us);
    return dxl_parser_byte(p, b);
}

uint16_t dxl_parser_feed_buf(dxl_parser_t *p, const uint8_t *b, uint16_t n, uint32_t now_us, uint32_t timeout_us,
                             dxl_parse_result_t *result)
{
    uint16_t k = 0;
    dxl_parser_tick(p, now_us, timeout_us);
    *result = DXL_PARSE_MORE;
    while (k < n) {
        *result = dxl_parser_byte(p, b[k++]);
        if (*result != DXL_PARSE_MORE)
            break;
    }
    return k;
}
