/* One conversion per 20 ms frame, never waited for (125 kHz ADC clock: 104 us per conversion).
 *   Supply: reference AVCC, input the 1.1 V band gap (MUX 1110): Vcc = 1.1 V x 1023 / ADC.
 *   Temperature: reference the internal 1.1 V, input ADC8 (MUX 1000); typically 314 counts at
 *     25 deg C and 1 count per deg C (datasheet 24.8, Table 24-2), uncalibrated +-10 deg C.
 * The first conversion after switching reference or input is thrown away (the band gap and the
 * reference need time to settle, datasheet 24.5.2). 24 frames of supply, then 1 + 1 of
 * temperature: the supply is sampled 23 times a second, the temperature about twice. */
#include "adc.h"

#include <avr/io.h>

#define SUPPLY_MUX ((uint8_t)((1u << REFS0) | 0x0Eu))
#define TEMP_MUX ((uint8_t)((1u << REFS1) | (1u << REFS0) | 0x08u))
#define PHASES 26u

void adc_init(adc_t *a)
{
    a->phase = 0;
    a->last = 0;
    ADMUX = SUPPLY_MUX;
    ADCSRA = (uint8_t)((1u << ADEN) | (1u << ADPS2) | (1u << ADPS1) | (1u << ADPS0)); /* clk/128 */
    ADCSRA |= (uint8_t)(1u << ADSC);
}

uint8_t adc_frame(adc_t *a, uint16_t *decivolts, uint8_t *celsius)
{
    uint8_t out = 0, p = a->phase;
    uint16_t v;
    if (ADCSRA & (1u << ADSC))
        return 0; /* still converting (cannot happen at 50 Hz) */
    v = ADCL;
    v |= (uint16_t)ADCH << 8;
    a->last = v;
    if (p >= 1 && p < 24 && v) {
        /* 1.1 V * 1023 / v in 0.1 V, rounded */
        *decivolts = (uint16_t)((uint16_t)(11253u + v / 2u) / v); /* < 11765: a 16-bit division */
        out = 1;
    } else if (p == 25) {
        int16_t t = (int16_t)v - 314 + 25;
        *celsius = (uint8_t)(t < 0 ? 0 : (t > 255 ? 255 : t));
        out = 2;
    }
    a->phase = (uint8_t)((p + 1u) % PHASES);
    ADMUX = a->phase >= 24 ? TEMP_MUX : SUPPLY_MUX;
    ADCSRA |= (uint8_t)(1u << ADSC);
    return out;
}
