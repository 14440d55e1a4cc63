/* Timer1: the microsecond clock and the servo pulse sequencer (12 channels, 20 ms frames). */
#ifndef SERVO_TIMER_H
#define SERVO_TIMER_H

#include <stdint.h>

void servo_timer_init(void);
/* Microseconds since start (wraps after 71 minutes; compare with wrap-safe differences). */
uint32_t servo_timer_now_us(void);
/* The microsecond time of a Timer1 count read within the last 32 ms (an interrupt's stamp). */
uint32_t servo_timer_us_at(uint16_t tcnt);
/* Set the pulse of channel ch in 1/8 us (0: no pulse); takes effect at its next pulse. */
void servo_timer_set(uint8_t ch, uint16_t pulse_q3);
/* Nonzero once per 20 ms frame (cleared by reading). */
uint8_t servo_timer_frame(void);

#endif
