/* Control table of an RD-PWM12 channel. Addresses, sizes, access and ranges follow the
 * XL430-W250 e-Manual wherever the field exists; the board adds Pulse At Tick 0 (14) and Pulse At
 * Tick 4095 (16). Write rules (e-Manual Protocol 2.0, Status Packet errors):
 *   undefined address or read-only field        -> Access Error (7)
 *   EEPROM field (< 64) while torque is on      -> Access Error (7)
 *   a write that covers part of a field         -> Data Length Error (5)
 *   value outside the field's range             -> Data Range Error (4)
 *   Goal outside Min/Max Position Limit (52/48), or Goal Velocity beyond Velocity Limit (44)
 *                                               -> Data Limit Error (6)
 *   Goal written after a Bus Watchdog trip      -> Data Range Error (4) (e-Manual Bus Watchdog (98))
 * A write is checked whole before any field changes (all or nothing); a limit written in the same
 * packet applies to the goal after it. Board-level fields (Model Number, Baud Rate, voltage and
 * temperature) are shared by every channel; their EEPROM ones lock while any channel has torque.
 */
#include "dxl_table.h"

#include <string.h>

#include <stddef.h>
#include <stdint.h>

enum { F_RW = 1, F_SIGNED = 2, F_BOARD = 4, F_IND = 8 /* Indirect Data: read-write, by indirect_runs() */ };
/* Where a field's value lives: the board or channel EEPROM image, the channel's RAM state, or
 * computed (DERIVED, handled by a switch). */
enum { L_BOARD, L_NV, L_RAM, L_DERIVED };
/* Its storage type there. */
enum { T_U8, T_U16, T_I16, T_I32 };

typedef struct {
    uint8_t addr;
    uint8_t size;
    uint8_t flags;
    uint8_t loc;   /* L_* */
    uint8_t type;  /* T_* */
    uint8_t off;   /* offsetof in its struct */
    int16_t min;   /* valid write range (Homing Offset's wider one is special-cased) */
    int16_t max;
} field_t;

#define DER L_DERIVED, T_U8, 0

/* Indirect Address k: 2 bytes on the bus, held in 8 bits; it may name 64..146 (the RAM area; the
 * XL430 takes 64-661) or its own data byte (224 + k, the default). Indirect Data k: 1 byte. */
#define IA(k) {DXL_ADDR_INDIRECT_ADDRESS + 2 * (k), 2, F_RW, L_RAM, T_U8, offsetof(dxl_chan_t, ind) + (k), 64, DXL_TABLE_END - 1}
#define ID(k) {DXL_ADDR_INDIRECT_DATA + (k), 1, F_IND, DER, 0, 0}
DXL_STATIC_ASSERT(DXL_INDIRECT_N == 16, the_field_table_lists_16_indirect_entries);

/* In address order. */
static const field_t fields[] DXL_PROGMEM = {
    {DXL_ADDR_MODEL_NUMBER, 2, F_BOARD, DER, 0, 0},
    {DXL_ADDR_MODEL_INFORMATION, 4, F_BOARD, DER, 0, 0},
    {DXL_ADDR_FIRMWARE_VERSION, 1, F_BOARD, DER, 0, 0},
    {DXL_ADDR_ID, 1, F_RW, L_NV, T_U8, offsetof(dxl_chan_nv_t, id), 0, DXL_MAX_ID},
    {DXL_ADDR_BAUD_RATE, 1, F_RW | F_BOARD, L_BOARD, T_U8, offsetof(dxl_board_nv_t, baud), 0, 4}, /* no 3M+ at 16 MHz */
    {DXL_ADDR_RETURN_DELAY, 1, F_RW, L_NV, T_U8, offsetof(dxl_chan_nv_t, return_delay), 0, 254},
    {DXL_ADDR_DRIVE_MODE, 1, F_RW, L_NV, T_U8, offsetof(dxl_chan_nv_t, drive_mode), 0, 5},
    {DXL_ADDR_OPERATING_MODE, 1, F_RW, L_NV, T_U8, offsetof(dxl_chan_nv_t, operating_mode), 3, 3},
    {DXL_ADDR_PULSE_AT_0, 2, F_RW | F_SIGNED, L_NV, T_I16, offsetof(dxl_chan_nv_t, pulse_at_0), -10000, 10000},
    {DXL_ADDR_PULSE_AT_4095, 2, F_RW | F_SIGNED, L_NV, T_I16, offsetof(dxl_chan_nv_t, pulse_at_4095), -10000, 10000},
    {DXL_ADDR_HOMING_OFFSET, 4, F_RW | F_SIGNED, L_NV, T_I32, offsetof(dxl_chan_nv_t, homing_offset), 0, 0},
    {DXL_ADDR_MOVING_THRESHOLD, 4, F_RW, L_NV, T_U16, offsetof(dxl_chan_nv_t, moving_threshold), 0, 1023},
    {DXL_ADDR_TEMPERATURE_LIMIT, 1, F_RW | F_BOARD, L_BOARD, T_U8, offsetof(dxl_board_nv_t, temperature_limit), 0, 100},
    {DXL_ADDR_MAX_VOLTAGE, 2, F_RW | F_BOARD, L_BOARD, T_U8, offsetof(dxl_board_nv_t, max_voltage), 20, 60},
    {DXL_ADDR_MIN_VOLTAGE, 2, F_RW | F_BOARD, L_BOARD, T_U8, offsetof(dxl_board_nv_t, min_voltage), 20, 60},
    {DXL_ADDR_VELOCITY_LIMIT, 4, F_RW, L_NV, T_U16, offsetof(dxl_chan_nv_t, velocity_limit), 0, 1023},
    {DXL_ADDR_MAX_POSITION, 4, F_RW, L_NV, T_U16, offsetof(dxl_chan_nv_t, max_position), 0, 4095},
    {DXL_ADDR_MIN_POSITION, 4, F_RW, L_NV, T_U16, offsetof(dxl_chan_nv_t, min_position), 0, 4095},
    {DXL_ADDR_SHUTDOWN, 1, F_RW, L_NV, T_U8, offsetof(dxl_chan_nv_t, shutdown), 0, 61},
    {DXL_ADDR_TORQUE_ENABLE, 1, F_RW, L_RAM, T_U8, offsetof(dxl_chan_t, torque), 0, 1},
    {DXL_ADDR_LED, 1, F_RW, L_RAM, T_U8, offsetof(dxl_chan_t, led), 0, 1},
    {DXL_ADDR_STATUS_RETURN_LEVEL, 1, F_RW, L_RAM, T_U8, offsetof(dxl_chan_t, srl), 0, 2},
    {DXL_ADDR_REGISTERED, 1, 0, DER, 0, 0},
    {DXL_ADDR_HW_ERROR, 1, 0, L_RAM, T_U8, offsetof(dxl_chan_t, hw_error), 0, 0},
    {DXL_ADDR_BUS_WATCHDOG, 1, F_RW, L_RAM, T_U8, offsetof(dxl_chan_t, watchdog), 0, 127},
    {DXL_ADDR_GOAL_VELOCITY, 4, F_RW | F_SIGNED, L_RAM, T_I16, offsetof(dxl_chan_t, goal_velocity), -1023, 1023},
    {DXL_ADDR_PROFILE_ACCELERATION, 4, F_RW, L_RAM, T_U16, offsetof(dxl_chan_t, profile_acc), 0, 32767},
    {DXL_ADDR_PROFILE_VELOCITY, 4, F_RW, L_RAM, T_U16, offsetof(dxl_chan_t, profile_vel), 0, 32767},
    {DXL_ADDR_GOAL_POSITION, 4, F_RW | F_SIGNED, L_RAM, T_I16, offsetof(dxl_chan_t, goal), 0, 4095},
    {DXL_ADDR_REALTIME_TICK, 2, 0, DER, 0, 0},
    {DXL_ADDR_MOVING, 1, 0, L_RAM, T_U8, offsetof(dxl_chan_t, moving), 0, 0},
    {DXL_ADDR_MOVING_STATUS, 1, 0, L_RAM, T_U8, offsetof(dxl_chan_t, moving_status), 0, 0},
    {DXL_ADDR_PRESENT_VELOCITY, 4, F_SIGNED, L_RAM, T_I16, offsetof(dxl_chan_t, present_vel), 0, 0},
    {DXL_ADDR_PRESENT_POSITION, 4, F_SIGNED, DER, 0, 0},
    {DXL_ADDR_VELOCITY_TRAJECTORY, 4, F_SIGNED, DER, 0, 0},
    {DXL_ADDR_POSITION_TRAJECTORY, 4, F_SIGNED, DER, 0, 0},
    {DXL_ADDR_PRESENT_INPUT_VOLTAGE, 2, F_BOARD, DER, 0, 0},
    {DXL_ADDR_PRESENT_TEMPERATURE, 1, F_BOARD, DER, 0, 0},
    /* Indirect Address 1..16 (168..199), then Indirect Data 1..16 (224..239): a write there goes
     * to the addresses they name (indirect_runs()). */
    IA(0), IA(1), IA(2), IA(3), IA(4), IA(5), IA(6), IA(7),
    IA(8), IA(9), IA(10), IA(11), IA(12), IA(13), IA(14), IA(15),
    ID(0), ID(1), ID(2), ID(3), ID(4), ID(5), ID(6), ID(7),
    ID(8), ID(9), ID(10), ID(11), ID(12), ID(13), ID(14), ID(15),
};
#define NFIELDS ((uint8_t)(sizeof(fields) / sizeof(fields[0])))

static uint8_t f_addr(uint8_t i) { return DXL_PGM_U8(&fields[i].addr); }
static uint8_t f_size(uint8_t i) { return DXL_PGM_U8(&fields[i].size); }
static uint8_t f_flags(uint8_t i) { return DXL_PGM_U8(&fields[i].flags); }

/* Valid write range of field i: the table's, Homing Offset's +-1,044,479 (255 turns), or Goal
 * Position's +-1,048,575 (the XL430's extended range: in position mode a goal beyond Min/Max
 * Position Limit is then a Data Limit Error, as there, not a Data Range Error). */
static int32_t f_min(uint8_t i)
{
    uint8_t a = f_addr(i);
    return a == DXL_ADDR_HOMING_OFFSET ? -1044479L
                                       : (a == DXL_ADDR_GOAL_POSITION ? -1048575L
                                                                      : (int16_t)DXL_PGM_U16((const uint16_t *)&fields[i].min));
}

static int32_t f_max(uint8_t i)
{
    uint8_t a = f_addr(i);
    return a == DXL_ADDR_HOMING_OFFSET ? 1044479L
                                       : (a == DXL_ADDR_GOAL_POSITION ? 1048575L
                                                                      : (int16_t)DXL_PGM_U16((const uint16_t *)&fields[i].max));
}

/* The field starting exactly at addr, or NFIELDS (binary search: fields are in address order). */
static uint8_t field_at(uint8_t addr)
{
    uint8_t lo = 0, hi = NFIELDS;
    while (lo < hi) {
        uint8_t mid = (uint8_t)((lo + hi) >> 1), a = f_addr(mid);
        if (a == addr)
            return mid;
        if (a < addr)
            lo = (uint8_t)(mid + 1u);
        else
            hi = mid;
    }
    return NFIELDS;
}

/* Nonzero if addr lies inside (not at the start of) some field. */
static int inside_field(uint8_t addr)
{
    uint8_t i;
    for (i = 0; i < NFIELDS; i++) {
        uint8_t a = f_addr(i);
        if (a < addr && addr < a + f_size(i))
            return 1;
        if (a > addr)
            break;
    }
    return 0;
}

int32_t dxl_homing_in_effect(const dxl_chan_nv_t *nv)
{
    return (nv->homing_offset >= -1024 && nv->homing_offset <= 1024) ? nv->homing_offset : 0;
}

/* Ticks x 256 -> nearest tick (halves up), in unsigned arithmetic (a right shift of a negative
 * value is implementation-defined in C99); valid for |q8| < 2^30. */
int32_t dxl_q8_round(int32_t q8)
{
    return (int32_t)((uint32_t)((uint32_t)q8 + 0x40000080u) >> 8) - 0x400000l; /* (32-bit wrap: not ul) */
}

/* Ticks x 256 per frame -> 0.229 rev/min: x 50 frames/s x 60 s / (4096 ticks x 0.229 x 256),
 * i.e. divide by 80.04. */
int32_t dxl_q8_per_frame_to_units(int32_t v)
{
    /* x 819 / 65536 = / 80.02 (0.02 % off), no division; |v| < 2^22 keeps it in 32 bits. */
    uint32_t m = (uint32_t)(v < 0 ? -v : v);
    uint32_t r = (m * 819u + 32768u) >> 16;
    return v < 0 ? -(int32_t)r : (int32_t)r;
}

static int any_torque(const dxl_dev_t *d)
{
    uint8_t k;
    for (k = 0; k < d->nch; k++)
        if (d->ch[k].torque)
            return 1;
    return 0;
}

/* Address of a stored field's value. */
DXL_NOINLINE static uint8_t *field_ptr(const dxl_dev_t *d, uint8_t ch, uint8_t i)
{
    uint8_t loc = DXL_PGM_U8(&fields[i].loc), off = DXL_PGM_U8(&fields[i].off);
    uint8_t *base = loc == L_BOARD ? (uint8_t *)&d->nv.board
                                   : (loc == L_NV ? (uint8_t *)&d->nv.ch[ch] : (uint8_t *)&d->ch[ch]);
    return base + off;
}

static int32_t field_get_i(const dxl_dev_t *d, uint8_t ch, uint8_t i)
{
    const dxl_chan_nv_t *nv = &d->nv.ch[ch];
    const dxl_chan_t *c = &d->ch[ch];
    uint8_t loc = DXL_PGM_U8(&fields[i].loc);
    if (loc != L_DERIVED) {
        const uint8_t *p = field_ptr(d, ch, i);
        switch (DXL_PGM_U8(&fields[i].type)) {
        case T_U8: return *p;
        case T_U16: return *(const uint16_t *)(const void *)p;
        case T_I16: return *(const int16_t *)(const void *)p;
        default: return *(const int32_t *)(const void *)p;
        }
    }
    if (f_addr(i) >= DXL_ADDR_INDIRECT_DATA) {
        /* Indirect Data k: the byte at the address Indirect Address k names (its own: 0). */
        uint8_t to = c->ind[f_addr(i) - DXL_ADDR_INDIRECT_DATA];
        dxl_reader_t r;
        if (to >= DXL_ADDR_INDIRECT_ADDRESS)
            return 0;
        dxl_reader_init(&r, d, ch, to);
        return dxl_reader_next(&r);
    }
    switch (f_addr(i)) {
    case DXL_ADDR_MODEL_NUMBER: return d->model_number;
    case DXL_ADDR_FIRMWARE_VERSION: return d->firmware;
    case DXL_ADDR_REGISTERED: return c->reg_len ? 1 : 0;
    case DXL_ADDR_REALTIME_TICK: return (int32_t)((d->now / 1000u) % 32768u);
    case DXL_ADDR_PRESENT_POSITION: return dxl_q8_round(c->est_q8) + dxl_homing_in_effect(nv);
    case DXL_ADDR_VELOCITY_TRAJECTORY: return dxl_q8_per_frame_to_units(c->vel_q8);
    case DXL_ADDR_POSITION_TRAJECTORY: return dxl_q8_round(c->cmd_q8) + dxl_homing_in_effect(nv);
    case DXL_ADDR_PRESENT_INPUT_VOLTAGE: return d->input_voltage;
    case DXL_ADDR_PRESENT_TEMPERATURE: return d->temperature;
    default: return 0; /* Model Information */
    }
}

/* --- reads -------------------------------------------------------------------------------- */

void dxl_reader_init(dxl_reader_t *r, const dxl_dev_t *d, uint8_t ch, uint8_t addr)
{
    uint8_t lo = 0, hi = NFIELDS;
    r->d = d;
    r->ch = ch;
    r->addr = addr;
    r->fstart = 0xFF;
    r->fsize = 0;
    r->value = 0;
    /* First field that does not end at or before addr (binary search). */
    while (lo < hi) {
        uint8_t mid = (uint8_t)((lo + hi) >> 1);
        if (f_addr(mid) + f_size(mid) <= addr)
            lo = (uint8_t)(mid + 1u);
        else
            hi = mid;
    }
    r->fi = lo;
}

uint8_t dxl_reader_next(dxl_reader_t *r)
{
    uint8_t a = r->addr++;
    if (r->fstart == 0xFF || a >= r->fstart + r->fsize) {
        while (r->fi < NFIELDS && f_addr(r->fi) + f_size(r->fi) <= a)
            r->fi++;
        if (r->fi >= NFIELDS || f_addr(r->fi) > a)
            return 0; /* a gap in the table */
        r->fstart = f_addr(r->fi);
        r->fsize = f_size(r->fi);
        r->value = field_get_i(r->d, r->ch, r->fi);
    }
    /* Constant shifts (byte moves on an 8-bit core; a variable 32-bit shift is a loop). */
    switch ((uint8_t)(a - r->fstart)) {
    case 0: return (uint8_t)r->value;
    case 1: return (uint8_t)((uint32_t)r->value >> 8);
    case 2: return (uint8_t)((uint32_t)r->value >> 16);
    default: return (uint8_t)((uint32_t)r->value >> 24);
    }
}

dxl_err_t dxl_table_read(const dxl_dev_t *d, uint8_t ch, uint16_t addr, uint16_t len, uint8_t *out)
{
    dxl_reader_t r;
    uint16_t k;
    if (len == 0 || (uint32_t)addr + len > DXL_TABLE_END)
        return DXL_ERR_ACCESS;
    dxl_reader_init(&r, d, ch, (uint8_t)addr);
    for (k = 0; k < len; k++)
        out[k] = dxl_reader_next(&r);
    return DXL_ERR_NONE;
}

int32_t dxl_table_get(const dxl_dev_t *d, uint8_t ch, uint8_t addr, uint8_t *size)
{
    uint8_t i = field_at(addr);
    if (size)
        *size = i < NFIELDS ? f_size(i) : 0;
    return i < NFIELDS ? field_get_i(d, ch, i) : 0;
}

/* --- writes ------------------------------------------------------------------------------- */

static int32_t decode(const uint8_t *p, uint8_t size, uint8_t is_signed)
{
    /* Little-endian, two's complement when signed; whole bytes, no variable shifts. */
    switch (size) {
    case 1: return is_signed ? (int32_t)(int8_t)p[0] : (int32_t)p[0];
    case 2: {
        uint16_t v = (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
        return is_signed ? (int32_t)(int16_t)v : (int32_t)v;
    }
    default: {
        union {
            uint32_t u;
            uint8_t b[4];
        } x;
        x.u = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
        return (int32_t)x.u;
    }
    }
}

/* Limits that a write may change before the goal it also carries (16 bits, as stored: a smaller
 * frame for check_direct). */
typedef struct {
    uint16_t min_pos, max_pos, vel_limit;
} pending_t;

static dxl_err_t check_value(const dxl_dev_t *d, uint8_t ch, uint8_t i, int32_t v, pending_t *p)
{
    const dxl_chan_t *c = &d->ch[ch];
    uint8_t k, addr = f_addr(i);
    if (v < f_min(i) || v > f_max(i))
        return DXL_ERR_DATA_RANGE;
    switch (addr) {
    case DXL_ADDR_ID:
        for (k = 0; k < d->nch; k++) /* two channels of one board can never share an ID */
            if (k != ch && d->nv.ch[k].id == (uint8_t)v)
                return DXL_ERR_DATA_RANGE;
        break;
    case DXL_ADDR_DRIVE_MODE:
        if (v & 0x02) /* bit 1 is unused */
            return DXL_ERR_DATA_RANGE;
        break;
    case DXL_ADDR_VELOCITY_LIMIT: p->vel_limit = (uint16_t)v; break;
    default:
        if (addr >= DXL_ADDR_INDIRECT_ADDRESS && v > DXL_ADDR_PRESENT_TEMPERATURE &&
            v != DXL_ADDR_INDIRECT_DATA + (addr - DXL_ADDR_INDIRECT_ADDRESS) / 2)
            return DXL_ERR_DATA_RANGE; /* only the RAM area below 147, or its own data byte */
        break;
    case DXL_ADDR_MAX_POSITION: p->max_pos = (uint16_t)v; break;
    case DXL_ADDR_MIN_POSITION: p->min_pos = (uint16_t)v; break;
    case DXL_ADDR_BUS_WATCHDOG:
        if (c->watchdog == 0xFF && v != 0) /* a trip is cleared by writing 0 */
            return DXL_ERR_DATA_RANGE;
        break;
    case DXL_ADDR_GOAL_VELOCITY:
    case DXL_ADDR_GOAL_POSITION:
        if (c->watchdog == 0xFF) /* goals are read-only after a Bus Watchdog trip */
            return DXL_ERR_DATA_RANGE;
        if (addr == DXL_ADDR_GOAL_VELOCITY ? (v < -(int32_t)p->vel_limit || v > (int32_t)p->vel_limit)
                                           : (v < (int32_t)p->min_pos || v > (int32_t)p->max_pos))
            return DXL_ERR_DATA_LIMIT;
        break;
    }
    return DXL_ERR_NONE;
}

/* Check a write to direct fields (below Indirect Data); *first is the field it starts at: an
 * input hint (a Sync Write checks the same range on every channel) used if it matches, else
 * looked up and stored. */
static dxl_err_t check_direct(const dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len,
                              uint8_t *first)
{
    pending_t p;
    uint16_t a, end = (uint16_t)(addr + len);
    const dxl_chan_nv_t *nv = &d->nv.ch[ch];
    uint8_t i = *first;
    if (len == 0 || (uint32_t)addr + len > DXL_TABLE_END)
        return DXL_ERR_ACCESS;
    if (i >= NFIELDS || f_addr(i) != addr)
        *first = i = field_at((uint8_t)addr);
    p.min_pos = nv->min_position;
    p.max_pos = nv->max_position;
    p.vel_limit = nv->velocity_limit;
    for (a = addr; a < end; i++) {
        uint8_t size, flags;
        dxl_err_t err;
        if (i >= NFIELDS || f_addr(i) != a) /* a gap (fields are in address order) */
            return inside_field((uint8_t)a) ? DXL_ERR_DATA_LENGTH : DXL_ERR_ACCESS;
        size = f_size(i);
        flags = f_flags(i);
        if (a + size > end)
            return DXL_ERR_DATA_LENGTH;
        if (!(flags & F_RW)) /* read-only, or Indirect Data after other fields */
            return DXL_ERR_ACCESS;
        if (a < DXL_EEPROM_END && (d->ch[ch].torque || ((flags & F_BOARD) && any_torque(d))))
            return DXL_ERR_ACCESS;
        err = check_value(d, ch, i, decode(data + (a - addr), size, flags & F_SIGNED), &p);
        if (err != DXL_ERR_NONE)
            return err;
        a = (uint16_t)(a + size);
    }
    return DXL_ERR_NONE;
}

static void field_set(dxl_dev_t *d, uint8_t ch, uint8_t i, int32_t v);

/* A checked write to direct fields: all or nothing. */
static dxl_err_t write_direct(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len,
                              uint8_t *hint)
{
    uint16_t a, end = (uint16_t)(addr + len);
    uint8_t i;
    dxl_err_t err = check_direct(d, ch, addr, data, len, hint);
    if (err != DXL_ERR_NONE)
        return err;
    /* Fields are contiguous in the table where a write is valid: walk them from the first. */
    for (a = addr, i = *hint; a < end; i++) {
        uint8_t size = f_size(i);
        field_set(d, ch, i, decode(data + (a - addr), size, f_flags(i) & F_SIGNED));
        a = (uint16_t)(a + size);
    }
    return DXL_ERR_NONE;
}

/* A write to Indirect Data [addr, addr + len): the bytes go to the addresses their Indirect
 * Addresses name, in runs of consecutive addresses (Goal Position through 4 entries naming
 * 116..119 is one 4-byte write there). Checks every run; with apply, then applies them (all or
 * nothing), each run checked again as it is applied. An Indirect Address names a direct field
 * only (or its own data byte, which refuses writes: never other Indirect Data), so a run is a
 * write of direct fields: no recursion, no deeper stack than one direct write. */
static dxl_err_t indirect_runs(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len,
                               int apply)
{
    const uint8_t *ind = d->ch[ch].ind; /* indexed from k only once the range is checked */
    uint16_t i, j, k = (uint16_t)(addr - DXL_ADDR_INDIRECT_DATA);
    int pass;
    if (len == 0 || (uint32_t)addr + len > DXL_TABLE_END)
        return DXL_ERR_ACCESS;
    for (pass = 0; pass <= apply; pass++) {
        for (i = 0; i < len; i = j) {
            uint8_t hint = NFIELDS;
            dxl_err_t err;
            uint8_t to = ind[k + i];
            if (to >= DXL_ADDR_INDIRECT_ADDRESS)
                return DXL_ERR_ACCESS; /* an entry that names nothing (its own byte) */
            for (j = (uint16_t)(i + 1u); j < len && ind[k + j] == (uint8_t)(ind[k + j - 1u] + 1u); j++)
                ;
            err = pass ? write_direct(d, ch, to, data + i, (uint16_t)(j - i), &hint)
                       : check_direct(d, ch, to, data + i, (uint16_t)(j - i), &hint);
            if (err != DXL_ERR_NONE)
                return err;
        }
    }
    return DXL_ERR_NONE;
}

/* Check a write anywhere in the table (*first: as in check_direct; an Indirect Data write leaves
 * it alone). */
static dxl_err_t check(const dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len,
                       uint8_t *first)
{
    if (addr >= DXL_ADDR_INDIRECT_DATA) /* (the check only reads the device) */
        return indirect_runs((dxl_dev_t *)(uintptr_t)d, ch, addr, data, len, 0);
    return check_direct(d, ch, addr, data, len, first);
}

/* Apply one checked field (index i), with its side effects. */
static void field_set(dxl_dev_t *d, uint8_t ch, uint8_t i, int32_t v)
{
    dxl_chan_nv_t *nv = &d->nv.ch[ch];
    dxl_chan_t *c = &d->ch[ch];
    uint8_t *p = field_ptr(d, ch, i), loc = DXL_PGM_U8(&fields[i].loc);
    switch (f_addr(i)) {
    case DXL_ADDR_BAUD_RATE:
        if (d->nv.board.baud != (uint8_t)v)
            d->flags |= DXL_DEV_BAUD_PENDING;
        break;
    case DXL_ADDR_TORQUE_ENABLE:
        if (v && c->shutdown_latched)
            return; /* after a Shutdown only REBOOT re-enables torque (e-Manual Shutdown (63)) */
        if (v && !c->torque)
            /* Time-based: the move from the horn's estimate to the goal takes Profile Velocity ms. */
            c->tb_left_ms = (nv->drive_mode & 0x04) ? c->profile_vel : 0;
        if (!v && c->torque)
            dxl_chan_rest(d, ch);
        /* The pulses (re)start where the horn is believed to be. */
        c->cmd_q8 = c->est_q8;
        c->vel_q8 = 0;
        if (!v) {
            c->present_vel = 0;
            c->moving = 0;
        }
        break;
    case DXL_ADDR_GOAL_POSITION:
        /* Time-based profile (Drive Mode bit 2): each new goal is a move of Profile Velocity ms. */
        c->tb_left_ms = (nv->drive_mode & 0x04) ? c->profile_vel : 0;
        if (c->torque && c->start == DXL_START_WAIT)
            c->start = DXL_START_MOVE; /* the first goal with torque on: the pulses start */
        break;
    default: break;
    }
    if (loc == L_DERIVED)
        return;
    if (loc != L_RAM)
        d->flags |= DXL_DEV_NV_DIRTY;
    switch (DXL_PGM_U8(&fields[i].type)) {
    case T_U8: *p = (uint8_t)v; break;
    case T_U16: *(uint16_t *)(void *)p = (uint16_t)v; break;
    case T_I16: *(int16_t *)(void *)p = (int16_t)v; break;
    default: *(int32_t *)(void *)p = v; break;
    }
}

dxl_err_t dxl_table_check(const dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len)
{
    uint8_t first = NFIELDS;
    return check(d, ch, addr, data, len, &first);
}

dxl_err_t dxl_table_write(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len)
{
    uint8_t hint = NFIELDS;
    return dxl_table_write_hint(d, ch, addr, data, len, &hint);
}

dxl_err_t dxl_table_write_hint(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len,
                               uint8_t *hint)
{
    if (addr < DXL_ADDR_INDIRECT_DATA)
        return write_direct(d, ch, addr, data, len, hint);
    return indirect_runs(d, ch, addr, data, len, 1);
}

int dxl_table_prepare(uint16_t addr, uint16_t len, dxl_prep_t *p)
{
    uint8_t i;
    if (addr < DXL_EEPROM_END || addr == DXL_ADDR_GOAL_VELOCITY || addr >= DXL_ADDR_INDIRECT_ADDRESS)
        return 0;
    i = field_at((uint8_t)addr);
    if (i >= NFIELDS || f_size(i) != len || !(f_flags(i) & F_RW))
        return 0;
    p->i = i;
    p->addr = (uint8_t)addr;
    p->size = (uint8_t)len;
    p->is_signed = (uint8_t)(f_flags(i) & F_SIGNED);
    p->lo = f_min(i); /* (Goal Position's extended range included) */
    p->hi = f_max(i);
    p->off = DXL_PGM_U8(&fields[i].off);
    p->wide = (uint8_t)(DXL_PGM_U8(&fields[i].type) != T_U8);
    return 1;
}

dxl_err_t dxl_table_write_prepared(dxl_dev_t *d, uint8_t ch, const dxl_prep_t *p, const uint8_t *data)
{
    dxl_chan_t *c = &d->ch[ch];
    uint8_t *q = (uint8_t *)c + p->off;
    int32_t v = decode(data, p->size, p->is_signed);
    if (v < p->lo || v > p->hi)
        return DXL_ERR_DATA_RANGE;
    /* The rules of check_value and the side effects of field_set that concern these fields. */
    switch (p->addr) {
    case DXL_ADDR_TORQUE_ENABLE: field_set(d, ch, p->i, v); return DXL_ERR_NONE;
    case DXL_ADDR_GOAL_POSITION: {
        const dxl_chan_nv_t *nv = &d->nv.ch[ch];
        if (c->watchdog == 0xFF)
            return DXL_ERR_DATA_RANGE;
        if (v < (int32_t)nv->min_position || v > (int32_t)nv->max_position)
            return DXL_ERR_DATA_LIMIT;
        c->tb_left_ms = (nv->drive_mode & 0x04) ? c->profile_vel : 0;
        if (c->torque && c->start == DXL_START_WAIT)
            c->start = DXL_START_MOVE;
        break;
    }
    case DXL_ADDR_BUS_WATCHDOG:
        if (c->watchdog == 0xFF && v != 0)
            return DXL_ERR_DATA_RANGE;
        break;
    default: break;
    }
    /* RAM fields this path takes are uint8_t, or 16-bit (the range fits them). */
    if (p->wide)
        *(uint16_t *)(void *)q = (uint16_t)v;
    else
        *q = (uint8_t)v;
    return DXL_ERR_NONE;
}

dxl_err_t dxl_table_reg_write(dxl_dev_t *d, uint8_t ch, uint16_t addr, const uint8_t *data, uint16_t len)
{
    dxl_chan_t *c = &d->ch[ch];
    uint8_t first = NFIELDS;
    dxl_err_t err = check(d, ch, addr, data, len, &first);
    if (err != DXL_ERR_NONE)
        return err;
    if (len > DXL_REG_MAX)
        return DXL_ERR_RESULT_FAIL; /* more than this board can hold for ACTION */
    memcpy(c->reg_data, data, len);
    c->reg_addr = (uint8_t)addr;
    c->reg_len = (uint8_t)len;
    return DXL_ERR_NONE;
}

int dxl_table_poke(dxl_dev_t *d, uint8_t ch, uint8_t addr, uint8_t size, int32_t v)
{
    dxl_chan_nv_t *nv = &d->nv.ch[ch];
    dxl_chan_t *c = &d->ch[ch];
    uint8_t i = field_at(addr);
    if (i >= NFIELDS || f_size(i) != size)
        return 0;
    switch (addr) {
    case DXL_ADDR_MODEL_NUMBER: d->model_number = (uint16_t)v; return 1;
    case DXL_ADDR_FIRMWARE_VERSION: d->firmware = (uint8_t)v; return 1;
    case DXL_ADDR_REGISTERED:
        if (!v)
            c->reg_len = 0;
        return 1;
    case DXL_ADDR_TORQUE_ENABLE:
        c->torque = (uint8_t)(v != 0);
        c->cmd_q8 = c->est_q8;
        return 1;
    case DXL_ADDR_PRESENT_POSITION: c->est_q8 = c->cmd_q8 = (v - dxl_homing_in_effect(nv)) * 256; return 1;
    case DXL_ADDR_POSITION_TRAJECTORY: c->cmd_q8 = (v - dxl_homing_in_effect(nv)) * 256; return 1;
    case DXL_ADDR_PRESENT_INPUT_VOLTAGE: d->input_voltage = (uint16_t)v; return 1;
    case DXL_ADDR_PRESENT_TEMPERATURE: d->temperature = (uint8_t)v; return 1;
    case DXL_ADDR_MODEL_INFORMATION:
    case DXL_ADDR_REALTIME_TICK:
    case DXL_ADDR_VELOCITY_TRAJECTORY: return 0; /* derived, cannot be set */
    default: field_set(d, ch, i, v); return 1;
    }
}

int dxl_table_nv_ok(const dxl_dev_t *d)
{
    uint8_t k, j, i;
    for (k = 0; k < d->nch; k++) {
        for (i = 0; i < NFIELDS; i++) {
            uint8_t loc = DXL_PGM_U8(&fields[i].loc);
            int32_t v;
            if (loc != L_NV && loc != L_BOARD)
                continue;
            v = field_get_i(d, k, i);
            if (v < f_min(i) || v > f_max(i))
                return 0;
        }
        if (d->nv.ch[k].drive_mode & 0x02)
            return 0;
        for (j = 0; j < k; j++)
            if (d->nv.ch[j].id == d->nv.ch[k].id)
                return 0;
    }
    return 1;
}
