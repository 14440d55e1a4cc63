/* RD-PWM12 for the Arduino IDE / arduino-cli (board: Arduino Uno, or Nano with the ATmega328P).
 *
 * This sketch folder holds the firmware's own sources (firmware/core and firmware/hal/avr,
 * copied flat by `make -C firmware arduino`; `make test` checks they are the same files). The
 * firmware has its own main() and interrupt handlers, so this file is empty on purpose: the
 * Arduino core's setup()/loop(), Serial and millis() are not used and not linked in.
 *
 * Wiring, IDs, calibration and safety: firmware/README.md.
 */
