/* Interrupt-driven UART0 with ring buffers and an optional half-duplex direction pin. */
#ifndef UART_H
#define UART_H

#include <stdint.h>

#include "dxl_device.h"

#define UART_RX_SIZE 128u /* power of two: 1.28 ms of 1 Mbps traffic (a 12-channel Sync Write takes
                            * ~0.6 ms to act on, the receive interrupt included) */
#define UART_TX_SIZE 256u /* uint8_t indices wrap by themselves */

void uart_init(uint8_t baud_code);
/* Baud Rate (8) code -> UBRR with U2X: 0 9600, 1 57600, 2 115200, 3 1M, 4 2M. */
void uart_set_baud(uint8_t baud_code);
/* Microseconds per byte at a baud code (10 bits). */
uint16_t uart_byte_us(uint8_t baud_code);
int uart_rx_available(void);
/* The received bytes that lie contiguous in the ring (up to its end): *p and how many. */
uint8_t uart_rx_chunk(const uint8_t **p);
/* Drop the first n of them (after processing). */
void uart_rx_consume(uint8_t n);
/* The TX ring as the protocol core's sink: buffer (256 bytes), write position, free room. */
void uart_tx_sink(dxl_sink_t *s);
/* Hand the bytes written up to pos to the transmitter and start it (direction pin high,
 * receiver off, the first byte straight into UDR0). */
void uart_tx_commit(uint16_t pos);
/* Nonzero once the ring is empty and the last stop bit is out; *since = when. Call it at least
 * every 32 ms (the main loop does, every pass): it turns the interrupt's timer stamp into time. */
int uart_tx_idle(uint32_t *since);
/* Timer1 count (0.5 us ticks) when the latest byte arrived: see servo_timer_us_at(). */
uint16_t uart_rx_stamp(void);
/* Bytes lost because the RX ring was full (diagnostics). */
uint16_t uart_rx_overruns(void);

#endif
