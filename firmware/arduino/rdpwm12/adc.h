/* Board measurements on the ATmega's ADC: the logic supply (against the 1.1 V band gap) and the
 * MCU die temperature (internal sensor, ADC8). */
#ifndef ADC_H
#define ADC_H

#include <stdint.h>

typedef struct {
    uint8_t phase;      /* which measurement, and whether its first conversion is discarded */
    uint16_t last;      /* last conversion */
} adc_t;

void adc_init(adc_t *a);
/* Call once per servo frame: reads the conversion started last frame and starts the next.
 * Returns 1 with *decivolts set, 2 with *celsius set, 0 when nothing new. */
uint8_t adc_frame(adc_t *a, uint16_t *decivolts, uint8_t *celsius);

#endif
