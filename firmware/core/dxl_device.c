/* Instruction dispatcher and status replies (e-Manual Protocol 2.0, Instruction Details).
 *
 * A packet is handled as soon as its CRC checks; the replies it calls for become a plan that
 * dxl_dev_tx() sends when each one is due:
 *   - a status waits the channel's Return Delay Time (9) after the request (or after the status
 *     before it), and must fit whole in the HAL's TX queue, so a Sync Read's replies stream back
 *     to back while the next one is built;
 *   - in a Sync/Bulk Read, a channel listed after a device of another board first waits for that
 *     device's status packet (or DXL_PEER_TIMEOUT_US of silence: the device is absent);
 *   - a Fast Sync/Bulk Read answer is one packet: the first device sends the header with the whole
 *     length, each device appends its part with the CRC of everything so far; this board folds
 *     another device's part into its CRC as it hears it, and stops if the chain breaks.
 * Behaviour matches the virtual bus of robodance (tests/golden/protocol2.vectors): a packet with
 * a bad CRC is ignored, broadcast READ/WRITE get no status, Status Return Level 0 answers PING
 * only and 1 also the read instructions, an unknown instruction to one ID gets Instruction Error.
 */
#include "dxl_device.h"

#include <stddef.h>
#include <string.h>

#include "dxl_crc.h"
#include "dxl_table.h"

DXL_STATIC_ASSERT(DXL_TABLE_END <= 255u, table_fits_uint8_addresses);
DXL_STATIC_ASSERT(offsetof(dxl_dev_t, nv) == 0, image_first);

#if DXL_EXTRA_INSTRUCTIONS
/* CLEAR option 0x01 and its fixed key (e-Manual Protocol 2.0, Clear). */
static const uint8_t clear_magic[5] DXL_PROGMEM = {0x01, 0x44, 0x58, 0x4C, 0x22};
#endif

static uint16_t u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

/* --- persisted image ---------------------------------------------------------------------- */

DXL_NOINLINE static void chan_nv_defaults(dxl_chan_nv_t *nv, uint8_t id)
{
    memset(nv, 0, sizeof(*nv));
    nv->id = id;
    nv->return_delay = DXL_DEFAULT_RETURN_DELAY;
    nv->drive_mode = 0;
    nv->operating_mode = 3;
    nv->pulse_at_0 = DXL_DEFAULT_PULSE_AT_0;
    nv->pulse_at_4095 = DXL_DEFAULT_PULSE_AT_4095;
    nv->homing_offset = 0;
    nv->moving_threshold = 10; /* XL430 default */
    nv->velocity_limit = DXL_DEFAULT_VELOCITY_LIMIT;
    nv->max_position = 4095;
    nv->min_position = 0;
    nv->shutdown = DXL_DEFAULT_SHUTDOWN;
}

DXL_NOINLINE static void board_nv_defaults(dxl_board_nv_t *b)
{
    b->baud = DXL_DEFAULT_BAUD;
    b->temperature_limit = DXL_DEFAULT_TEMPERATURE_LIMIT;
    b->max_voltage = DXL_DEFAULT_MAX_VOLTAGE;
    b->min_voltage = DXL_DEFAULT_MIN_VOLTAGE;
}

void dxl_nv_defaults(dxl_nv_t *nv, uint8_t nch)
{
    uint8_t k;
    memset(nv, 0, sizeof(*nv));
    board_nv_defaults(&nv->board);
    for (k = 0; k < DXL_MAX_CHANNELS; k++)
        chan_nv_defaults(&nv->ch[k], (uint8_t)(k + 1u));
    (void)nch;
}

/* --- channels ------------------------------------------------------------------------------ */

void dxl_chan_reboot(dxl_dev_t *d, uint8_t ch)
{
    dxl_chan_t *c = &d->ch[ch];
    int32_t est = c->est_q8;
    uint8_t k;
    memset(c, 0, sizeof(*c));
    c->est_q8 = c->cmd_q8 = est;
    c->srl = 2;
    for (k = 0; k < DXL_INDIRECT_N; k++) /* XL430 defaults: each points at its own data byte */
        c->ind[k] = (uint8_t)(DXL_ADDR_INDIRECT_DATA + k);
    /* Goal Position starts at Present Position, so torque-on holds still. */
    c->goal = (int16_t)(dxl_q8_round(est) + dxl_homing_in_effect(&d->nv.ch[ch]));
}

void dxl_chan_rest(dxl_dev_t *d, uint8_t ch)
{
    int32_t t = dxl_q8_round(d->ch[ch].cmd_q8 / 16);
    uint8_t r = (uint8_t)(t < 1 ? 1 : (t > 255 ? 255 : t));
    if (d->ch[ch].start == DXL_START_WAIT)
        return; /* no pulse has gone out since power-up: nothing learnt */
    d->ch[ch].start = DXL_START_DONE; /* the horn is where the pulses left it: known from now on */
    if (d->nv.ch[ch].rest != r) {
        d->nv.ch[ch].rest = r;
        d->flags |= DXL_DEV_NV_DIRTY;
    }
}

int dxl_dev_find(const dxl_dev_t *d, uint8_t id)
{
    uint8_t k;
    for (k = 0; k < d->nch; k++)
        if (d->nv.ch[k].id == id)
            return k;
    return -1;
}

void dxl_dev_init(dxl_dev_t *d, uint8_t nch, const dxl_nv_t *nv, uint32_t now_us)
{
    uint8_t k;
    if (nv && nv != &d->nv)
        d->nv = *nv;
    /* Everything but the image (the first member) starts at zero. */
    memset((uint8_t *)d + sizeof(d->nv), 0, sizeof(*d) - sizeof(d->nv));
    if (nch > DXL_MAX_CHANNELS)
        nch = DXL_MAX_CHANNELS;
    d->nch = nch;
    d->model_number = DXL_MODEL_NUMBER;
    d->firmware = DXL_FIRMWARE_VERSION;
    if (!nv || (DXL_NV_CHECK && !dxl_table_nv_ok(d)))
        dxl_nv_defaults(&d->nv, nch); /* no image, or a corrupt one (an erased EEPROM is all 0xFF) */
    d->byte_timeout = DXL_BYTE_TIMEOUT_US;
    d->now = d->last_instr = d->last_rx = now_us;
    d->input_voltage = 50;
    d->temperature = 25;
    dxl_parser_init(&d->parser, d->rx, sizeof(d->rx));
    for (k = 0; k < nch; k++) {
        /* The horn's position is unknown at power-up. The best guess is where the pulses last
         * stopped (a hobby servo stays put without them), else the middle of its limits; no pulse
         * goes out until a goal comes with torque on, and the move there is slow. */
        const dxl_chan_nv_t *c = &d->nv.ch[k];
        d->ch[k].est_q8 = c->rest ? (int32_t)c->rest * (16 * 256)
                                  : ((int32_t)c->min_position + (int32_t)c->max_position) * 128;
        dxl_chan_reboot(d, (uint8_t)k);
        d->ch[k].start = DXL_START_WAIT;
    }
}

uint8_t dxl_dev_baud(const dxl_dev_t *d)
{
    return d->nv.board.baud;
}

int dxl_dev_busy(const dxl_dev_t *d)
{
    return d->plan.kind != DXL_PLAN_NONE;
}

/* ERR byte of a status from channel ch: the error number plus Alert while a fault is latched. */
DXL_NOINLINE static uint8_t status_err(const dxl_dev_t *d, uint8_t ch, uint8_t err)
{
    return (uint8_t)(err | (d->ch[ch].hw_error ? DXL_ALERT : 0u));
}

/* Status Return Level (68): 0 answers PING only, 1 PING and reads, 2 everything. */
static int answers(const dxl_dev_t *d, uint8_t ch, uint8_t inst)
{
    uint8_t srl = d->ch[ch].srl;
    int is_read = inst == DXL_INST_READ || inst == DXL_INST_SYNC_READ || inst == DXL_INST_FAST_SYNC_READ ||
                  inst == DXL_INST_BULK_READ || inst == DXL_INST_FAST_BULK_READ;
    return inst == DXL_INST_PING || srl >= 2 || (srl == 1 && is_read);
}

/* --- planning ------------------------------------------------------------------------------ */

/* A read address or length as a plan entry holds it: beyond 254 it is invalid whatever it is. */
DXL_NOINLINE static uint8_t sat8(uint16_t v)
{
    return v > 255u ? 255u : (uint8_t)v;
}

static void plan_status(dxl_dev_t *d, uint8_t inst, uint8_t ch, uint8_t err, uint16_t addr, uint16_t len)
{
    dxl_plan_t *p = &d->plan;
    p->kind = DXL_PLAN_STATUS;
    p->inst = inst;
    p->n = 1;
    p->i = 0;
    p->e[0].ch = ch;
    p->e[0].peer = 0xFF;
    p->e[0].addr = sat8(addr);
    p->e[0].len = sat8(len);
    p->e[0].absorb = 0;
    p->err = status_err(d, ch, err);
    p->id = d->nv.ch[ch].id;
    p->phase = 0;
    p->t_ref = d->now;
}

DXL_NOINLINE static void plan_begin(dxl_dev_t *d, uint8_t kind, uint8_t inst)
{
    dxl_plan_t *p = &d->plan;
    p->kind = kind;
    p->inst = inst;
    p->n = 0;
    p->i = 0;
    p->started = 0;
    p->phase = 0;
    p->total = 1; /* FAST: INST byte of the LEN */
    p->crc = 0;
    p->absorbed = 0;
    p->t_ref = d->now;
}

/* Add a listed ID to a read plan. peer tracks the previous listed ID (0xFF before the first);
 * absorb counts a Fast answer's bytes from other devices since this board's last part. */
static void plan_add(dxl_dev_t *d, uint8_t id, uint16_t addr, uint16_t len, uint8_t *peer, uint16_t *absorb)
{
    dxl_plan_t *p = &d->plan;
    int ch = dxl_dev_find(d, id);
    int fast = p->kind == DXL_PLAN_FAST;
    if (fast)
        p->total = (uint16_t)(p->total + len + 4u);
    if (ch < 0 || (!fast && !answers(d, (uint8_t)ch, p->inst))) {
        /* Another device (or a channel that stays silent): the next one of ours waits for it. */
        if (fast)
            *absorb = (uint16_t)(*absorb + (p->n == 0 && *absorb == 0 ? 8u : 0u) + len + 4u);
        *peer = ch < 0 ? id : *peer;
        return;
    }
    if (p->n >= DXL_MAX_CHANNELS)
        return;
    p->e[p->n].ch = (uint8_t)ch;
    p->e[p->n].peer = *peer;
    p->e[p->n].addr = sat8(addr);
    p->e[p->n].len = sat8(len);
    p->e[p->n].absorb = *absorb;
    p->n++;
    *peer = 0xFF;
    *absorb = 0;
}

static void plan_end(dxl_dev_t *d)
{
    if (d->plan.n == 0)
        d->plan.kind = DXL_PLAN_NONE;
}

/* --- instruction handlers ------------------------------------------------------------------- */

static void factory_reset(dxl_dev_t *d, uint8_t ch, uint8_t option)
{
    dxl_chan_nv_t *nv = &d->nv.ch[ch];
    uint8_t id = nv->id, baud = d->nv.board.baud, want = (uint8_t)(ch + 1u);
    int other = dxl_dev_find(d, want);
    chan_nv_defaults(nv, id);
    board_nv_defaults(&d->nv.board);
    /* 0xFF resets the ID too, unless another channel of the board already has the default one. */
    if (option == 0xFF && (other < 0 || other == ch))
        nv->id = want;
    if (option == 0x02)
        d->nv.board.baud = baud;
    if (d->nv.board.baud != baud)
        d->flags |= DXL_DEV_BAUD_PENDING;
    d->flags |= DXL_DEV_NV_DIRTY;
    dxl_chan_reboot(d, ch);
}

/* WRITE, REG_WRITE, ACTION, REBOOT, FACTORY_RESET: one ID (answered) or all (broadcast: not).
 * Out of line: both dispatchers call it. */
DXL_NOINLINE static void do_targets(dxl_dev_t *d, uint8_t inst, uint8_t id, const uint8_t *prm, uint16_t n)
{
    uint8_t k, option = n ? prm[0] : 0xFF, uni = id != DXL_BROADCAST_ID;
    if (inst == DXL_INST_FACTORY_RESET && !uni && option == 0xFF)
        return; /* ignored since firmware 42 (e-Manual, Factory Reset) */
    for (k = 0; k < d->nch; k++) {
        dxl_chan_t *c = &d->ch[k];
        dxl_err_t err;
        if (uni && d->nv.ch[k].id != id)
            continue;
        if (inst == DXL_INST_WRITE || inst == DXL_INST_REG_WRITE) {
            if (n < 3)
                err = DXL_ERR_DATA_LENGTH;
            else if (inst == DXL_INST_WRITE)
                err = dxl_table_write(d, k, u16(prm), prm + 2, (uint16_t)(n - 2u));
            else
                err = dxl_table_reg_write(d, k, u16(prm), prm + 2, (uint16_t)(n - 2u));
        } else if (inst == DXL_INST_ACTION) {
            err = DXL_ERR_INSTRUCTION; /* nothing registered */
            if (c->reg_len) {
                uint8_t len = c->reg_len;
                c->reg_len = 0;
                err = dxl_table_write(d, k, c->reg_addr, c->reg_data, len);
            }
        } else {
            /* REBOOT / FACTORY_RESET: the status goes out first (old ID, old baud). */
            if (uni && answers(d, k, inst))
                plan_status(d, inst, k, DXL_ERR_NONE, 0, 0);
            if (inst == DXL_INST_REBOOT)
                dxl_chan_reboot(d, k);
            else if (!c->torque) /* not while torque is on */
                factory_reset(d, k, option);
            if (uni)
                return;
            continue;
        }
        if (uni) {
            if (answers(d, k, inst))
                plan_status(d, inst, k, err, 0, 0);
            return;
        }
    }
}

/* A Sync Write of one whole RAM field (dxl_table_prepare): the hot path of every control cycle
 * (Goal Position, Torque Enable, profiles, 12 times), the field looked up once. A 12-channel
 * write must be done well before the next packet fills the receive ring (64 bytes = 640 us at
 * 1 Mbps). Out of line, like do_sync_write: its lookup is not on the stack under the general
 * path's deeper one. Returns 0 (nothing done) where the general path is needed. */
DXL_NOINLINE static int sync_write_prepared(dxl_dev_t *d, const uint8_t *prm, uint16_t n)
{
    uint16_t len = u16(prm + 2), k;
    dxl_prep_t prep;
    if (!dxl_table_prepare(u16(prm), len, &prep))
        return 0;
    for (k = 4; (uint32_t)k + 1u + len <= n; k = (uint16_t)(k + 1u + len)) {
        int ch = dxl_dev_find(d, prm[k]);
        if (ch >= 0)
            (void)dxl_table_write_prepared(d, (uint8_t)ch, &prep, prm + k + 1);
    }
    return 1;
}

DXL_NOINLINE static void do_sync_write(dxl_dev_t *d, const uint8_t *prm, uint16_t n)
{
    uint16_t addr, len, k;
    uint8_t hint = 0xFF;
    if (n < 4 || sync_write_prepared(d, prm, n))
        return;
    addr = u16(prm);
    len = u16(prm + 2);
    for (k = 4; (uint32_t)k + 1u + len <= n; k = (uint16_t)(k + 1u + len)) {
        int ch = dxl_dev_find(d, prm[k]);
        if (ch >= 0)
            (void)dxl_table_write_hint(d, (uint8_t)ch, addr, prm + k + 1, len, &hint);
    }
}

#if DXL_EXTRA_INSTRUCTIONS
DXL_NOINLINE static void do_bulk_write(dxl_dev_t *d, const uint8_t *prm, uint16_t n)
{
    uint16_t k = 0;
    while ((uint32_t)k + 5u <= n) {
        uint16_t addr = u16(prm + k + 1), len = u16(prm + k + 3);
        int ch = dxl_dev_find(d, prm[k]);
        if ((uint32_t)k + 5u + len > n)
            break;
        if (ch >= 0)
            (void)dxl_table_write(d, (uint8_t)ch, addr, prm + k + 5, len);
        k = (uint16_t)(k + 5u + len);
    }
}
#endif

DXL_NOINLINE static void do_sync_read(dxl_dev_t *d, uint8_t inst, const uint8_t *prm, uint16_t n)
{
    uint16_t addr, len, k, absorb = 0;
    uint8_t peer = 0xFF;
    if (n < 5)
        return;
    addr = u16(prm);
    len = u16(prm + 2);
    if (inst == DXL_INST_FAST_SYNC_READ && len > DXL_TABLE_END)
        return; /* a Fast part that long cannot be built (zeros or not): no answer */
    plan_begin(d, inst == DXL_INST_FAST_SYNC_READ ? DXL_PLAN_FAST : DXL_PLAN_READS, inst);
    for (k = 4; k < n; k++)
        plan_add(d, prm[k], addr, len, &peer, &absorb);
    plan_end(d);
}

DXL_NOINLINE static void do_bulk_read(dxl_dev_t *d, uint8_t inst, const uint8_t *prm, uint16_t n)
{
    uint16_t k, absorb = 0;
    uint8_t peer = 0xFF;
    if (inst == DXL_INST_FAST_BULK_READ)
        for (k = 0; (uint32_t)k + 5u <= n; k = (uint16_t)(k + 5u))
            if (u16(prm + k + 3) > DXL_TABLE_END)
                return; /* as in do_sync_read */
    plan_begin(d, inst == DXL_INST_FAST_BULK_READ ? DXL_PLAN_FAST : DXL_PLAN_READS, inst);
    for (k = 0; (uint32_t)k + 5u <= n; k = (uint16_t)(k + 5u))
        plan_add(d, prm[k], u16(prm + k + 1), u16(prm + k + 3), &peer, &absorb);
    plan_end(d);
}

/* Broadcast PING: every channel answers, in ID order, back to back (a slow walk over all IDs,
 * but a rare packet; other boards' IDs are unknown here, so nobody is waited for). */
DXL_NOINLINE static void do_broadcast_ping(dxl_dev_t *d, uint8_t inst)
{
    uint8_t peer, i = 0;
    uint16_t absorb = 0;
    plan_begin(d, DXL_PLAN_READS, inst);
    do {
        peer = 0xFF;
        plan_add(d, i, 0, 0, &peer, &absorb);
    } while (++i <= DXL_MAX_ID);
    plan_end(d);
}

/* A broadcast instruction (no status, or one per listed ID): out of line, so the unicast path
 * below, which every reply waits for, stays small (few registers to save). Each instruction's
 * work is out of line too (a jump from here): the locals of one are not on the stack under
 * another's deeper path (`make stack`). */
DXL_NOINLINE static void dispatch_broadcast(dxl_dev_t *d, uint8_t inst, const uint8_t *prm, uint16_t n)
{
    switch (inst) {
    case DXL_INST_PING: do_broadcast_ping(d, inst); return;
    case DXL_INST_WRITE:
    case DXL_INST_REG_WRITE:
    case DXL_INST_ACTION:
    case DXL_INST_FACTORY_RESET:
    case DXL_INST_REBOOT: do_targets(d, inst, DXL_BROADCAST_ID, prm, n); return;
#if DXL_EXTRA_INSTRUCTIONS
    case DXL_INST_BULK_WRITE: do_bulk_write(d, prm, n); return;
    case DXL_INST_FAST_BULK_READ:
#endif
    case DXL_INST_BULK_READ: do_bulk_read(d, inst, prm, n); return;
    case DXL_INST_SYNC_READ:
    case DXL_INST_FAST_SYNC_READ: do_sync_read(d, inst, prm, n); return;
    case DXL_INST_SYNC_WRITE: do_sync_write(d, prm, n); return;
    default: return; /* READ, CLEAR and unknown instructions to all: nobody answers */
    }
}

static void dispatch(dxl_dev_t *d, uint8_t id, uint8_t inst, const uint8_t *prm, uint16_t n)
{
    int ch;
    d->plan.kind = DXL_PLAN_NONE; /* a new instruction ends whatever was still to be answered */
    if (id == DXL_BROADCAST_ID) {
        dispatch_broadcast(d, inst, prm, n);
        return;
    }
    ch = dxl_dev_find(d, id);
    if (ch < 0)
        return; /* another device's: whatever it is, nothing to do here */
    switch (inst) {
    case DXL_INST_PING: plan_status(d, inst, (uint8_t)ch, DXL_ERR_NONE, 0, 0); return;
    case DXL_INST_READ:
        if (!answers(d, (uint8_t)ch, inst))
            return;
        if (n != 4) {
            plan_status(d, inst, (uint8_t)ch, DXL_ERR_DATA_LENGTH, 0, 0);
        } else {
            uint16_t addr = u16(prm), len = u16(prm + 2);
            int bad = len == 0 || (uint32_t)addr + len > DXL_TABLE_END;
            /* An error status still carries the LEN bytes asked for (zeros), as an XL430's does:
             * the SDK's read*ByteTxRx index the data whatever the error. */
            plan_status(d, inst, (uint8_t)ch, bad ? DXL_ERR_ACCESS : DXL_ERR_NONE, addr, len);
        }
        return;
    case DXL_INST_WRITE:
    case DXL_INST_REG_WRITE:
    case DXL_INST_ACTION:
    case DXL_INST_FACTORY_RESET:
    case DXL_INST_REBOOT: do_targets(d, inst, id, prm, n); return;
#if DXL_EXTRA_INSTRUCTIONS
    case DXL_INST_CLEAR:
        if (answers(d, (uint8_t)ch, inst)) {
            /* Option 1 resets multi-turn data; a single-turn hobby servo has none to lose. */
            uint8_t k, ok = n == 5;
            for (k = 0; ok && k < 5; k++)
                ok = prm[k] == DXL_PGM_U8(&clear_magic[k]);
            plan_status(d, inst, (uint8_t)ch,
                        !ok ? DXL_ERR_DATA_RANGE : (d->ch[ch].moving ? DXL_ERR_RESULT_FAIL : DXL_ERR_NONE), 0, 0);
        }
        return;
    case DXL_INST_BULK_WRITE:
    case DXL_INST_FAST_BULK_READ:
#endif
    case DXL_INST_SYNC_READ:
    case DXL_INST_FAST_SYNC_READ:
    case DXL_INST_BULK_READ:
    case DXL_INST_SYNC_WRITE: return; /* only as a broadcast */
    default: plan_status(d, inst, (uint8_t)ch, DXL_ERR_INSTRUCTION, 0, 0); return;
    }
}

/* --- reception ------------------------------------------------------------------------------ */

DXL_NOINLINE void dxl_dev_on_packet(dxl_dev_t *d, uint32_t now_us)
{
    dxl_plan_t *p = &d->plan;
    /* now_us may be later than the time its bytes were fed with (the HAL reads its clock again
     * when a packet completes): the packet ended then, Return Delay Time counts from there. */
    d->now = now_us;
    d->last_rx = now_us;
    if (d->parser.inst == DXL_INST_STATUS) {
        /* Another device's status: the channel waiting for it may go next. */
        if (p->kind == DXL_PLAN_READS && p->i < p->n && p->e[p->i].peer == d->parser.id) {
            p->e[p->i].peer = 0xFF;
            p->t_ref = now_us;
        }
        return;
    }
    d->last_instr = now_us; /* any instruction packet feeds the Bus Watchdog (e-Manual (98)) */
    dispatch(d, d->parser.id, d->parser.inst, d->rx, d->parser.nparam);
}

/* Nonzero while a Fast answer is folding other devices' bytes into its CRC. */
static int absorbing(const dxl_dev_t *d)
{
    const dxl_plan_t *p = &d->plan;
    return p->kind == DXL_PLAN_FAST && p->i < p->n && p->absorbed < p->e[p->i].absorb;
}

int dxl_dev_rx_plain(const dxl_dev_t *d)
{
    return d->plan.kind != DXL_PLAN_FAST;
}

void dxl_dev_rx(dxl_dev_t *d, uint8_t b, uint32_t now_us)
{
    dxl_dev_rx_buf(d, &b, 1, now_us);
}

uint16_t dxl_dev_rx_take(dxl_dev_t *d, const uint8_t *b, uint16_t n, uint32_t now_us, int *packet)
{
    dxl_plan_t *p = &d->plan;
    dxl_parser_t *ps = &d->parser;
    uint16_t left = n;
    *packet = 0;
    /* The HAL reads its clock once per visit to its ring, not per chunk: at the time the parser
     * last saw, nothing is new (and the packet's own, later, time set by dxl_dev_on_packet stays). */
    if (now_us != ps->last_us) {
        d->now = now_us;
        d->last_rx = now_us;
        dxl_parser_tick(ps, now_us, d->byte_timeout);
    }
    while (left) {
        uint8_t c;
        if (p->kind == DXL_PLAN_FAST) {
            if (absorbing(d)) {
                /* A Fast answer: fold the other devices' parts into the CRC this board continues. */
                p->crc = dxl_crc_byte(p->crc, *b);
                p->absorbed++;
            }
        } else if (left > 1 && ps->state == DXL_PARSER_PARAMS) {
            uint16_t k = dxl_parser_params(ps, b, left); /* a run of parameters at once */
            b += k;
            left = (uint16_t)(left - k);
            continue;
        }
        c = *b++;
        left--;
        if (dxl_parser_byte(ps, c) == DXL_PARSE_PACKET) {
            *packet = 1;
            break;
        }
    }
    return (uint16_t)(n - left);
}

void dxl_dev_rx_buf(dxl_dev_t *d, const uint8_t *b, uint16_t n, uint32_t now_us)
{
    while (n) {
        int packet;
        uint16_t k = dxl_dev_rx_take(d, b, n, now_us, &packet);
        b += k;
        n = (uint16_t)(n - k);
        if (packet)
            dxl_dev_on_packet(d, now_us);
    }
}

/* --- transmission --------------------------------------------------------------------------- */

/* The 7 header bytes FF FF FD 00 ID LEN_L LEN_H at ring position k. */
static void put_header(dxl_sink_t *o, uint8_t k, uint8_t id, uint16_t len)
{
    uint8_t *buf = o->buf;
    buf[k++] = 0xFF;
    buf[k++] = 0xFF;
    buf[k++] = 0xFD;
    buf[k++] = 0x00;
    buf[k++] = id;
    buf[k++] = (uint8_t)(len & 0xFF);
    buf[k] = (uint8_t)(len >> 8);
}

/* CRC of ring bytes [from, to), continuing crc; the two CRC bytes are appended at to. Returns the
 * CRC of everything including those two bytes (a Fast answer's next part continues from it). */
static uint16_t put_crc(dxl_sink_t *o, uint8_t from, uint8_t to, uint16_t crc)
{
    uint8_t *buf = o->buf, lo, hi;
    for (; from != to; from++)
        crc = dxl_crc_step(crc, buf[from]);
    lo = (uint8_t)(crc & 0xFF);
    hi = (uint8_t)(crc >> 8);
    buf[to++] = lo;
    buf[to] = hi;
    return dxl_crc_byte(dxl_crc_byte(crc, lo), hi);
}

/* CRC of ring bytes [from, to), continuing crc. */
static uint16_t put_crc_only(const dxl_sink_t *o, uint8_t from, uint8_t to, uint16_t crc)
{
    for (; from != to; from++)
        crc = dxl_crc_step(crc, o->buf[from]);
    return crc;
}

/* Account for a packet written from o->pos to k. */
static uint16_t commit(dxl_sink_t *o, uint8_t k)
{
    uint8_t n = (uint8_t)(k - o->pos);
    o->pos = k;
    o->room = (uint16_t)(o->room - n);
    return n;
}

/* CRC of FF FF FD 00 (every packet starts with it). */
#define CRC_OF_HEADER 0x0E28u

/* Byte stuffing (e-Manual "Processing Order of Transmission"): returns 1 when b completes
 * FF FF FD, so a stuffing FD must follow; run carries the state from byte to byte. */
static uint8_t stuff(uint8_t *run, uint8_t b)
{
    if (b == 0xFF) {
        *run = (*run == 1u || *run == 2u) ? 2u : 1u;
        return 0;
    }
    b = b == 0xFD && *run == 2u;
    *run = 0;
    return b;
}

/* Data byte j of a status: PING's Model Number and Firmware Version, or the table. */
DXL_NOINLINE static uint8_t data_byte(const dxl_dev_t *d, uint8_t inst, dxl_reader_t *r, uint16_t j)
{
    if (d->plan.zero)
        return 0; /* an error status: zeros */
    if (inst != DXL_INST_PING)
        return dxl_reader_next(r);
    return j == 0 ? (uint8_t)(d->model_number & 0xFF) : (j == 1 ? (uint8_t)(d->model_number >> 8) : d->firmware);
}

/* Data bytes of a status for entry e. */
static uint16_t data_len(uint8_t inst, const dxl_entry_t *e)
{
    return inst == DXL_INST_PING ? 3u : e->len;
}

/* A status goes out in steps so its first byte leaves early: the prefix FF FF FD 00 ID (no work
 * at all); then, while the UART sends it, LEN (which counts the stuffing bytes: the data is
 * scanned once for them), INST and ERR; then the data and the CRC. */
static uint16_t status_prefix(dxl_plan_t *p, uint8_t id, dxl_sink_t *o)
{
    if (o->room < 7u)
        return 0;
    put_header(o, o->pos, id, 0); /* 7 bytes, of which LEN is written over by status_head */
    p->phase = 1;
    return commit(o, (uint8_t)(o->pos + 5u));
}

static uint16_t status_head(dxl_dev_t *d, uint8_t id, uint8_t err, const dxl_entry_t *e, dxl_sink_t *o)
{
    dxl_plan_t *p = &d->plan;
    uint8_t *buf = o->buf, run = 0, extra, k = o->pos;
    uint16_t j, n = data_len(p->inst, e), crc, len;
    dxl_reader_t r;
    if (o->room < 5u)
        return 0;
    if (n && p->inst != DXL_INST_PING && !p->zero)
        dxl_reader_init(&r, d, e->ch, e->addr);
    (void)stuff(&run, DXL_INST_STATUS);
    extra = stuff(&run, err);
    for (j = 0; j < n; j++)
        extra = (uint8_t)(extra + stuff(&run, data_byte(d, p->inst, &r, j)));
    len = (uint16_t)(n + extra + 4u);
    buf[k++] = (uint8_t)(len & 0xFF);
    buf[k++] = (uint8_t)(len >> 8);
    buf[k++] = DXL_INST_STATUS;
    buf[k++] = err;
    crc = dxl_crc_step(dxl_crc_step(CRC_OF_HEADER, id), (uint8_t)(len & 0xFF));
    crc = dxl_crc_step(dxl_crc_step(dxl_crc_step(crc, (uint8_t)(len >> 8)), DXL_INST_STATUS), err);
    run = 0;
    (void)stuff(&run, DXL_INST_STATUS);
    if (stuff(&run, err)) {
        buf[k++] = 0xFD;
        crc = dxl_crc_step(crc, 0xFD);
    }
    p->crc = crc;
    p->run = run;
    p->j = 0;
    p->phase = 2;
    return commit(o, k);
}

/* The data and the CRC of a status, as far as the room goes (a long one in parts: phase stays 2
 * until the CRC is out). */
static uint16_t status_tail(dxl_dev_t *d, const dxl_entry_t *e, dxl_sink_t *o)
{
    dxl_plan_t *p = &d->plan;
    uint8_t *buf = o->buf, run = p->run, k = o->pos;
    uint16_t j = p->j, n = data_len(p->inst, e), crc = p->crc, left = o->room;
    dxl_reader_t r;
    if (j < n && p->inst != DXL_INST_PING && !p->zero)
        dxl_reader_init(&r, d, e->ch, (uint8_t)(e->addr + j));
    /* a data byte takes at most 2 (a stuffing byte after it), the CRC 2 */
    for (; j < n && left >= 4u; j++) {
        uint8_t b = data_byte(d, p->inst, &r, j);
        buf[k++] = b;
        left--;
        crc = dxl_crc_step(crc, b);
        if (stuff(&run, b)) {
            buf[k++] = 0xFD;
            left--;
            crc = dxl_crc_byte(crc, 0xFD);
        }
    }
    p->j = (uint8_t)j;
    p->crc = crc;
    p->run = run;
    if (j >= n && left >= 2u) {
        buf[k++] = (uint8_t)(crc & 0xFF);
        buf[k++] = (uint8_t)(crc >> 8);
        p->phase = 0;
    }
    return commit(o, k);
}

/* ERR byte of a read entry. */
static uint8_t read_err(const dxl_dev_t *d, const dxl_entry_t *e, uint8_t inst)
{
    if (inst != DXL_INST_PING && (e->len == 0 || (uint32_t)e->addr + e->len > DXL_TABLE_END))
        return status_err(d, e->ch, DXL_ERR_ACCESS);
    return status_err(d, e->ch, DXL_ERR_NONE);
}

/* Has the bus been quiet for us since the latest of ref, the end of our own sending and the
 * last byte heard? */
DXL_NOINLINE static int quiet_for(const dxl_dev_t *d, uint32_t now, uint32_t ref, int tx_idle, uint32_t idle_since, uint32_t us)
{
    if (!tx_idle)
        return 0;
    if ((int32_t)(idle_since - ref) > 0)
        ref = idle_since;
    if ((int32_t)(d->last_rx - ref) > 0)
        ref = d->last_rx;
    return (uint32_t)(now - ref) >= us;
}

static uint16_t tx_fast(dxl_dev_t *d, uint32_t now, int tx_idle, uint32_t idle_since, dxl_sink_t *o)
{
    dxl_plan_t *p = &d->plan;
    dxl_entry_t *e = &p->e[p->i];
    uint8_t err, *buf = o->buf, k = o->pos;
    uint16_t n, len = e->len;
    int first = !p->started && e->absorb == 0;
    dxl_reader_t r;
    if (p->absorbed < e->absorb) {
        /* Still hearing the devices before us; silence means the chain broke: give up. */
        if (quiet_for(d, now, p->t_ref, tx_idle, idle_since, DXL_PEER_TIMEOUT_US))
            p->kind = DXL_PLAN_NONE;
        return 0;
    }
    if (first && (uint32_t)(now - p->t_ref) < (uint32_t)d->nv.ch[e->ch].return_delay * 2u)
        return 0;
    if ((uint32_t)(first ? 8u : 0u) + 4u + len > o->room)
        return 0;
    if (first) {
        /* The first device announces the whole length (e-Manual, Fast Sync Read example); the
         * header goes out alone so the UART starts while the parts are built. */
        put_header(o, k, DXL_BROADCAST_ID, p->total);
        buf[(uint8_t)(k + 7u)] = DXL_INST_STATUS;
        p->started = 1;
        p->crc = put_crc_only(o, k, (uint8_t)(k + 8u), 0);
        return commit(o, (uint8_t)(k + 8u));
    }
    err = read_err(d, e, p->inst);
    buf[k++] = err;
    buf[k++] = d->nv.ch[e->ch].id;
    /* No byte stuffing in a Fast answer (e-Manual, Fast Sync Read note); a part in error carries
     * zeros so the parts after it stay where the host expects them. */
    if (!(err & 0x7F))
        dxl_reader_init(&r, d, e->ch, (uint8_t)e->addr);
    for (n = 0; n < len; n++)
        buf[k++] = (err & 0x7F) ? 0u : dxl_reader_next(&r);
    p->crc = put_crc(o, o->pos, k, p->crc);
    p->started = 1;
    p->absorbed = 0;
    /* This board does not hear its own part: a status packet the parser may have begun to follow
     * (another device's header) will never complete, so stop following it. */
    dxl_parser_reset(&d->parser);
    if (++p->i >= p->n)
        p->kind = DXL_PLAN_NONE;
    return commit(o, (uint8_t)(k + 2u));
}

uint16_t dxl_dev_tx(dxl_dev_t *d, uint32_t now, int tx_idle, uint32_t idle_since, dxl_sink_t *out)
{
    dxl_plan_t *p = &d->plan;
    dxl_entry_t *e, view;
    uint32_t rdt;
    uint16_t size;
    uint8_t err, id;
    d->now = now;
    if (p->kind == DXL_PLAN_NONE || p->i >= p->n) {
        p->kind = DXL_PLAN_NONE;
        return 0;
    }
    if (p->kind == DXL_PLAN_FAST)
        return tx_fast(d, now, tx_idle, idle_since, out);
    e = &p->e[p->i];
    if (p->kind == DXL_PLAN_STATUS) {
        err = p->err;
        id = p->id;
    } else {
        err = read_err(d, e, p->inst);
        id = d->nv.ch[e->ch].id;
    }
    view = *e;
    /* An error status of a read carries zeros for the bytes asked for (as an XL430's); other
     * statuses were planned with no data. */
    p->zero = (uint8_t)((err & 0x7F) != 0);
    if (p->phase == 0) {
        rdt = (uint32_t)d->nv.ch[e->ch].return_delay * 2u;
        if (e->peer != 0xFF) {
            /* Waiting for the device listed before: its status clears peer (dxl_dev_rx). */
            if (!quiet_for(d, now, p->t_ref, tx_idle, idle_since, DXL_PEER_TIMEOUT_US))
                return 0;
            e->peer = 0xFF; /* absent: go on */
            p->t_ref = now;
            rdt = 0;
        }
        /* Return Delay Time after the request, our previous status, or the peer's status. With
         * 0 the next status is queued at once, so a Sync Read's answers follow each other. */
        if (rdt && !quiet_for(d, now, p->t_ref, tx_idle, idle_since, rdt))
            return 0;
        if (!status_prefix(p, id, out))
            return 0;
        if (p->i == 0)
            return 5; /* the first byte leaves now; the rest is built while it does */
        size = 5;
    } else {
        size = 0;
    }
    /* Later statuses follow one still on the wire: build them whole. */
    if (p->phase == 1) {
        rdt = status_head(d, id, err, &view, out);
        if (!rdt || p->i == 0)
            return (uint16_t)(size + rdt);
        size = (uint16_t)(size + rdt);
    }
    size = (uint16_t)(size + status_tail(d, &view, out));
    if (p->phase != 0)
        return size; /* the rest when there is room */
    p->t_ref = now;
    if (++p->i >= p->n)
        p->kind = DXL_PLAN_NONE;
    return size;
}
