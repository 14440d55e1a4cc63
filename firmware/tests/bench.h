/* A simulated wire around one dxl_dev_t: bytes go in at the baud rate, the device's TX queue
 * drains at the same rate, and every byte sent is recorded with the time it started. Times are
 * in microseconds; the clock only moves when the bench moves it. */
#ifndef BENCH_H
#define BENCH_H

#include <stddef.h>
#include <stdint.h>

#include "dxl_device.h"

#define BENCH_QUEUE 256u /* like the AVR HAL's TX ring */
#define BENCH_OUT 8192u

typedef struct {
    dxl_dev_t dev;
    uint32_t now;
    uint32_t byte_us;      /* 10 at 1 Mbps (start + 8 data + stop) */
    uint8_t q[BENCH_QUEUE];
    uint16_t qh, qt;       /* ring: qh next to send, qt next free */
    uint32_t busy_until;   /* the byte on the wire ends then */
    int sending;
    uint32_t idle_since;
    uint8_t out[BENCH_OUT];
    uint32_t out_t[BENCH_OUT];
    size_t nout;
    uint32_t next_frame;
    int frames;            /* run dxl_dev_frame every 20 ms */
    uint32_t last_in;      /* time the last byte sent to the device ended */
} bench_t;

void bench_init(bench_t *b, uint8_t nch);      /* channels past their power-up first move */
void bench_init_cold(bench_t *b, uint8_t nch); /* as at power-up: no pulses until a goal with torque */
/* Advance the clock by us, moving TX bytes and running the device. */
void bench_run(bench_t *b, uint32_t us);
/* Send bytes to the device at the baud rate (each byte arrives when its stop bit ends). */
void bench_send(bench_t *b, const uint8_t *p, size_t n);
/* Send, then run until the bus has been quiet for quiet_us; returns bytes answered. */
size_t bench_exchange(bench_t *b, const uint8_t *p, size_t n, uint32_t quiet_us);
/* Drop recorded output. */
void bench_clear(bench_t *b);

/* Build an instruction packet (stuffed, with CRC) into out; returns its length. */
size_t pkt_build(uint8_t *out, uint8_t id, uint8_t inst, const uint8_t *params, size_t n);
/* Parse one status packet at p (n bytes available, destuffing); returns its length or 0. */
size_t pkt_status(const uint8_t *p, size_t n, uint8_t *id, uint8_t *err, uint8_t *data, size_t *ndata);

#endif
