/* Byte-at-a-time Protocol 2.0 packet parser with byte destuffing and a byte timeout.
 *
 * The caller owns the parameter buffer. dxl_parser_feed() returns DXL_PARSE_PACKET when a packet
 * with a good CRC is complete; its ID, instruction and destuffed parameters stay valid until the
 * next call. Anything else (noise, a bad CRC, a packet longer than the buffer, a host that stopped
 * mid-packet) just puts the parser back to hunting for a header: no input can wedge it.
 */
#ifndef DXL_PARSER_H
#define DXL_PARSER_H

#include <stdint.h>

#include "dxl_config.h"

typedef enum {
    DXL_PARSE_MORE = 0,    /* byte consumed, no packet yet */
    DXL_PARSE_PACKET = 1,  /* a complete packet with a good CRC */
    DXL_PARSE_BAD_CRC = 2, /* a complete packet whose CRC did not match (dropped) */
    DXL_PARSE_DROPPED = 3  /* a packet was abandoned: too long for the buffer, or bad length */
} dxl_parse_result_t;

/* The parser's state while it reads parameters (see dxl_parser_params). */
#define DXL_PARSER_PARAMS 8u

typedef struct {
    uint8_t *buf;       /* destuffed parameters (caller-owned) */
    uint16_t cap;       /* its size */
    uint16_t max_len;   /* longest LEN that can fit */
    uint16_t nparam;    /* parameters received so far */
    uint16_t left;      /* stuffed body bytes (INST + params) still to come */
    uint16_t crc;       /* running CRC of the raw bytes */
    uint16_t rx_crc;    /* CRC field as received */
    uint32_t last_us;   /* time of the last byte */
    uint8_t state;      /* see dxl_parser.c */
    uint8_t run;        /* how much of FF FF FD the last body bytes match (for destuffing) */
    uint8_t id;         /* packet ID */
    uint8_t inst;       /* instruction (0x55 for a status packet) */
    uint8_t len_lo;     /* LEN low byte until LEN high arrives */
} dxl_parser_t;

void dxl_parser_init(dxl_parser_t *p, uint8_t *buf, uint16_t cap);
/* Drop any partial packet. */
void dxl_parser_reset(dxl_parser_t *p);
/* Feed one byte received at now_us. A gap of more than timeout_us since the previous byte of a
 * packet in progress drops that packet first. */
dxl_parse_result_t dxl_parser_feed(dxl_parser_t *p, uint8_t b, uint32_t now_us, uint32_t timeout_us);
/* Bytes that arrive together (one read of the HAL's ring, all at now_us): the same as feeding
 * them one by one, the byte timeout checked once. Stops after a packet ends (or is dropped):
 * returns the bytes consumed and *result. */
uint16_t dxl_parser_feed_buf(dxl_parser_t *p, const uint8_t *b, uint16_t n, uint32_t now_us, uint32_t timeout_us,
                             dxl_parse_result_t *result);
/* The two halves of dxl_parser_feed, for callers that check the time once for many bytes: drop a
 * packet whose bytes stopped for more than timeout_us before now_us (and note now_us)... */
void dxl_parser_tick(dxl_parser_t *p, uint32_t now_us, uint32_t timeout_us);
/* ...and one byte, with no time involved. */
dxl_parse_result_t dxl_parser_byte(dxl_parser_t *p, uint8_t b);
/* Parameter bytes in a row (the bulk of a packet): consumes as many of b[0..n) as the packet's
 * parameters take and returns how many (0 if the parser is not at the parameters). */
uint16_t dxl_parser_params(dxl_parser_t *p, const uint8_t *b, uint16_t n);
/* Nonzero while a packet is in progress (a header has been seen). */
int dxl_parser_busy(const dxl_parser_t *p);

#endif
