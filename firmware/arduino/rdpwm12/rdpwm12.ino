/* RD-PWM12 for the Arduino IDE / arduino-cli (board: Arduino Uno, or Nano with the ATmega328P).
 *
 * Only this file of the sketch folder is kept in git: the IDE wants the firmware's sources
 * (firmware/core and firmware/hal/avr) flat beside it, and they are put there, never copied by
 * hand: unzip firmware/release/rdpwm12-arduino.zip (the whole folder, checked by `make test`), or
 * build it with `make -C firmware arduino` (build/arduino/rdpwm12/). See firmware/arduino/README.md.
 * The firmware has its own main() and interrupt handlers, so this file is empty on purpose: the
 * Arduino core's setup()/loop(), Serial and millis() are not used and not linked in.
 *
 * Wiring, IDs, calibration and safety: firmware/README.md.
 */
