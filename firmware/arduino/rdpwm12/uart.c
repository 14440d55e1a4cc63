/* UART0 of the ATmega328P (datasheet section 20): U2X double speed so 1 and 2 Mbps are exact at
 * 16 MHz (UBRR 1 and 0). RX: one interrupt per byte into a ring. TX: a turn's first byte goes
 * to UDR0 at commit, then the data-register-empty interrupt feeds the rest from a ring;
 * transmit-complete ends the turn (direction pin low, receiver back on) and stamps the time,
 * which the protocol core uses for Return Delay Time.
 */
#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>

#include "board.h"
#include "servo_timer.h"

static volatile uint8_t rx_buf[UART_RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
static volatile uint16_t rx_over;
static volatile uint16_t rx_stamp; /* TCNT1 when the latest byte came in */
static volatile uint8_t tx_buf[UART_TX_SIZE];
static volatile uint8_t tx_head, tx_tail; /* 8-bit indices: atomic, and wrap at 256 */
static volatile uint8_t tx_busy;
static volatile uint32_t tx_idle_since;
static volatile uint16_t tx_done_tcnt; /* Timer1 count at the end of the last turn... */
static volatile uint8_t tx_done;       /* ...not yet turned into tx_idle_since */

/* UBRR values with U2X=1: UBRR = F_CPU / (8 * baud) - 1 (datasheet Table 20-1). */
static const uint8_t ubrr_u2x[5] PROGMEM = {207, 34, 16, 1, 0};
static const uint16_t byte_us[5] PROGMEM = {1042, 174, 87, 10, 5};

uint16_t uart_byte_us(uint8_t code)
{
    return code < 5 ? pgm_read_word(&byte_us[code]) : 10;
}

void uart_set_baud(uint8_t code)
{
    uint16_t u = pgm_read_byte(&ubrr_u2x[code < 5 ? code : 3]);
    UBRR0H = (uint8_t)(u >> 8);
    UBRR0L = (uint8_t)u;
}

void uart_init(uint8_t code)
{
    BOARD_DIR_DDR |= (uint8_t)(1u << BOARD_DIR_BIT);
    BOARD_DIR_PORT &= (uint8_t)~(1u << BOARD_DIR_BIT);
    UCSR0A = (uint8_t)(1u << U2X0);
    uart_set_baud(code);
    UCSR0C = (uint8_t)((1u << UCSZ01) | (1u << UCSZ00)); /* 8N1 */
    UCSR0B = (uint8_t)((1u << RXEN0) | (1u << TXEN0) | (1u << RXCIE0) | (1u << TXCIE0));
    tx_idle_since = 0;
}

ISR(USART_RX_vect)
{
    uint8_t st = UCSR0A; /* status first, then the byte (datasheet 20.7.3) */
    uint8_t b = UDR0;
    uint8_t h = rx_head, n = (uint8_t)((h + 1u) & (UART_RX_SIZE - 1u));
    (void)st;
    if (n == rx_tail) {
        rx_over++;
        return;
    }
    rx_buf[h] = b;
    rx_head = n;
    rx_stamp = TCNT1;
}

uint16_t uart_rx_stamp(void)
{
    uint16_t t;
    uint8_t s = SREG;
    cli();
    t = rx_stamp;
    SREG = s;
    return t;
}

int uart_rx_available(void)
{
    return rx_head != rx_tail;
}

uint8_t uart_rx_chunk(const uint8_t **p)
{
    uint8_t t = rx_tail, h = rx_head; /* one 8-bit read each: atomic */
    /* Bytes before head are written and stay put until consumed (the ISR only writes at head);
     * the barrier keeps the compiler from reading them before head. */
    __asm__ __volatile__("" ::: "memory");
    *p = (const uint8_t *)&rx_buf[t];
    return (uint8_t)(h >= t ? (uint8_t)(h - t) : (uint8_t)(UART_RX_SIZE - t));
}

void uart_rx_consume(uint8_t n)
{
    rx_tail = (uint8_t)((rx_tail + n) & (UART_RX_SIZE - 1u));
}

uint16_t uart_rx_overruns(void)
{
    uint16_t v;
    uint8_t s = SREG;
    cli();
    v = rx_over;
    SREG = s;
    return v;
}

void uart_tx_sink(dxl_sink_t *s)
{
    uint8_t t = tx_tail;
    s->buf = (uint8_t *)tx_buf; /* written only here, read by the ISR after commit */
    s->pos = t;
    s->room = (uint16_t)(UART_TX_SIZE - 1u - (uint8_t)(t - tx_head));
}

void uart_tx_commit(uint16_t pos)
{
    uint8_t s = SREG;
    cli();
    tx_tail = (uint8_t)pos;
    if (!tx_busy && tx_head != tx_tail) {
        uint8_t h = tx_head;
        tx_busy = 1;
        BOARD_DIR_PORT |= (uint8_t)(1u << BOARD_DIR_BIT);
#if BOARD_RX_OFF_DURING_TX
        UCSR0B &= (uint8_t)~(1u << RXEN0);
#endif
        /* The transmitter is idle (its data register empty): the turn's first byte goes straight
         * in, not one interrupt later; the interrupt feeds the rest. */
        UDR0 = tx_buf[h];
        tx_head = (uint8_t)(h + 1u);
    }
    if (tx_busy)
        UCSR0B |= (uint8_t)(1u << UDRIE0);
    SREG = s;
}

ISR(USART_UDRE_vect)
{
    uint8_t h = tx_head;
    if (h == tx_tail) {
        UCSR0B &= (uint8_t)~(1u << UDRIE0);
        return;
    }
    UDR0 = tx_buf[h];
    tx_head = (uint8_t)(h + 1u);
}

ISR(USART_TX_vect)
{
    /* Fires when the shift register empties with nothing more in UDR: the turn ends only if the
     * ring is empty too (a late UDRE refill can let it fire mid-packet). Executing this vector
     * clears the flag (datasheet 20.11.2), so no stale one can end a later turn early. */
    if (tx_head != tx_tail)
        return;
    BOARD_DIR_PORT &= (uint8_t)~(1u << BOARD_DIR_BIT);
#if BOARD_RX_OFF_DURING_TX
    UCSR0B |= (uint8_t)(1u << RXEN0);
#endif
    tx_busy = 0;
    /* just the timer count: the 32-bit time is worked out in the main loop (uart_tx_idle, every
     * pass), so this interrupt stays short and does not delay the servo pulses' */
    tx_done_tcnt = TCNT1;
    tx_done = 1;
}

int uart_tx_idle(uint32_t *since)
{
    int idle, done;
    uint16_t tcnt;
    uint8_t s = SREG;
    cli(); /* short: the pulses' interrupts wait meanwhile */
    done = tx_done;
    tx_done = 0;
    tcnt = tx_done_tcnt;
    idle = !tx_busy && tx_head == tx_tail;
    SREG = s;
    if (done) /* only the main loop writes tx_idle_since */
        tx_idle_since = servo_timer_us_at(tcnt); /* within 32 ms: called every pass */
    *since = tx_idle_since;
    return idle;
}
