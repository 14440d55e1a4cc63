/* RD-PWM12 on an Arduino Uno / Nano (ATmega328P, 16 MHz). Pin map:
 *
 *   servo channel   0   1   2   3   4   5   6   7   8   9   10  11
 *   Arduino pin     D2  D3  D4  D5  D6  D7  D8  D9  D10 D11 A0  A1
 *   AVR port        PD2 PD3 PD4 PD5 PD6 PD7 PB0 PB1 PB2 PB3 PC0 PC1
 *
 *   D0/D1 (PD0/PD1)  UART RX/TX (the bus, or the Arduino's own USB serial)
 *   D12 (PB4)        half-duplex direction: high while the board transmits (the TX buffer's
 *                    active-high enable, e.g. a 74LS241's; the RX buffer needs it active-low:
 *                    the 241's other half, or a 74HC125 gate)
 *   D13 (PB5)        LED: on while any channel's LED (65) is 1, blinking while a hardware error
 *                    is latched
 * Channels 0-5 are driven from Timer1 compare A, 6-11 from compare B, 10 ms apart, so at most two
 * servos start a pulse at once (spreading their inrush current over the frame).
 */
#ifndef BOARD_H
#define BOARD_H

#include <avr/io.h>

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

#define BOARD_CHANNELS 12
#define BOARD_DIR_PORT PORTB
#define BOARD_DIR_DDR DDRB
#define BOARD_DIR_BIT 4
#define BOARD_LED_PORT PORTB
#define BOARD_LED_DDR DDRB
#define BOARD_LED_BIT 5

/* Turn the receiver off while transmitting: on a half-duplex bus the board would otherwise hear
 * its own bytes (harmless with the Arduino's full-duplex USB serial too). */
#ifndef BOARD_RX_OFF_DURING_TX
#define BOARD_RX_OFF_DURING_TX 1
#endif

#endif
