/* Timer1 in normal mode at F_CPU/8 = 2 MHz (0.5 us per tick), free running over 16 bits; the
 * overflow interrupt extends it to a 32-bit microsecond clock.
 *
 * Two sequencers share it: compare A drives channels 0-5 and compare B channels 6-11, each
 * raising one channel after another, so a frame holds at most 6 x 2.5 ms of pulses. At every
 * compare match the ISR ends the pulse in progress and starts the next one in the same
 * instruction sequence, and schedules the next match relative to the previous compare value (not
 * to TCNT1), so interrupt latency shifts both edges of a pulse alike and never accumulates. Pins
 * are flipped by writing their PINx bit (one store, atomic against the main loop's PORTB writes,
 * datasheet 13.2.2). The frames of B start 10 ms after those of A.
 * Normal mode keeps OCR1A/B unbuffered and leaves ICR1 alone (simavr 1.6 mis-times CTC/PWM
 * with TOP in ICR1 written late; see ../shared/research/firmware.md).
 */
#include "servo_timer.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>

#include "board.h"

#define TICKS_PER_FRAME 40000u /* 20 ms at 2 MHz */
#define IDLE_SLOT 200u          /* 100 us step over a channel that has no pulse */
#define GROUP 6u

static volatile uint16_t pulse_ticks[BOARD_CHANNELS];
static volatile uint32_t us_base; /* microseconds at the last Timer1 overflow (32768 us each) */
static volatile uint8_t frame_flag;
static uint8_t idx_a = GROUP, idx_b = GROUP;    /* channel whose pulse is high; GROUP = between frames */
static uint16_t frame_a, frame_b;               /* compare value of each group's frame start */
static uint8_t high_mask_a, high_mask_b;        /* channel of the group currently high (bit) */

/* Each channel's port as the data-space address of its PINx register (DDRx and PORTx follow it,
 * datasheet 14.4), and its bit mask. */
static const uint8_t pin_reg[BOARD_CHANNELS] PROGMEM = {
    _SFR_MEM_ADDR(PIND), _SFR_MEM_ADDR(PIND), _SFR_MEM_ADDR(PIND), _SFR_MEM_ADDR(PIND),
    _SFR_MEM_ADDR(PIND), _SFR_MEM_ADDR(PIND), _SFR_MEM_ADDR(PINB), _SFR_MEM_ADDR(PINB),
    _SFR_MEM_ADDR(PINB), _SFR_MEM_ADDR(PINB), _SFR_MEM_ADDR(PINC), _SFR_MEM_ADDR(PINC)};
static const uint8_t pin_mask[BOARD_CHANNELS] PROGMEM = {1u << 2, 1u << 3, 1u << 4, 1u << 5, 1u << 6, 1u << 7,
                                                         1u << 0, 1u << 1, 1u << 2, 1u << 3, 1u << 0, 1u << 1};

void servo_timer_init(void)
{
    uint8_t k;
    for (k = 0; k < BOARD_CHANNELS; k++) {
        uint8_t r = pgm_read_byte(&pin_reg[k]), m = pgm_read_byte(&pin_mask[k]);
        _SFR_MEM8(r + 2u) &= (uint8_t)~m; /* PORTx: low */
        _SFR_MEM8(r + 1u) |= m;           /* DDRx: output */
        pulse_ticks[k] = 0;
    }
    TCCR1A = 0; /* normal mode, output compare pins disconnected */
    TCNT1 = 0;
    frame_a = 1000;
    frame_b = (uint16_t)(1000u + TICKS_PER_FRAME / 2u);
    OCR1A = frame_a;
    OCR1B = frame_b;
    TIFR1 = (uint8_t)((1u << OCF1A) | (1u << OCF1B) | (1u << TOV1));
    TIMSK1 = (uint8_t)((1u << OCIE1A) | (1u << OCIE1B) | (1u << TOIE1));
    TCCR1B = (uint8_t)(1u << CS11); /* clk/8: start */
}

ISR(TIMER1_OVF_vect)
{
    us_base += 32768u; /* 65536 ticks of 0.5 us; wraps modulo 2^32 like any time here */
}

uint32_t servo_timer_us_at(uint16_t tcnt)
{
    uint16_t t;
    uint32_t base;
    uint8_t s = SREG;
    cli();
    t = TCNT1;
    base = us_base;
    if ((TIFR1 & (1u << TOV1)) && t < 0x8000u)
        base += 32768u; /* overflowed after cli, before the read */
    SREG = s;
    return base + (t >> 1) - ((uint16_t)(t - tcnt) >> 1);
}

uint32_t servo_timer_now_us(void)
{
    return servo_timer_us_at(TCNT1);
}

void servo_timer_set(uint8_t ch, uint16_t pulse_q3)
{
    uint16_t ticks = (uint16_t)((pulse_q3 + 2u) >> 2); /* 1/8 us -> 1/2 us ticks */
    uint8_t s = SREG;
    cli();
    pulse_ticks[ch] = ticks;
    SREG = s;
}

uint8_t servo_timer_frame(void)
{
    uint8_t f = frame_flag;
    if (f)
        frame_flag = 0;
    return f;
}

/* One step of a sequencer: the channel in progress ends, the next begins. Returns the next compare
 * value. base = first channel of the group. Everything is looked up before the two pin writes,
 * which follow each other within a few cycles on every path: a pulse's width is then the
 * difference of its two compare values, give or take those cycles, whatever the ISR's latency. */
/* Inlined into each of the two interrupts: a call would make them save every register, and the
 * longer one of them runs, the later the other group's next edge (that is pulse jitter). */
__attribute__((always_inline)) static inline uint16_t step(uint8_t *idx, uint16_t *frame, uint8_t *high,
                                                            uint8_t base, uint16_t t)
{
    uint8_t next = *idx >= GROUP ? 0 : (uint8_t)(*idx + 1u);
    /* Both pin writes happen on every path (a write of 0 to PINx changes nothing), so the time
     * from the compare match to each edge is the same whichever channels are involved. */
    uint8_t cur = (uint8_t)(base + (*idx >= GROUP ? 0 : *idx));
    uint8_t nx = (uint8_t)(base + (next >= GROUP ? 0 : next));
    uint16_t w = pulse_ticks[nx];
    uint8_t fall_reg = pgm_read_byte(&pin_reg[cur]), fall_mask = pgm_read_byte(&pin_mask[cur]);
    uint8_t rise_reg = pgm_read_byte(&pin_reg[nx]), rise_mask = pgm_read_byte(&pin_mask[nx]);
    if (next >= GROUP)
        w = 0;
    if (!*high)
        fall_mask = 0;
    if (!w)
        rise_mask = 0;
    _SFR_MEM8(fall_reg) = fall_mask;
    _SFR_MEM8(rise_reg) = rise_mask;
    /* The edges are out: the rest may wait for the other group's edges (its interrupt can nest
     * from here on), so this one never delays them by more than the few cycles above. */
    sei();
    *high = w != 0;
    *idx = next;
    if (next == 0) { /* frame start */
        *frame = t;
        if (base == 0)
            frame_flag = 1;
    }
    if (next >= GROUP)
        return (uint16_t)(*frame + TICKS_PER_FRAME);
    return (uint16_t)(t + (w ? w : IDLE_SLOT));
}

/* The 16-bit compare registers are written through the timer's shared TEMP byte (datasheet
 * 15.3): with interrupts off again, so no nested interrupt's TCNT1 read comes in between. */
ISR(TIMER1_COMPA_vect)
{
    uint16_t next = step(&idx_a, &frame_a, &high_mask_a, 0, OCR1A);
    cli();
    OCR1A = next;
}

ISR(TIMER1_COMPB_vect)
{
    uint16_t next = step(&idx_b, &frame_b, &high_mask_b, GROUP, OCR1B);
    cli();
    OCR1B = next;
}
