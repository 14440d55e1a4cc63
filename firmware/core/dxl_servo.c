/* Servo scheduling of one channel, once per 20 ms frame.
 *
 * A hobby servo has no feedback, so the board models what it cannot measure, in two stages:
 *   1. the profile (what the XL430 calls Position Trajectory (140)): the commanded position moves
 *      from where it is to Goal Position (116) within Profile Velocity (112) and Profile
 *      Acceleration (108) (velocity-based: a trapezoid, 0 meaning unlimited), or, with Drive Mode
 *      bit 2 (time-based), linearly over Profile Velocity ms. Its value is the pulse sent.
 *   2. the slew model: the horn follows the pulse at the servo's top speed, Velocity Limit (44).
 *      Its value is Present Position (132); its rate Present Velocity (128); Moving (122) is set
 *      while the profile runs or |Present Velocity| > Moving Threshold (24) (e-Manual Moving (122)).
 * Units: positions are ticks x 256 (Q8), velocities ticks x 256 per frame; 0.229 rev/min is
 * 0.229 * 4096 / 60 * 0.02 = 0.31266 ticks per frame = 80.04 in Q8; 214.577 rev/min^2 is
 * 214.577 * 4096 / 3600 * 0.02^2 * 256 = 25.0 in Q8 per frame^2.
 */
#include "dxl_device.h"
#include "dxl_table.h"

#define VEL_UNIT_Q8(v) ((int32_t)(v) * 80 + (int32_t)(v) / 25) /* 0.229 rev/min -> Q8 ticks/frame */
#define ACC_UNIT_Q8(a) ((int32_t)(a) * 25)                     /* 214.577 rev/min^2 -> Q8/frame^2 */
#define INF_Q8 0x7FFFFFFFL
#define IN_POSITION_Q8 (2 * 256) /* In-Position (Moving Status bit 0) within 2 ticks */

DXL_NOINLINE static int32_t iabs(int32_t v)
{
    return v < 0 ? -v : v;
}

DXL_NOINLINE static int32_t clamp(int32_t v, int32_t lo, int32_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Integer square root (floor) of a 32-bit value. */
static uint32_t isqrt(uint32_t x)
{
    uint32_t r = 0, bit = 1ul << 30;
    while (bit > x)
        bit >>= 2;
    while (bit) {
        if (x >= r + bit) {
            x -= r + bit;
            r = (r >> 1) + bit;
        } else {
            r >>= 1;
        }
        bit >>= 2;
    }
    return r;
}

/* The goal in the board's own ticks (Goal Position is in Present Position's frame). */
static int32_t target_q8(const dxl_dev_t *d, uint8_t ch)
{
    return ((int32_t)d->ch[ch].goal - dxl_homing_in_effect(&d->nv.ch[ch])) * 256;
}

/* The pulse map of a channel: the pulse (us) at tick 0 and at tick 4095, Reverse Mode applied. */
static void pulse_ends(const dxl_chan_nv_t *nv, int32_t *p0, int32_t *p1)
{
    *p0 = nv->pulse_at_0;
    *p1 = nv->pulse_at_4095;
    if (nv->drive_mode & 0x01) { /* Reverse Mode: positions count the other way */
        int32_t s = *p0;
        *p0 = *p1;
        *p1 = s;
    }
}

/* The board ticks a channel's pulse may stand at: Min/Max Position Limit (48/52, in Present
 * Position's frame, so less the Homing Offset), and within them the ticks the pulse map takes to
 * 500..2500 us. */
static int32_t floor_div(int32_t n, int32_t d) /* d > 0 */
{
    int32_t q = n / d;
    return (n % d != 0 && n < 0) ? q - 1 : q;
}

DXL_NOINLINE void dxl_tick_range(const dxl_chan_nv_t *nv, int32_t *lo, int32_t *hi)
{
    int32_t h = dxl_homing_in_effect(nv), p0, p1, ra, rb;
    int32_t a = (int32_t)nv->min_position - h, b = (int32_t)nv->max_position - h;
    pulse_ends(nv, &p0, &p1);
    *lo = a;
    *hi = b;
    if (p1 == p0)
        return; /* every tick gets the same pulse */
    /* the ticks where the map gives 500 and 2500 us, to the nearest tick (|us - p0| x 8190 <
     * 2^31); the pulse's own clamp then takes off the fraction */
    if (p1 > p0) {
        ra = floor_div(((int32_t)DXL_PULSE_MIN_US - p0) * 8190 + (p1 - p0), 2 * (p1 - p0));
        rb = floor_div(((int32_t)DXL_PULSE_MAX_US - p0) * 8190 + (p1 - p0), 2 * (p1 - p0));
    } else {
        ra = floor_div((p0 - (int32_t)DXL_PULSE_MAX_US) * 8190 + (p0 - p1), 2 * (p0 - p1));
        rb = floor_div((p0 - (int32_t)DXL_PULSE_MIN_US) * 8190 + (p0 - p1), 2 * (p0 - p1));
    }
    if (ra > *lo)
        *lo = ra;
    if (rb < *hi)
        *hi = rb;
    if (*lo > *hi) /* the limits lie beyond what 500..2500 us reach: the limit nearest to it
                    * (the pulse then stays at 500 or 2500 us, by its own clamp) */
        *lo = *hi = ra > b ? b : a;
}

/* One frame of the profile: moves c->cmd_q8 towards target (the first move after power-up:
 * velocity-based, at most DXL_START_VELOCITY). */
DXL_NOINLINE static void profile_step(dxl_chan_t *c, const dxl_chan_nv_t *nv, int32_t target)
{
    int32_t err = target - c->cmd_q8;
    int first = c->start == DXL_START_MOVE;
    if ((nv->drive_mode & 0x04) && !first) {
        /* Time-based: reach the target when the move's Profile Velocity ms are up. */
        if (c->tb_left_ms <= DXL_FRAME_US / 1000u || err == 0) {
            c->vel_q8 = err;
            c->tb_left_ms = 0;
        } else {
            /* |err| < 2^21 (4096 ticks in Q8, plus offsets), x 20 ms fits 32 bits */
            uint32_t a = (uint32_t)iabs(err) * (DXL_FRAME_US / 1000u) / c->tb_left_ms;
            c->vel_q8 = err < 0 ? -(int32_t)a : (int32_t)a;
            c->tb_left_ms = (uint16_t)(c->tb_left_ms - DXL_FRAME_US / 1000u);
        }
        c->cmd_q8 += c->vel_q8;
        return;
    }
    {
        int32_t vmax = c->profile_vel ? VEL_UNIT_Q8(c->profile_vel) : INF_Q8;
        if (first && vmax > VEL_UNIT_Q8(DXL_START_VELOCITY))
            vmax = VEL_UNIT_Q8(DXL_START_VELOCITY);
        int32_t amax = c->profile_acc ? ACC_UNIT_Q8(c->profile_acc) : INF_Q8;
        int32_t want;
        if (amax == INF_Q8) {
            want = clamp(err, -vmax, vmax);
        } else {
            /* Fastest speed from which the servo can still stop at the target: sqrt(2 a |err|). */
            uint32_t dist = (uint32_t)iabs(err);
            int32_t lim = vmax;
            /* (2 a |err| overflowing 32 bits means v_stop is far above any speed limit) */
            if (dist <= 0xFFFFFFFFu / (2u * (uint32_t)amax)) {
                int32_t vstop = (int32_t)isqrt(2u * (uint32_t)amax * dist);
                if (vstop < lim)
                    lim = vstop;
            }
            if (iabs(err) < lim)
                lim = iabs(err);
            want = err < 0 ? -lim : lim;
            want = clamp(want, c->vel_q8 - amax, c->vel_q8 + amax);
            /* Never step past the target. */
            if ((err >= 0 && want > err) || (err <= 0 && want < err))
                want = err;
        }
        c->vel_q8 = want;
        c->cmd_q8 += want;
    }
}

void dxl_chan_latch(dxl_dev_t *d, uint8_t ch, uint8_t bits)
{
    dxl_chan_t *c = &d->ch[ch];
    c->hw_error |= bits;
    if (d->nv.ch[ch].shutdown & bits) {
        if (c->torque)
            dxl_chan_rest(d, ch);
        c->shutdown_latched = 1;
        c->torque = 0;
        c->cmd_q8 = c->est_q8;
        c->vel_q8 = 0;
    }
}

void dxl_dev_set_input_voltage(dxl_dev_t *d, uint16_t dv)
{
    uint8_t k;
    d->input_voltage = dv;
    if (dv < d->nv.board.min_voltage || dv > d->nv.board.max_voltage) {
        if (d->volt_bad < DXL_VOLTAGE_DEBOUNCE)
            d->volt_bad++;
        if (d->volt_bad >= DXL_VOLTAGE_DEBOUNCE)
            for (k = 0; k < d->nch; k++)
                dxl_chan_latch(d, k, DXL_HW_INPUT_VOLTAGE);
    } else {
        d->volt_bad = 0;
    }
}

void dxl_dev_set_temperature(dxl_dev_t *d, uint8_t celsius)
{
    uint8_t k;
    d->temperature = celsius;
    if (celsius > d->nv.board.temperature_limit)
        for (k = 0; k < d->nch; k++)
            dxl_chan_latch(d, k, DXL_HW_OVERHEATING);
}

void dxl_dev_frame(dxl_dev_t *d, uint32_t now_us)
{
    uint8_t k;
    for (k = 0; k < d->nch; k++)
        dxl_dev_frame_channel(d, k, now_us);
}

void dxl_dev_frame_channel(dxl_dev_t *d, uint8_t k, uint32_t now_us)
{
    d->now = now_us;
    {
        dxl_chan_t *c = &d->ch[k];
        const dxl_chan_nv_t *nv = &d->nv.ch[k];
        int32_t target, old, step, vlim;
        uint8_t ms = 0;
        /* Bus Watchdog (98): with torque on, no instruction packet for 98 x 20 ms stops the
         * servo; this board releases it (no more pulses) and zeroes the profile, as the XL430. */
        if (c->torque && c->watchdog >= 1 && c->watchdog <= 127 &&
            (uint32_t)(now_us - d->last_instr) > (uint32_t)c->watchdog * DXL_FRAME_US) {
            dxl_chan_rest(d, k);
            c->watchdog = 0xFF;
            c->profile_vel = 0;
            c->profile_acc = 0;
            c->cmd_q8 = c->est_q8;
            c->goal = (int16_t)(dxl_q8_round(c->est_q8) + dxl_homing_in_effect(nv));
        }
        if (!c->torque || c->watchdog == 0xFF || c->start == DXL_START_WAIT) {
            c->vel_q8 = 0;
            c->present_vel = 0;
            c->moving = 0;
            c->moving_status = 0;
            return;
        }
        {
            int32_t lo, hi;
            dxl_tick_range(nv, &lo, &hi);
            /* A goal the pulse cannot reach ends where it can (Moving then ends too); the
             * profile's output never leaves the range, whatever the profile does. */
            target = clamp(target_q8(d, k), lo * 256, hi * 256);
            profile_step(c, nv, target);
            if (c->cmd_q8 < lo * 256 || c->cmd_q8 > hi * 256) {
                c->cmd_q8 = clamp(c->cmd_q8, lo * 256, hi * 256);
                c->vel_q8 = 0;
            }
        }
        /* Slew model: the horn chases the pulse at the servo's top speed. */
        old = c->est_q8;
        step = c->cmd_q8 - c->est_q8;
        vlim = nv->velocity_limit ? VEL_UNIT_Q8(nv->velocity_limit) : INF_Q8;
        c->est_q8 += clamp(step, -vlim, vlim);
        c->present_vel = (int16_t)dxl_q8_per_frame_to_units(c->est_q8 - old);
        if (c->cmd_q8 != target)
            ms |= 0x02; /* profile ongoing */
        else if (c->start == DXL_START_MOVE)
            c->start = DXL_START_DONE; /* the first move is over */
        if (iabs(target - c->est_q8) <= IN_POSITION_Q8)
            ms |= 0x01; /* in position */
        c->moving_status = ms;
        c->moving = (ms & 0x02) || iabs(c->present_vel) > (int32_t)nv->moving_threshold ||
                    c->est_q8 != c->cmd_q8;
    }
}

uint16_t dxl_dev_pulse_q3(const dxl_dev_t *d, uint8_t ch)
{
    const dxl_chan_t *c = &d->ch[ch];
    const dxl_chan_nv_t *nv = &d->nv.ch[ch];
    int32_t t, p0, p1, q;
    if (ch >= d->nch || !c->torque || c->watchdog == 0xFF || c->start == DXL_START_WAIT)
        return 0; /* (after power-up: none until a goal comes with torque on) */
    /* the tick of the profile's output, inside the position limits (always: whatever set it) */
    dxl_tick_range(nv, &p0, &p1);
    t = clamp(dxl_q8_round(c->cmd_q8), p0, p1);
    pulse_ends(nv, &p0, &p1);
    /* Linear map through (0, p0) and (4095, p1), in 1/8 us, rounded; x / 4095 is computed as
     * (x + x / 4096) / 4096 (shifts; exact to the rounding for |x| < 2^31 / 2). */
    {
        int32_t num = (p1 - p0) * 8 * t;
        uint32_t a = (uint32_t)(num < 0 ? -num : num);
        int32_t div = (int32_t)((a + (a >> 12) + 2048u) >> 12);
        q = p0 * 8 + (num < 0 ? -div : div);
    }
    q = clamp(q, DXL_PULSE_MIN_US * 8, DXL_PULSE_MAX_US * 8);
    return (uint16_t)q;
}
