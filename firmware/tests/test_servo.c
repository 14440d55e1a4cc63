/* Servo scheduling: pulse map, profiles, slew model, watchdog, supply monitoring. */
#include <stdio.h>
#include <string.h>

#include "bench.h"
#include "check.h"
#include "dxl_device.h"
#include "dxl_table.h"

static dxl_dev_t dev;
static uint32_t now;

static void fresh(uint8_t nch)
{
    now = 0;
    dxl_dev_init(&dev, nch, NULL, now);
}

static dxl_err_t wr(uint8_t ch, uint16_t addr, int32_t v, uint16_t size)
{
    uint8_t b[4];
    uint16_t k;
    for (k = 0; k < size; k++)
        b[k] = (uint8_t)((uint32_t)v >> (8 * k));
    dev.last_instr = now; /* as if the write came in a packet */
    return dxl_table_write(&dev, ch, addr, b, size);
}

/* Torque on, as after the board's first move (the power-up has its own test). */
static dxl_err_t on(uint8_t ch)
{
    dxl_err_t e = wr(ch, 64, 1, 1);
    dev.ch[ch].start = DXL_START_DONE;
    return e;
}

static int32_t get(uint8_t ch, uint8_t addr)
{
    return dxl_table_get(&dev, ch, addr, NULL);
}

static void frames(int n)
{
    while (n--) {
        now += DXL_FRAME_US;
        dev.last_instr = now;
        dxl_dev_frame(&dev, now);
    }
}

/* Goal Position `goal` on channel `ch` (acknowledged), one servo frame, then the pulse is `q3`
 * (1/8 us). A macro, so that a failure names the caller's line. */
#define CHECK_GOAL_PULSE(ch, goal, q3)                                                             \
    do {                                                                                           \
        CHECK_EQ(wr((ch), 116, (goal), 4), DXL_ERR_NONE);                                          \
        frames(1);                                                                                 \
        CHECK_EQ(dxl_dev_pulse_q3(&dev, (ch)), (q3));                                              \
    } while (0)

void test_servo_pulse_map(void)
{
    fresh(2);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 0), 0); /* torque off: no pulse */
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 0), 1500 * 8); /* tick 2048 -> 1500 us */
    CHECK_GOAL_PULSE(0, 1024, 500 * 8); /* no profile: the pulse steps at once */
    CHECK_GOAL_PULSE(0, 3072, 2500 * 8);
    /* Beyond +-90 deg the hard clamp holds the pulse at 500..2500 us. */
    CHECK_GOAL_PULSE(0, 4095, 2500 * 8);
    CHECK_GOAL_PULSE(0, 0, 500 * 8);
    /* Calibration: 1000 us at tick 0, 2000 us at tick 4095 -> tick 2048 = 1500.12 us. */
    CHECK_EQ(wr(1, 14, 1000, 2), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 16, 2000, 2), DXL_ERR_NONE);
    CHECK_EQ(on(1), DXL_ERR_NONE);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 1), 12001); /* 1000*8 + 8000*2048/4095 = 12001.0 */
    CHECK_GOAL_PULSE(1, 4095, 2000 * 8);
    /* Reverse mode (Drive Mode bit 0) mirrors the map. */
    CHECK_EQ(wr(1, 64, 0, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 10, 1, 1), DXL_ERR_NONE);
    CHECK_EQ(on(1), DXL_ERR_NONE);
    CHECK_GOAL_PULSE(1, 4095, 1000 * 8);
    CHECK_GOAL_PULSE(1, 0, 2000 * 8);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 7), 0); /* no such channel */
}

void test_servo_profile_velocity(void)
{
    int k;
    fresh(1);
    /* Profile Velocity 100 x 0.229 rev/min = 1526.5 ticks/s = 30.53 ticks per frame. */
    CHECK_EQ(wr(0, 112, 100, 4), DXL_ERR_NONE);
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 116, 2048 + 610, 4), DXL_ERR_NONE);
    frames(1);
    CHECK_EQ(get(0, 140), 2048 + 31); /* Position Trajectory after one frame */
    CHECK(get(0, 122) == 1);          /* Moving */
    CHECK(get(0, 123) & 0x02);        /* profile ongoing */
    CHECK_EQ(get(0, 136), 100);       /* Velocity Trajectory in 0.229 rev/min */
    for (k = 0; k < 19; k++)
        frames(1);
    CHECK_EQ(get(0, 140), 2048 + 610); /* 20 frames x 30.5 ticks */
    frames(2);
    CHECK_EQ(get(0, 132), 2048 + 610);
    CHECK_EQ(get(0, 122), 0);
    CHECK(get(0, 123) & 0x01); /* in position */
}

void test_servo_profile_trapezoid(void)
{
    int k, n = 0, vmax_frames = 0, accel_ok = 1;
    int32_t last = 2048, v, vprev = 0;
    fresh(1);
    CHECK_EQ(wr(0, 14, 500, 2), DXL_ERR_NONE); /* every tick within 500..2500 us */
    CHECK_EQ(wr(0, 16, 2500, 2), DXL_ERR_NONE);
    /* Acceleration 20 x 214.577 rev/min^2 = 500 Q8 ticks/frame^2 (1.95 ticks/frame^2); ramps of
     * 16 frames and 250 ticks each way, then a cruise at Profile Velocity 100 (8004 Q8/frame). */
    CHECK_EQ(wr(0, 108, 20, 4), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 112, 100, 4), DXL_ERR_NONE);
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 116, 3500, 4), DXL_ERR_NONE);
    for (k = 0; k < 400 && get(0, 140) != 3500; k++) {
        frames(1);
        v = dev.ch[0].vel_q8;
        if (get(0, 140) != 3500 && (v - vprev > 500 || vprev - v > 500))
            accel_ok = 0;
        if (v == 8004)
            vmax_frames++;
        CHECK(get(0, 140) >= last); /* never backwards, never past the goal */
        CHECK(get(0, 140) <= 3500);
        last = get(0, 140);
        vprev = v;
        n++;
    }
    CHECK_EQ(get(0, 140), 3500);
    CHECK(accel_ok);
    CHECK(vmax_frames > 20); /* cruised at Profile Velocity */
    CHECK(n > 55 && n < 75); /* 16 + 30 + 16 frames, give or take the discrete ramp */
}

void test_servo_time_based(void)
{
    int k;
    fresh(1);
    CHECK_EQ(wr(0, 10, 4, 1), DXL_ERR_NONE);    /* time-based profile */
    CHECK_EQ(wr(0, 112, 200, 4), DXL_ERR_NONE); /* each move takes 200 ms = 10 frames */
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 116, 2048 + 1000, 4), DXL_ERR_NONE);
    for (k = 0; k < 9; k++)
        frames(1);
    CHECK(get(0, 140) < 3048);
    CHECK(get(0, 140) > 2048 + 850);
    frames(1);
    CHECK_EQ(get(0, 140), 3048);
    /* Moves are linear: after 5 frames of a new move we are half way. */
    CHECK_EQ(wr(0, 116, 2048, 4), DXL_ERR_NONE);
    for (k = 0; k < 5; k++)
        frames(1);
    CHECK_EQ(get(0, 140), 2548);
}

void test_servo_slew_and_moving(void)
{
    int k;
    fresh(1);
    CHECK_EQ(wr(0, 14, 500, 2), DXL_ERR_NONE); /* every tick within 500..2500 us */
    CHECK_EQ(wr(0, 16, 2500, 2), DXL_ERR_NONE);
    /* Velocity Limit 100 x 0.229 rev/min: the horn moves 30.5 ticks per frame at most. */
    CHECK_EQ(wr(0, 44, 100, 4), DXL_ERR_NONE);
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 116, 2048 + 305, 4), DXL_ERR_NONE);
    frames(1);
    CHECK_EQ(get(0, 140), 2048 + 305); /* the pulse steps (no profile) */
    CHECK_EQ(get(0, 132), 2048 + 31);  /* the horn is estimated to follow at its top speed */
    CHECK_EQ(get(0, 128), 100);        /* Present Velocity = Velocity Limit */
    CHECK_EQ(get(0, 122), 1);
    for (k = 0; k < 9; k++)
        frames(1);
    CHECK_EQ(get(0, 132), 2048 + 305);
    frames(1);
    CHECK_EQ(get(0, 128), 0);
    CHECK_EQ(get(0, 122), 0);
    /* Torque off: no pulse, no motion, the estimate stays. */
    CHECK_EQ(wr(0, 64, 0, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 116, 1000, 4), DXL_ERR_NONE);
    frames(3);
    CHECK_EQ(get(0, 132), 2048 + 305);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 0), 0);
    /* Torque on again: the profile restarts from the estimate and runs to the stored goal. */
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(get(0, 140), 2048 + 305);
    frames(1);
    CHECK_EQ(get(0, 140), 1000);
}

void test_servo_homing_offset(void)
{
    fresh(1);
    CHECK_EQ(wr(0, 20, 100, 4), DXL_ERR_NONE);
    CHECK_EQ(get(0, 132), 2048 + 100); /* Present = actual + offset */
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_GOAL_PULSE(0, 2148, 1500 * 8); /* goal 2148 = actual 2048 */
    CHECK_EQ(wr(0, 64, 0, 1), DXL_ERR_NONE);
    /* Outside +-1024 the offset is stored but ignored (XL430 Position Control Mode). */
    CHECK_EQ(wr(0, 20, -131073, 4), DXL_ERR_NONE);
    CHECK_EQ(get(0, 20), -131073);
    CHECK_EQ(get(0, 132), 2048);
}

void test_watchdog(void)
{
    uint8_t b[4] = {0, 8, 0, 0};
    fresh(2);
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(on(1), DXL_ERR_NONE);
    CHECK_EQ(wr(0, 98, 5, 1), DXL_ERR_NONE); /* 100 ms */
    CHECK_EQ(wr(0, 112, 50, 4), DXL_ERR_NONE);
    /* The host keeps talking: nothing happens. */
    frames(20);
    CHECK_EQ(get(0, 98), 5);
    /* Silence for 100 ms or less: still armed; longer: tripped. */
    now += 100000;
    dxl_dev_frame(&dev, now);
    CHECK_EQ(get(0, 98), 5);
    now += DXL_FRAME_US;
    dxl_dev_frame(&dev, now);
    CHECK_EQ(get(0, 98), 0xFF);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 0), 0); /* released */
    CHECK(dxl_dev_pulse_q3(&dev, 1) != 0);  /* channel without a watchdog keeps its pulse */
    CHECK_EQ(get(0, 112), 0);               /* profile zeroed */
    CHECK_EQ(get(0, 64), 1);
    CHECK_EQ(dxl_table_write(&dev, 0, 116, b, 4), DXL_ERR_DATA_RANGE);
    CHECK_EQ(wr(0, 98, 5, 1), DXL_ERR_DATA_RANGE); /* only 0 clears it */
    CHECK_EQ(wr(0, 98, 0, 1), DXL_ERR_NONE);
    CHECK_EQ(dxl_table_write(&dev, 0, 116, b, 4), DXL_ERR_NONE);
    frames(1);
    CHECK(dxl_dev_pulse_q3(&dev, 0) != 0);
    /* Torque off: the watchdog does not trip. */
    CHECK_EQ(wr(1, 98, 1, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 64, 0, 1), DXL_ERR_NONE);
    now += 1000000;
    dxl_dev_frame(&dev, now);
    CHECK_EQ(get(1, 98), 1);
    /* REBOOT clears it too. */
    CHECK_EQ(wr(0, 98, 1, 1), DXL_ERR_NONE);
    now += 1000000;
    dxl_dev_frame(&dev, now);
    CHECK_EQ(get(0, 98), 0xFF);
    dxl_chan_reboot(&dev, 0);
    CHECK_EQ(get(0, 98), 0);
    CHECK_EQ(get(0, 64), 0);
}

void test_voltage_and_temperature(void)
{
    fresh(3);
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 64, 0, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(2, 63, 0, 1), DXL_ERR_NONE); /* channel 2 does not shut down on voltage */
    CHECK_EQ(on(2), DXL_ERR_NONE);
    dxl_dev_set_input_voltage(&dev, 49);
    CHECK_EQ(get(0, 144), 49);
    CHECK_EQ(get(0, 70), 0);
    /* A sag shorter than the debounce does nothing. */
    dxl_dev_set_input_voltage(&dev, 35);
    dxl_dev_set_input_voltage(&dev, 35);
    dxl_dev_set_input_voltage(&dev, 49);
    CHECK_EQ(get(0, 70), 0);
    dxl_dev_set_input_voltage(&dev, 35);
    dxl_dev_set_input_voltage(&dev, 35);
    dxl_dev_set_input_voltage(&dev, 35);
    CHECK_EQ(get(0, 70), 1);
    CHECK_EQ(get(0, 64), 0); /* shut down */
    CHECK_EQ(get(2, 70), 1);
    CHECK_EQ(get(2, 64), 1); /* reported but kept on */
    dxl_dev_set_input_voltage(&dev, 50);
    CHECK_EQ(get(0, 70), 1); /* latched */
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(get(0, 64), 0); /* only REBOOT re-enables torque */
    dxl_chan_reboot(&dev, 0);
    CHECK_EQ(get(0, 70), 0);
    CHECK_EQ(on(0), DXL_ERR_NONE);
    CHECK_EQ(get(0, 64), 1);
    /* Temperature above the limit: overheating bit, no shutdown by default. */
    dxl_dev_set_temperature(&dev, 81);
    CHECK_EQ(get(0, 146), 81);
    CHECK_EQ(get(0, 70), 4);
    CHECK_EQ(get(0, 64), 1);
}

static uint32_t rng_state = 12345u;
static int32_t rnd(int32_t lo, int32_t hi) /* uniform in [lo, hi] */
{
    rng_state = rng_state * 1103515245u + 12345u;
    return lo + (int32_t)((rng_state >> 8) % (uint32_t)(hi - lo + 1));
}

/* Property: whatever the calibration, limits, Homing Offset, profile and goal stream (goals every
 * frame, as a flood of late packets leaves them), every pulse sent lies inside 500..2500 us and
 * inside what Min/Max Position Limit map to; once the goal holds still, Present Position is the
 * position of the pulse being sent (not the goal, when the goal is out of the pulse's reach). */
void test_servo_clamp_property(void)
{
    int trial;
    for (trial = 0; trial < 400; trial++) {
        int32_t p0 = rnd(-3000, 4000), p1 = rnd(-1000, 6000), h = rnd(-1024, 1024);
        int32_t mn = rnd(0, 4095), mx = rnd(0, 4095), f, goal = 0, lo_us, hi_us;
        int reach;
        int reverse = rnd(0, 1);
        if (mn > mx) {
            int32_t s = mn;
            mn = mx;
            mx = s;
        }
        if (p1 == p0)
            p1 = p0 + 1;
        fresh(1);
        CHECK_EQ(wr(0, 14, p0, 2), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 16, p1, 2), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 20, h, 4), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 48, mx, 4), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 52, mn, 4), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 10, reverse | (rnd(0, 3) == 0 ? 4 : 0), 1), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 44, rnd(50, 1023), 4), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 108, rnd(0, 3) ? rnd(1, 300) : 0, 4), DXL_ERR_NONE);
        CHECK_EQ(wr(0, 112, rnd(0, 3) ? rnd(20, 600) : 0, 4), DXL_ERR_NONE);
        CHECK_EQ(on(0), DXL_ERR_NONE);
        {
            /* the pulses the limits allow, computed here from the map (us at tick t, Homing
             * Offset taken off), with the hard clamp; half a tick of slack for the rounding */
            int32_t a = reverse ? p1 : p0, b = reverse ? p0 : p1;
            double ua = a + (double)(b - a) * (mn - h) / 4095.0, ub = a + (double)(b - a) * (mx - h) / 4095.0;
            double tick_us = (double)(b > a ? b - a : a - b) / 4095.0 / 2.0 + 0.125;
            double l = ua < ub ? ua : ub, u = ua < ub ? ub : ua;
            l = l < 500 ? 500 : l;
            u = u > 2500 ? 2500 : u;
            reach = l <= u;
            if (!reach) /* the limits are out of reach: the nearest end of 500..2500 */
                l = u = (ua + ub) / 2 < 1500 ? 500 : 2500;
            lo_us = (int32_t)((l - tick_us) * 8.0) - 1;
            hi_us = (int32_t)((u + tick_us) * 8.0) + 1;
        }
        for (f = 0; f < 300; f++) {
            uint16_t q;
            if (f < 200 && rnd(0, 2) == 0) {
                goal = rnd(mn, mx);
                (void)wr(0, 116, goal, 4);
            }
            frames(1);
            q = dxl_dev_pulse_q3(&dev, 0);
            CHECK(q >= 500 * 8 && q <= 2500 * 8);
            if (q < lo_us || q > hi_us) {
                printf("     trial %d frame %d: pulse %.3f us outside %.3f..%.3f (p0 %ld p1 %ld h %ld lim %ld..%ld)\n",
                       trial, f, q / 8.0, lo_us / 8.0, hi_us / 8.0, (long)p0, (long)p1, (long)h, (long)mn, (long)mx);
                CHECK(0);
                break;
            }
        }
        for (f = 0; f < 2000 && get(0, 122); f++)
            frames(1);
        {
            /* settled: Present Position is the position of the pulse sent (within a tick) */
            int32_t a = reverse ? p1 : p0, b = reverse ? p0 : p1, pp = get(0, 132) - h;
            double us = a + (double)(b - a) * pp / 4095.0, sent = dxl_dev_pulse_q3(&dev, 0) / 8.0;
            double one = (double)(b > a ? b - a : a - b) / 4095.0 + 0.2;
            if (us < 500)
                us = 500;
            if (us > 2500)
                us = 2500;
            if (reach)
                CHECK(us - sent <= one && sent - us <= one);
            if (!(pp + h >= mn && pp + h <= mx))
                printf("     trial %d: pp %ld h %ld mn %ld mx %ld p0 %ld p1 %ld\n", trial, (long)pp, (long)h, (long)mn, (long)mx, (long)p0, (long)p1);
            CHECK(pp + h >= mn && pp + h <= mx); /* inside the limits, always */
            CHECK_EQ(get(0, 122), 0); /* arrived: not moving, even if the goal is out of reach */
            CHECK_EQ(get(0, 140), get(0, 132));
        }
    }
}

/* Power-up: the horn's position is unknown. No pulse until a goal comes with torque on; the first
 * move starts from the guess and is slow whatever the profile; where the pulses stop is kept in
 * the image and is the next power-up's guess. */
void test_servo_power_up(void)
{
    dxl_nv_t saved;
    int k, vmax = 0;
    fresh(2);
    CHECK_EQ(wr(0, 116, 3000, 4), DXL_ERR_NONE); /* a goal before torque: not the start */
    CHECK_EQ(wr(0, 64, 1, 1), DXL_ERR_NONE);
    frames(5);
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 0), 0); /* torque on, and still no pulse */
    CHECK_EQ(get(0, 132), 2048);
    CHECK_EQ(get(0, 122), 0);
    CHECK_EQ(wr(0, 116, 3000, 4), DXL_ERR_NONE); /* the first goal with torque on */
    CHECK_EQ(dxl_dev_pulse_q3(&dev, 0), 1500 * 8); /* the first pulse: at the guess */
    for (k = 0; k < 400; k++) {
        int32_t v;
        frames(1);
        v = get(0, 128);
        vmax = v > vmax ? v : vmax;
        CHECK(dxl_dev_pulse_q3(&dev, 0) != 0);
        if (!get(0, 122))
            break;
    }
    CHECK_EQ(get(0, 132), 3000);
    CHECK(vmax >= (int)DXL_START_VELOCITY - 1 && vmax <= (int)DXL_START_VELOCITY + 1); /* slow: 5 rev/min */
    CHECK(k > 100); /* 952 ticks at 6.9 ticks per frame */
    CHECK_EQ(dev.ch[0].start, DXL_START_DONE);
    /* the next move is the profile's own (unlimited here: the servo's top speed) */
    CHECK_EQ(wr(0, 116, 2000, 4), DXL_ERR_NONE);
    frames(1);
    CHECK(get(0, 128) < -10 * (int32_t)DXL_START_VELOCITY);
    frames(50);
    /* Torque off keeps where the pulses stopped, for the next power-up. */
    dev.flags = 0;
    CHECK_EQ(wr(0, 64, 0, 1), DXL_ERR_NONE);
    CHECK(dev.flags & DXL_DEV_NV_DIRTY);
    CHECK_EQ(dev.nv.ch[0].rest, 125);
    CHECK_EQ(dev.nv.ch[1].rest, 0); /* never pulsed: nothing learnt */
    saved = dev.nv;
    dxl_dev_init(&dev, 2, &saved, now);
    CHECK_EQ(get(0, 132), 2000);
    CHECK_EQ(get(1, 132), 2048);
    /* A Bus Watchdog trip during the first move ends the slow start (the horn is where the
     * pulses left it), and is remembered too. */
    CHECK_EQ(wr(1, 98, 1, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 64, 1, 1), DXL_ERR_NONE);
    CHECK_EQ(wr(1, 116, 3000, 4), DXL_ERR_NONE);
    frames(1);
    now += 100000; /* the host goes silent */
    dxl_dev_frame(&dev, now);
    CHECK_EQ(get(1, 98), 0xFF);
    CHECK_EQ(dev.ch[1].start, DXL_START_DONE);
    CHECK_EQ(dev.nv.ch[1].rest, 128); /* 2048 + one slow frame, in 16-tick steps */
}
