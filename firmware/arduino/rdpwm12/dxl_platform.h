/* Platform header of the AVR build (-DDXL_PLATFORM_HEADER="dxl_platform.h"): constant tables of
 * the core live in flash, read with avr-libc's pgm_read_*. */
#ifndef DXL_PLATFORM_H
#define DXL_PLATFORM_H

#include <avr/pgmspace.h>

#define DXL_PROGMEM PROGMEM
#define DXL_PGM_U16(p) pgm_read_word(p)
#define DXL_PGM_U8(p) pgm_read_byte(p)
#define DXL_NOINLINE __attribute__((noinline))

#endif
