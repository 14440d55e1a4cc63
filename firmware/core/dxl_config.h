/* Sizing and defaults of the RD-PWM12 Protocol 2.0 core, in one place.
 *
 * Every buffer the core uses is sized here and checked at compile time. A HAL may name a header
 * of its own with -DDXL_PLATFORM_HEADER="file.h" (included first) to override any value below and
 * to put the constant tables in flash (DXL_PROGMEM / DXL_PGM_U16 / DXL_PGM_U8, as avr-libc's
 * PROGMEM and pgm_read_word/pgm_read_byte); without one the core builds on any C99 compiler.
 */
#ifndef DXL_CONFIG_H
#define DXL_CONFIG_H

#ifdef DXL_PLATFORM_HEADER
#include DXL_PLATFORM_HEADER
#elif defined(ARDUINO_ARCH_AVR)
#include "dxl_platform.h" /* the Arduino IDE builds the sketch folder without this Makefile's -D */
#endif

#ifndef DXL_PROGMEM
#define DXL_PROGMEM
#define DXL_PGM_U16(p) (*(p))
#define DXL_PGM_U8(p) (*(p))
#endif
/* Marks the rare, heavy functions (instruction dispatch) that must not be inlined into the
 * per-byte receive loop: its prologue would then save every register for every byte. */
#ifndef DXL_NOINLINE
#define DXL_NOINLINE
#endif

/* --- identity ------------------------------------------------------------------------------- */
/* Model Number 21060 = 0x5244 ("RD" little-endian: robodance), in the range 5000-34999 that no
 * ROBOTIS model uses (dynamixel_easy_sdk 4.1.0 control_table/dynamixel.model lists 30-4170 and
 * 35074-54025). PING answers it with DXL_FIRMWARE_VERSION. Test builds may change both at run
 * time (dxl_dev_t.model_number / .firmware) to replay vectors recorded on ROBOTIS servos. */
#define DXL_MODEL_NUMBER 21060u
#define DXL_FIRMWARE_VERSION 1u

/* --- sizes ---------------------------------------------------------------------------------- */
#ifndef DXL_MAX_CHANNELS
#define DXL_MAX_CHANNELS 12 /* servo outputs, one Dynamixel ID each */
#endif
#ifndef DXL_RX_PARAM_MAX
#define DXL_RX_PARAM_MAX 160 /* destuffed parameter bytes of one instruction packet */
#endif
#ifndef DXL_REG_MAX
#define DXL_REG_MAX 8 /* data bytes one REG_WRITE can stage per channel (Profile Velocity + Goal) */
#endif

/* Indirect Address / Indirect Data entries per channel (the XL430 has 28: 168-223 and 224-251).
 * Each costs one byte of RAM per channel (an indirect address here points below 147, so it is
 * held in 8 bits); 16 x 12 channels = 192 B is what the ATmega328P's 2 KB can spare. Indirect
 * Address 17-28 (200-223) and Indirect Data 17-28 (240-251) then do not exist: reads give 0 in
 * the gap and Access Error beyond the end, writes Access Error, as for any address a servo lacks.
 * (The field table in dxl_table.c lists the 16.) */
#define DXL_INDIRECT_N 16
/* Control table: addresses 0..DXL_TABLE_END-1 exist (the last Indirect Data is the last). */
#define DXL_TABLE_END (224u + DXL_INDIRECT_N)
/* The smallest TX queue a HAL may have: the status prefix, LEN/INST/ERR and a stuffed data byte
 * with the CRC (a status is written in parts as room frees up; a Fast part whole, at most
 * 4 + DXL_TABLE_END bytes). */
#define DXL_TX_MAX (4u + DXL_TABLE_END)

/* BULK_WRITE, FAST_BULK_READ and CLEAR: beyond what robodance's host uses (PING READ WRITE
 * REG_WRITE ACTION REBOOT FACTORY_RESET SYNC_READ SYNC_WRITE FAST_SYNC_READ BULK_READ are always
 * in). A board short of flash may leave them out (they then get Instruction Error). */
#ifndef DXL_EXTRA_INSTRUCTIONS
#define DXL_EXTRA_INSTRUCTIONS 1
#endif

/* dxl_dev_init checks every field of a persisted image before using it. A HAL whose store can
 * only hand over an image this firmware wrote (the AVR's: CRC-16, and a layout byte derived from
 * sizeof(dxl_nv_t)) may skip that (0) and save the flash. */
#ifndef DXL_NV_CHECK
#define DXL_NV_CHECK 1
#endif

/* --- timing --------------------------------------------------------------------------------- */
#define DXL_FRAME_US 20000u /* servo frame: one pulse per channel every 20 ms */
/* A packet whose bytes stop arriving for this long is dropped (the host gave up mid-packet). The
 * HAL passes max(this, 20 byte times) so slow baud rates keep working. */
#ifndef DXL_BYTE_TIMEOUT_US
#define DXL_BYTE_TIMEOUT_US 2000u
#endif
/* In a Sync/Bulk/Fast read, a channel whose predecessor in the ID list is another device waits
 * for that device's status; after this much bus silence it takes the device as absent. Longer
 * than the longest Return Delay Time (254 x 2 us) plus the time a servo takes to start. */
#ifndef DXL_PEER_TIMEOUT_US
#define DXL_PEER_TIMEOUT_US 1000u
#endif

/* --- factory defaults ----------------------------------------------------------------------- */
#ifndef DXL_DEFAULT_BAUD
#define DXL_DEFAULT_BAUD 3u /* Baud Rate (8) = 3: 1 Mbps */
#endif
#ifndef DXL_DEFAULT_RETURN_DELAY
#define DXL_DEFAULT_RETURN_DELAY 0u /* 2 us units; the XL430's 250 would cap a 12-ID sync read near 100 Hz */
#endif
/* Pulse width at tick 0 and tick 4095 (us). One tick is 360/4096 deg; these defaults give the
 * common hobby-servo slope of about 11.1 us/deg with 1500 us at tick 2048 (500-2500 us = +-90 deg). */
#ifndef DXL_DEFAULT_PULSE_AT_0
#define DXL_DEFAULT_PULSE_AT_0 (-500)
#endif
#ifndef DXL_DEFAULT_PULSE_AT_4095
#define DXL_DEFAULT_PULSE_AT_4095 3499
#endif
/* Hard clamp of every pulse sent, whatever the calibration says (us). */
#ifndef DXL_PULSE_MIN_US
#define DXL_PULSE_MIN_US 500
#endif
#ifndef DXL_PULSE_MAX_US
#define DXL_PULSE_MAX_US 2500
#endif
/* Velocity Limit (44), 0.229 rev/min units: the servo's own top speed in the slew model. 437 is
 * 100 rev/min, an SG90 at 4.8 V (0.1 s / 60 deg). */
#ifndef DXL_DEFAULT_VELOCITY_LIMIT
#define DXL_DEFAULT_VELOCITY_LIMIT 437u
#endif
/* The first move after power-up (the horn's position unknown: the board starts from where its
 * pulses last stopped, or the middle of the limits) runs at most this fast, 0.229 rev/min units:
 * 22 = 5 rev/min, 0.53 rad/s (a quarter turn in 3 s), whatever Profile Velocity says. */
#ifndef DXL_START_VELOCITY
#define DXL_START_VELOCITY 22u
#endif
/* Logic supply limits (0.1 V) for Present Input Voltage (144), measured against the ATmega's
 * 1.1 V band gap (+-10 %, datasheet 28.8): wide enough for USB power with an uncalibrated part. */
#ifndef DXL_DEFAULT_MAX_VOLTAGE
#define DXL_DEFAULT_MAX_VOLTAGE 60u
#endif
#ifndef DXL_DEFAULT_MIN_VOLTAGE
#define DXL_DEFAULT_MIN_VOLTAGE 40u
#endif
#ifndef DXL_DEFAULT_TEMPERATURE_LIMIT
#define DXL_DEFAULT_TEMPERATURE_LIMIT 80u /* deg C, MCU die */
#endif
/* Shutdown (63): input voltage error turns torque off (a sagging logic supply usually means the
 * servos are fed from it, the most common wiring mistake). */
#ifndef DXL_DEFAULT_SHUTDOWN
#define DXL_DEFAULT_SHUTDOWN 0x01u
#endif
#define DXL_VOLTAGE_DEBOUNCE 3u /* consecutive out-of-range samples before the error latches */

/* --- compile-time checks -------------------------------------------------------------------- */
#if DXL_MAX_CHANNELS < 1 || DXL_MAX_CHANNELS > 32
#error "DXL_MAX_CHANNELS must be 1..32"
#endif
#if DXL_RX_PARAM_MAX < 16 || DXL_RX_PARAM_MAX > 1024
#error "DXL_RX_PARAM_MAX must be 16..1024"
#endif
#if DXL_REG_MAX < 4 || DXL_REG_MAX > 64
#error "DXL_REG_MAX must be 4..64"
#endif
#if DXL_TABLE_END > 251 || DXL_INDIRECT_N < 1 || DXL_INDIRECT_N > 28
#error "DXL_INDIRECT_N must be 1..27: plan entries hold read addresses and lengths in 8 bits (255 = invalid)"
#endif
#if DXL_PULSE_MIN_US < 100 || DXL_PULSE_MAX_US > 4000 || DXL_PULSE_MIN_US >= DXL_PULSE_MAX_US
#error "DXL_PULSE_MIN_US / DXL_PULSE_MAX_US out of range"
#endif

/* C99 static assertion (a negative array size fails to compile). */
#define DXL_STATIC_ASSERT(cond, name) typedef char dxl_static_assert_##name[(cond) ? 1 : -1]

#endif
