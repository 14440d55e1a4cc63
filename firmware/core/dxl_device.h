/* The RD-PWM12 board as a set of Dynamixel Protocol 2.0 devices: one control table per PWM
 * channel (each answers as its own ID), the instruction dispatcher and the status replies.
 *
 * All state lives in one dxl_dev_t the HAL owns; nothing is allocated, nothing is static. The
 * HAL feeds received bytes (dxl_dev_rx), calls dxl_dev_frame every DXL_FRAME_US, offers room in
 * its TX queue (dxl_dev_tx), reads pulse widths (dxl_dev_pulse_q3) and persists dxl_dev_t.nv when
 * DXL_DEV_NV_DIRTY is set. Times are microseconds from any free-running 32-bit clock (wrap-safe).
 */
#ifndef DXL_DEVICE_H
#define DXL_DEVICE_H

#include <stdint.h>

#include "dxl_config.h"
#include "dxl_parser.h"
#include "dxl_proto.h"

/* --- persisted (EEPROM area) ------------------------------------------------------------------ */
typedef struct {
    int32_t homing_offset;    /* Homing Offset (20), ticks */
    int16_t pulse_at_0;       /* (14) us at tick 0 */
    int16_t pulse_at_4095;    /* (16) us at tick 4095 */
    uint16_t moving_threshold;/* (24) 0.229 rev/min */
    uint16_t velocity_limit;  /* (44) 0.229 rev/min: the servo's top speed (slew model) */
    uint16_t max_position;    /* (48) ticks */
    uint16_t min_position;    /* (52) ticks */
    uint8_t id;               /* (7) */
    uint8_t return_delay;     /* (9) 2 us */
    uint8_t drive_mode;       /* (10) bit0 reverse, bit2 time-based profile */
    uint8_t operating_mode;   /* (11) 3 = position (the only mode a hobby servo has) */
    uint8_t shutdown;         /* (63) */
    uint8_t rest;             /* where the pulses last stopped, ticks / 16 (0: never): the next
                               * power-up's guess of the horn's position */
} dxl_chan_nv_t;

typedef struct {
    uint8_t baud;              /* (8) shared by all channels: one UART */
    uint8_t temperature_limit; /* (31) deg C, board */
    uint8_t max_voltage;       /* (32) 0.1 V, board logic supply */
    uint8_t min_voltage;       /* (34) */
} dxl_board_nv_t;

typedef struct {
    dxl_board_nv_t board;
    dxl_chan_nv_t ch[DXL_MAX_CHANNELS];
} dxl_nv_t;

/* --- per-channel RAM state -------------------------------------------------------------------- */
typedef struct {
    int32_t cmd_q8;         /* profile output = the pulse sent, ticks x 256 (Position Trajectory) */
    int32_t est_q8;         /* slew-model estimate of the horn, ticks x 256 (Present Position) */
    int32_t vel_q8;         /* profile velocity, ticks x 256 per frame (Velocity Trajectory) */
    int16_t goal;           /* Goal Position (116) */
    int16_t goal_velocity;  /* Goal Velocity (104): stored, used only in velocity mode (none here) */
    uint16_t profile_acc;   /* (108) */
    uint16_t profile_vel;   /* (112) */
    int16_t present_vel;    /* (128) 0.229 rev/min */
    uint16_t tb_left_ms;    /* time-based profile: ms left of the current move */
    uint8_t torque;         /* (64) */
    uint8_t led;            /* (65) */
    uint8_t srl;            /* (68) Status Return Level */
    uint8_t hw_error;       /* (70) latched until REBOOT */
    uint8_t watchdog;       /* (98) raw byte: 0 off, 1..127 armed, 0xFF (-1) tripped */
    uint8_t moving;         /* (122) */
    uint8_t moving_status;  /* (123) */
    uint8_t shutdown_latched; /* a Shutdown error turned torque off: only REBOOT re-enables it */
    uint8_t start;          /* power-up: 1 no pulses until a goal comes with torque on, 2 the first
                             * move (slow), 0 after it (DXL_START_*) */
    uint8_t reg_addr;       /* REG_WRITE staged: address */
    uint8_t reg_len;        /* REG_WRITE staged: length, 0 = none (Registered Instruction (69)) */
    uint8_t reg_data[DXL_REG_MAX];
    uint8_t ind[DXL_INDIRECT_N]; /* Indirect Address k (168 + 2k): a table address, or 224 + k */
} dxl_chan_t;

/* --- reply plan --------------------------------------------------------------------------------- */
enum {
    DXL_PLAN_NONE = 0,
    DXL_PLAN_STATUS,   /* one status packet (unicast instructions) */
    DXL_PLAN_READS,    /* one status per entry: broadcast PING, SYNC_READ, BULK_READ */
    DXL_PLAN_FAST      /* one packet in segments: FAST_SYNC_READ, FAST_BULK_READ */
};

typedef struct {
    uint8_t ch;       /* channel index */
    uint8_t peer;     /* ID of the foreign device listed just before (0xFF: none / own) */
    uint8_t addr;     /* read address (255 for any beyond it: all invalid, the table ends at 147) */
    uint8_t len;      /* read length (PING: 0; 255 for any longer: invalid too) */
    uint16_t absorb;  /* FAST: foreign bytes to fold into the CRC before this segment */
} dxl_entry_t;

typedef struct {
    uint8_t kind;
    uint8_t inst;     /* instruction answered */
    uint8_t n;        /* entries */
    uint8_t i;        /* next entry to send */
    uint8_t err;      /* STATUS: the ERR byte (error number | Alert), captured at dispatch */
    uint8_t id;       /* STATUS: the ID to answer from (the old one after an ID write) */
    uint8_t started;  /* FAST: header sent */
    uint8_t phase;    /* status of entry i: 1 once its header is out (the data follows) */
    uint8_t run;      /* byte-stuffing state after the bytes sent so far */
    uint8_t j;        /* status of entry i: data bytes sent so far (a long one goes out in parts) */
    uint8_t zero;     /* status of entry i: an error status, its data bytes are zeros */
    uint16_t total;   /* FAST: LEN announced in the header */
    uint16_t crc;     /* running CRC of the packet being sent */
    uint16_t absorbed;/* FAST: foreign bytes folded in so far for entry i */
    uint32_t t_ref;   /* when the bus went quiet before the next entry (RDT reference) */
    dxl_entry_t e[DXL_MAX_CHANNELS];
} dxl_plan_t;

/* --- the device --------------------------------------------------------------------------------- */
#define DXL_DEV_NV_DIRTY 0x01u     /* nv changed: the HAL should persist it */
#define DXL_DEV_BAUD_PENDING 0x02u /* Baud Rate changed: apply once the TX queue is empty */

typedef struct {
    dxl_nv_t nv;
    dxl_chan_t ch[DXL_MAX_CHANNELS];
    dxl_parser_t parser;
    dxl_plan_t plan;
    uint8_t rx[DXL_RX_PARAM_MAX];
    uint32_t now;            /* last time seen, us */
    uint32_t last_instr;     /* last instruction packet heard (Bus Watchdog) */
    uint32_t last_rx;        /* last byte heard */
    uint32_t byte_timeout;   /* parser byte timeout, us */
    uint16_t model_number;
    uint16_t input_voltage;  /* (144) 0.1 V */
    uint8_t temperature;     /* (146) deg C */
    uint8_t volt_bad;        /* consecutive out-of-range voltage samples */
    uint8_t nch;             /* channels in use (<= DXL_MAX_CHANNELS) */
    uint8_t firmware;
    uint8_t flags;
} dxl_dev_t;

/* The HAL's TX ring as the core sees it (caller-owned, 256 bytes: positions wrap by themselves):
 * a packet goes to buf[(uint8_t)(pos + k)], within the room free bytes; dxl_dev_tx advances pos
 * past what it wrote, and the HAL then hands those bytes to its transmitter. A packet is written
 * whole or not at all. */
typedef struct {
    uint8_t *buf;  /* 256 bytes */
    uint8_t pos;   /* where the next byte goes */
    uint16_t room; /* free bytes */
} dxl_sink_t;

/* Factory defaults into nv (channel k gets ID k+1). */
void dxl_nv_defaults(dxl_nv_t *nv, uint8_t nch);
/* Start with nch channels from the persisted image nv (NULL: factory defaults). An image with a
 * value out of range or two channels with one ID is not used (factory defaults instead). nv may
 * point at d->nv itself (the AVR loads the EEPROM image in place). */
void dxl_dev_init(dxl_dev_t *d, uint8_t nch, const dxl_nv_t *nv, uint32_t now_us);
/* One received byte... */
void dxl_dev_rx(dxl_dev_t *d, uint8_t b, uint32_t now_us);
/* ...or n bytes that arrived together (one read of the HAL's ring): the same, faster... */
void dxl_dev_rx_buf(dxl_dev_t *d, const uint8_t *b, uint16_t n, uint32_t now_us);
/* ...or in two steps, so the HAL can free its ring before a packet is acted on (a 12-channel Sync
 * Write takes a few hundred us, while the next packet keeps arriving): takes bytes up to and
 * including the end of a packet (or all n), returns how many, and sets *packet when one is
 * complete; dxl_dev_on_packet() must then answer it before more bytes are fed. A HAL may pass
 * one now_us for several calls (one clock read per visit to its ring): a time equal to the
 * previous call's is not a new one (no byte timeout check, d->now and d->last_rx kept). */
uint16_t dxl_dev_rx_take(dxl_dev_t *d, const uint8_t *b, uint16_t n, uint32_t now_us, int *packet);
/* For a HAL that runs the parser itself (in its receive interrupt, for latency): bytes may go
 * straight to dxl_parser_feed_buf(&d->parser, ...) while dxl_dev_rx_plain() is nonzero (no Fast
 * answer is being assembled); a completed packet is then handed over, outside the interrupt, with
 * dxl_dev_on_packet(). The HAL keeps d->last_rx up to date. */
int dxl_dev_rx_plain(const dxl_dev_t *d);
void dxl_dev_on_packet(dxl_dev_t *d, uint32_t now_us);
/* Once per servo frame: profiles, slew model, watchdog, for every channel... */
void dxl_dev_frame(dxl_dev_t *d, uint32_t now_us);
/* ...or for one channel at a time (the AVR spreads them so no reply waits for all twelve). */
void dxl_dev_frame_channel(dxl_dev_t *d, uint8_t ch, uint32_t now_us);
/* Write into out the packet that is due, if it fits: tx_idle = nonzero when the TX queue is empty
 * and its last stop bit is out, idle_since = when that happened. Returns bytes written. The ring
 * must be able to hold DXL_TX_MAX bytes when empty. */
uint16_t dxl_dev_tx(dxl_dev_t *d, uint32_t now_us, int tx_idle, uint32_t idle_since, dxl_sink_t *out);
/* Nonzero while replies are pending (the HAL must not sleep through a Return Delay Time). */
int dxl_dev_busy(const dxl_dev_t *d);
/* Pulse of channel ch for this frame in 1/8 us, 0 = no pulse (torque off / watchdog tripped). */
uint16_t dxl_dev_pulse_q3(const dxl_dev_t *d, uint8_t ch);
/* Measurements from the HAL: logic supply in 0.1 V, MCU temperature in deg C. */
void dxl_dev_set_input_voltage(dxl_dev_t *d, uint16_t decivolts);
void dxl_dev_set_temperature(dxl_dev_t *d, uint8_t celsius);
/* Baud Rate (8) value in force (0 9600, 1 57600, 2 115200, 3 1M, 4 2M). */
uint8_t dxl_dev_baud(const dxl_dev_t *d);

/* Control table access by the firmware itself (and by tests): no access rules. */
int32_t dxl_table_get(const dxl_dev_t *d, uint8_t ch, uint8_t addr, uint8_t *size);
int dxl_table_poke(dxl_dev_t *d, uint8_t ch, uint8_t addr, uint8_t size, int32_t value);
/* A READ as the protocol sees it: DXL_ERR_NONE or DXL_ERR_ACCESS; data into out[len]. */
dxl_err_t dxl_table_read(const dxl_dev_t *d, uint8_t ch, uint16_t addr, uint16_t len, uint8_t *out);
/* A WRITE with every rule (access, EEPROM lock, ranges, limits), all or nothing. */
dxl_err_t dxl_table_write(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len);
/* Check a WRITE without applying it. */
dxl_err_t dxl_table_check(const dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len);
/* Stage a REG_WRITE (checked now, applied by ACTION). */
dxl_err_t dxl_table_reg_write(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len);

/* Channel-level operations shared by the dispatcher and the servo model. */
enum { DXL_START_DONE = 0, DXL_START_WAIT = 1, DXL_START_MOVE = 2 };
/* The pulses of channel ch stop (torque off, watchdog, shutdown): remember where (nv.rest). */
void dxl_chan_rest(dxl_dev_t *d, uint8_t ch);
void dxl_chan_reboot(dxl_dev_t *d, uint8_t ch);
void dxl_chan_latch(dxl_dev_t *d, uint8_t ch, uint8_t bits);
/* The channel whose ID is id, or -1. */
int dxl_dev_find(const dxl_dev_t *d, uint8_t id);

#endif
