/* RD-PWM12 firmware: an ATmega328P that answers Dynamixel Protocol 2.0 as 12 servos.
 *
 * The main loop moves bytes between the UART rings and the protocol core, runs the servo model
 * once per 20 ms frame, saves the EEPROM image in the background, and otherwise sleeps (idle
 * mode: the UART, Timer1 and ADC keep running and any interrupt wakes it). Sleeping is what makes
 * the board cheap to simulate in real time, and keeps a battery robot's logic current low.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "adc.h"
#include "board.h"
#include "dxl_device.h"
#include "nvstore.h"
#include "servo_timer.h"
#include "uart.h"

DXL_STATIC_ASSERT(UART_TX_SIZE - 1u >= DXL_TX_MAX, tx_ring_holds_the_longest_status);
DXL_STATIC_ASSERT(DXL_MAX_CHANNELS == BOARD_CHANNELS, one_channel_per_pin);

typedef struct {
    dxl_dev_t dev;
    nvstore_t store;
    adc_t adc;
    uint8_t frames;  /* for the LED blink */
    uint8_t next_ch; /* next channel to update in this frame (BOARD_CHANNELS: done) */
    uint8_t spin;    /* receive(): polls of the ring in about two byte times at this baud */
} board_t;

static board_t board; /* the whole firmware state, in one place */

static void set_byte_timeout(board_t *b)
{
    dxl_dev_t *d = &b->dev;
    uint16_t us = uart_byte_us(dxl_dev_baud(d));
    uint32_t t = 20ul * us;
    d->byte_timeout = t > DXL_BYTE_TIMEOUT_US ? t : DXL_BYTE_TIMEOUT_US;
    /* one poll is about 6 cycles (0.4 us): two byte times at 1 Mbps and 2 Mbps; not worth it at
     * slower bauds, where the main loop keeps up anyway */
    b->spin = us <= 10u ? (uint8_t)(us * 6u) : 0u;
}

static void led_update(board_t *b)
{
    uint8_t k, on = 0, err = 0;
    for (k = 0; k < BOARD_CHANNELS; k++) {
        on |= b->dev.ch[k].led;
        err |= b->dev.ch[k].hw_error;
    }
    if (err && (b->frames & 16u)) /* a latched hardware error blinks the LED (~1.5 Hz) */
        on ^= 1u;
    if (on)
        BOARD_LED_PORT |= (uint8_t)(1u << BOARD_LED_BIT);
    else
        BOARD_LED_PORT &= (uint8_t)~(1u << BOARD_LED_BIT);
}

/* Start of a servo frame: measurements, LED; the channels follow one per loop pass. */
static void frame_start(board_t *b)
{
    uint8_t celsius = 0;
    uint16_t dv = 0;
    switch (adc_frame(&b->adc, &dv, &celsius)) {
    case 1: dxl_dev_set_input_voltage(&b->dev, dv); break;
    case 2: dxl_dev_set_temperature(&b->dev, celsius); break;
    default: break;
    }
    b->frames++;
    b->next_ch = 0;
    led_update(b);
}

/* Feed the received bytes to the device, in runs as they lie in the ring (a run of parameters
 * goes through the parser's tight loop). A packet's bytes leave the ring before it is acted on,
 * so the whole ring is free for the next packet meanwhile. In the middle of a packet the next
 * byte is waited for here, a little over two byte times, rather than after a whole pass of the
 * main loop: the parser then keeps up with the wire and a reply starts sooner. Returns nonzero
 * if bytes are waiting. */
static int receive(board_t *b)
{
    const uint8_t *p;
    uint8_t n;
    uint32_t now = servo_timer_now_us();
    for (;;) {
        uint8_t spin;
        while ((n = uart_rx_chunk(&p)) != 0) {
            int packet;
            uart_rx_consume((uint8_t)dxl_dev_rx_take(&b->dev, p, n, now, &packet));
            if (packet) { /* when its last byte came (later bytes may have been parsed since) */
                dxl_dev_on_packet(&b->dev, servo_timer_us_at(uart_rx_stamp()));
                /* A reply is due and nothing else has come: it goes first (if more has come,
                 * it is read first as ever: a new instruction ends the reply to this one). */
                if (dxl_dev_busy(&b->dev) && !uart_rx_available())
                    return 0;
            }
        }
        if (!dxl_parser_busy(&b->dev.parser))
            return 0;
        for (spin = b->spin; spin && !uart_rx_available(); spin--)
            ;
        if (!spin)
            return uart_rx_available();
    }
}

/* The main loop's other parts, each out of line. main's own frame lies under every path (it
 * never returns), and the deepest one is a packet's dispatch from receive(), inlined here so that
 * a reply due when a packet ends loses no time to a call; the parts below would spill registers
 * into main's frame if they were inlined too (`make stack`: 36 B with transmit(), 12 B without;
 * it costs a reply 6-8 us, transmit()'s saving of registers). */
DXL_NOINLINE static void board_init(board_t *b)
{
    dxl_nv_t *nv = &b->dev.nv;
    int have;
    MCUSR = 0;
    wdt_disable();
    BOARD_LED_DDR |= (uint8_t)(1u << BOARD_LED_BIT);
    /* Load the persisted image straight into the device (init validates it or uses defaults). */
    have = nvstore_load(&b->store, nv);
    dxl_dev_init(&b->dev, BOARD_CHANNELS, have ? nv : (const dxl_nv_t *)0, 0);
    set_byte_timeout(b);
    uart_init(dxl_dev_baud(&b->dev));
    servo_timer_init();
    adc_init(&b->adc);
    b->next_ch = BOARD_CHANNELS;
    set_sleep_mode(SLEEP_MODE_IDLE);
}

/* The next part of a reply, if one is due and the TX ring has room. */
DXL_NOINLINE static void transmit(board_t *b, int idle, uint32_t since)
{
    dxl_sink_t sink;
    uart_tx_sink(&sink);
    if (dxl_dev_tx(&b->dev, servo_timer_now_us(), idle, since, &sink))
        uart_tx_commit(sink.pos);
}

/* Everything but the bus: a new baud once the TX queue is empty, the frame's servo work (its
 * measurements, then one channel per pass, about 40 us each) while the bus is quiet, the
 * background EEPROM save. */
DXL_NOINLINE static void service(board_t *b, int bus)
{
    uint32_t since;
    if (!bus && servo_timer_frame())
        frame_start(b);
    if ((b->dev.flags & DXL_DEV_BAUD_PENDING) && uart_tx_idle(&since)) {
        b->dev.flags &= (uint8_t)~DXL_DEV_BAUD_PENDING;
        uart_set_baud(dxl_dev_baud(&b->dev));
        set_byte_timeout(b);
    }
    /* Between packets and replies: a reply's parts are built pass by pass and must not wait
     * behind the channels, nor a packet that began to arrive during this pass (bus was worked
     * out before it). */
    if (b->next_ch < BOARD_CHANNELS && !bus && !dxl_dev_busy(&b->dev) && !uart_rx_available()) {
        uint8_t k = b->next_ch++;
        dxl_dev_frame_channel(&b->dev, k, servo_timer_now_us());
        servo_timer_set(k, dxl_dev_pulse_q3(&b->dev, k));
    }
    (void)nvstore_service(&b->store, &b->dev);
}

/* OS_main: main never returns, so it saves none of the registers it uses (the caller's are
 * crt0's: none to keep). */
__attribute__((OS_main)) int main(void)
{
    board_t *b = &board;
    board_init(b);
    sei();
    for (;;) {
        uint32_t since;
        /* Every pass (see uart.h), and before receive(): the state of our own sending changes
         * only when this loop commits a packet below, or when the last one's stop bit ends
         * (seen next pass); read here it is not in the way of a reply due when a packet ends. */
        int idle = uart_tx_idle(&since);
        int rx_pending = receive(b);
        /* The servo work of a frame waits while a packet is coming in or a reply is being
         * sent: the bus first. */
        int bus = rx_pending || dxl_dev_busy(&b->dev) || dxl_parser_busy(&b->dev.parser);
        if (dxl_dev_busy(&b->dev))
            transmit(b, idle, since);
        service(b, bus);
        /* Sleep unless something is due: sei; sleep executes the sleep before any interrupt, so
         * a byte that arrives after the checks still wakes us (datasheet 7.8, SEI). */
        cli();
        if (!uart_rx_available() && !dxl_dev_busy(&b->dev) && b->next_ch >= BOARD_CHANNELS &&
            !(b->dev.flags & DXL_DEV_BAUD_PENDING)) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
