/* rdsim: boots the real RD-PWM12 AVR ELF in libsimavr (1.6) with its UART on a pseudo-terminal,
 * so the official dynamixel_sdk (or robodance) talks to it as to a serial port.
 *
 *   rdsim FIRMWARE.elf --link PATH [--eeprom FILE] [--reset-on-open MS]
 *
 * --reset-on-open MS plays an Arduino whose USB-serial chip resets it when a client opens the
 * port (DTR): every open of the pty (seen with inotify) power-cycles the MCU, and for MS ms the
 * bootloader has the line (the host's bytes are lost, as on a real Uno: about 1000 ms with the
 * old bootloader, 500 ms or more with optiboot).
 * PATH becomes a symlink to the pty slave (unique per run; removed on exit). Lines starting with
 * "RDSIM " on stdout are this harness's (simavr prints its own lines too). Commands on stdin:
 *   pulses          -> "RDSIM pulses w0 ... w11": last pulse width of each channel in us
 *                      (0 when the channel sent no pulse in the last 45 ms), measured on the pins
 *   jitter          -> "RDSIM jitter min0 max0 ... min11 max11" (us, since reset_stats)
 *   stats           -> "RDSIM stats key=value ...": reply latency (us, request's last stop bit to
 *                      the first reply byte, in simulated time), bytes, sim/wall time
 *   vcc MV          -> set the supply the ADC sees (fault injection: brown-out)
 *   temp MV         -> set the temperature sensor output (314 counts = 25 deg C = 338 mV)
 *   reset           -> power-cycle the MCU (RAM lost, EEPROM kept)
 *   reset_stats
 *   stack ADDR      -> "RDSIM stack peak=N low=A": the deepest the stack has reached since boot,
 *                      in bytes below RAMEND (RAM from ADDR, the end of .bss, up to RAMEND is
 *                      painted 0xA5 at every reset; the first unpainted byte above ADDR is
 *                      the lowest the stack went)
 *   opens           -> "RDSIM opens N": client opens of the pty seen (with --reset-on-open)
 *   quit            -> exit (EEPROM saved to --eeprom FILE first)
 * and for debugging: pc (core state), peek ADDR (a data-space byte), watch PC (log when reached,
 * with trace on), trace on|off (PATH.trace: bytes in and out, UCSR0B writes, with cycle counts),
 * profile on|off (PATH.profile: PC histogram every 7 cycles; with RDSIM_PROF_WINDOW=1 in the
 * environment only between a request's end and its reply).
 * The client's baud rate on the pty is compared with the firmware's UART: bytes either way are
 * lost while they differ by more than 3 % (a pty itself would carry them at any setting).
 * Measured pitfalls of simavr 1.6 handled here (../../shared/research/firmware.md): the UART's
 * POLL_SLEEP flag is cleared; uart_pty is not used (fixed link path, its stop hangs): this file
 * owns the pty and exits with _exit(). Simulated time is locked to wall time: every 64 us of
 * simulated time, and at every sleep of the firmware, the harness waits until wall time has
 * caught up (it never runs ahead; RDSIM_FREE=1 in the environment turns that off), and input from
 * the host ends a wait at once. Bytes from the firmware reach the pty at the end of their byte
 * time (simavr hands them over at the UDR0 write).
 */
#define _DEFAULT_SOURCE
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/inotify.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_eeprom.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_irq.h"

#define NCH 12
#define UDR0_ADDR 0xC6
#define UBRR0L_ADDR 0xC4
#define UBRR0H_ADDR 0xC5
#define UCSR0A_ADDR 0xC0
#define UCSR0B_ADDR 0xC1
#define RXEN0_BIT 0x10
#define F_CPU 16000000u
#define SLICE_CYCLES 1024u /* longest uninterrupted sleep: 64 us */
#define TURNAROUND_CYCLES 800u /* 50 us: the earliest a host answers the end of a status */
#define MAXLAT 100000

typedef struct {
    avr_t *avr;
    int master, slave;
    char link[512];
    char eeprom_file[512];
    /* host -> AVR */
    uint8_t inq[65536];
    uint32_t in_head, in_tail;
    int pending;                 /* a byte is in the UART and not yet read by the firmware */
    avr_cycle_count_t push_cycle;
    avr_io_read_t udr_read;      /* simavr's own UDR0 read handler (chained) */
    void *udr_param;
    /* framing of the host's packets, to time replies */
    int fstate, flen_lo;
    uint32_t fleft;
    avr_cycle_count_t req_end;   /* RXC of the last byte of the last instruction packet */
    int awaiting;
    uint32_t *lat;               /* reply latencies, cycles */
    uint32_t nlat;
    uint64_t rx_bytes, tx_bytes, dropped, baud_dropped, stuck;
    uint32_t host_baud;          /* what the client set on the pty (0: unknown) */
    /* AVR -> host, each byte released when its byte time is over */
    uint8_t outq[1024];
    avr_cycle_count_t out_due[1024];
    uint32_t out_head, out_tail;
    int out_timer_on;
    avr_cycle_count_t out_end;   /* end of the last byte sent */
    int free_running;            /* RDSIM_FREE set: no time lock */
    /* pins */
    avr_cycle_count_t rise[NCH];
    uint32_t width[NCH], wmin[NCH], wmax[NCH];
    avr_cycle_count_t last_fall[NCH];
    /* time lock */
    struct timespec wall0;
    avr_cycle_count_t cyc0;
    int woke;
    uint64_t nsleep, sleep_cycles, nrun;
    uint32_t *prof; int profiling;
    FILE *trace;
    unsigned watch_pc[8];
    int nwatch;
    char line[256];
    size_t nline;
    /* --reset-on-open */
    int boot_ms;                 /* 0: off */
    int inotify;
    double boot_until;           /* wall time the bootloader lets go of the line */
    uint32_t opens;
    char slave_name[128];
} sim_t;

static sim_t S;

static double wall_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - S.wall0.tv_sec) + (double)(t.tv_nsec - S.wall0.tv_nsec) * 1e-9;
}

static double sim_s(void)
{
    return (double)(S.avr->cycle - S.cyc0) / (double)F_CPU;
}

/* simavr's UART byte time: 1e6 / (baud / 11) us (it counts a parity bit even when off). */
static avr_cycle_count_t byte_cycles(void)
{
    uint32_t ubrr = S.avr->data[UBRR0L_ADDR] | ((uint32_t)S.avr->data[UBRR0H_ADDR] << 8);
    uint32_t baud = F_CPU / (ubrr + 1u) / ((S.avr->data[UCSR0A_ADDR] & 2u) ? 8u : 16u);
    uint32_t us = 1000000u / (baud / 11u ? baud / 11u : 1u);
    return (avr_cycle_count_t)us * (F_CPU / 1000000u);
}

/* The UART's baud rate as the firmware set it. */
static uint32_t avr_baud(void)
{
    uint32_t ubrr = S.avr->data[UBRR0L_ADDR] | ((uint32_t)S.avr->data[UBRR0H_ADDR] << 8);
    return F_CPU / (ubrr + 1u) / ((S.avr->data[UCSR0A_ADDR] & 2u) ? 8u : 16u);
}

/* The baud rate the client set on its end of the pty (a pty carries bytes at any setting; a
 * real wire does not: bytes at the wrong baud are garbage, modelled here as lost). */
static void read_host_baud(void)
{
    static const struct {
        speed_t code;
        uint32_t baud;
    } map[] = {{B9600, 9600},       {B19200, 19200},     {B38400, 38400},     {B57600, 57600},
               {B115200, 115200},   {B230400, 230400},   {B460800, 460800},   {B500000, 500000},
               {B576000, 576000},   {B921600, 921600},   {B1000000, 1000000}, {B1152000, 1152000},
               {B1500000, 1500000}, {B2000000, 2000000}, {B2500000, 2500000}, {B3000000, 3000000},
               {B3500000, 3500000}, {B4000000, 4000000}};
    struct termios tio;
    size_t k;
    S.host_baud = 0;
    if (tcgetattr(S.slave, &tio) != 0)
        return;
    for (k = 0; k < sizeof(map) / sizeof(map[0]); k++)
        if (cfgetospeed(&tio) == map[k].code)
            S.host_baud = map[k].baud;
}

/* Nonzero when host and firmware disagree on the baud rate by more than 3 %. */
static int baud_mismatch(void)
{
    uint32_t a = avr_baud(), h = S.host_baud;
    if (!h)
        return 0;
    return (h > a ? h - a : a - h) * 100u > a * 3u;
}

/* Follow the host's bytes through Protocol 2.0 framing to know when a packet ends. */
static void frame_byte(uint8_t b, avr_cycle_count_t rxc)
{
    switch (S.fstate) {
    case 0: S.fstate = b == 0xFF ? 1 : 0; break;
    case 1: S.fstate = b == 0xFF ? 2 : 0; break;
    case 2: S.fstate = b == 0xFD ? 3 : (b == 0xFF ? 2 : 0); break;
    case 3: S.fstate = b == 0x00 ? 4 : 0; break;
    case 4: S.fstate = 5; break; /* ID */
    case 5: S.flen_lo = b; S.fstate = 6; break;
    case 6:
        S.fleft = (uint32_t)S.flen_lo | ((uint32_t)b << 8);
        S.fstate = S.fleft ? 7 : 0;
        break;
    default:
        if (--S.fleft == 0) {
            S.fstate = 0;
            S.req_end = rxc;
            S.awaiting = 1;
        }
        break;
    }
}

static avr_cycle_count_t drop_timer(struct avr_t *avr, avr_cycle_count_t when, void *param);

static void push_next(void);

static avr_cycle_count_t retry_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    push_next();
    return 0;
}

static void push_next(void)
{
    uint8_t b;
    avr_irq_t *in;
    if (S.pending || S.in_head == S.in_tail)
        return;
    if (!(S.avr->data[UCSR0B_ADDR] & RXEN0_BIT) && S.avr->cycle < S.out_end + TURNAROUND_CYCLES) {
        /* The host answers the last byte of a status: no real host does within 50 us of its stop
         * bit (USB alone takes 125 us or more), but here the host runs in wall time and the
         * simulation may be behind it by up to a slice. Let the firmware end its turn first. */
        avr_cycle_timer_register(S.avr, S.out_end + TURNAROUND_CYCLES - S.avr->cycle, retry_timer, NULL);
        return;
    }
    b = S.inq[S.in_head & 0xFFFF];
    S.in_head++;
    S.pending = 1;
    S.push_cycle = S.avr->cycle;
    S.rx_bytes++;
    if (!(S.avr->data[UCSR0B_ADDR] & RXEN0_BIT)) {
        /* Receiver off (the firmware is sending, or not started): on a real wire this byte is
         * lost; it still takes its byte time before the next one. */
        S.dropped++;
        if (S.trace)
            fprintf(S.trace, "%llu drop-push %02x\n", (unsigned long long)S.push_cycle, b);
        avr_cycle_timer_register(S.avr, byte_cycles(), drop_timer, (void *)(uintptr_t)S.in_head);
        return;
    }
    /* The UART raises RXC one byte time after a byte enters its empty FIFO. */
    frame_byte(b, S.push_cycle + byte_cycles());
    if (S.trace)
        fprintf(S.trace, "%llu push %02x\n", (unsigned long long)S.push_cycle, b);
    in = avr_io_getirq(S.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_raise_irq(in, b);
}

/* A dropped byte's time is over (param: the input position it was pushed at, so a timer that a
 * newer push has overtaken does nothing). */
static avr_cycle_count_t drop_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    if ((uint32_t)(uintptr_t)param != S.in_head)
        return 0;
    S.pending = 0;
    push_next();
    return 0;
}

/* simavr's UART 0 (its receive FIFO). */
static avr_uart_t *uart0(void)
{
    avr_io_t *io;
    for (io = S.avr->io_port; io; io = io->next)
        if (io->kind && !strcmp(io->kind, "uart") && ((avr_uart_t *)io)->name == '0')
            return (avr_uart_t *)io;
    return NULL;
}

static avr_io_write_t ucsrb_write;
static void *ucsrb_param;
static void ucsrb_hook(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    if (S.trace)
        fprintf(S.trace, "%llu ucsr0b %02x pc=%04x\n", (unsigned long long)avr->cycle, v, (unsigned)avr->pc);
    if ((avr->data[UCSR0B_ADDR] & RXEN0_BIT) && !(v & RXEN0_BIT)) {
        /* The receiver goes off: the hardware flushes its buffer and clears RXC (datasheet
         * 20.6.5, "disabling the receiver"). simavr 1.6 keeps the byte in its FIFO instead, and
         * leaves RXC pending; the receive interrupt then reads UDR with the receiver off, which
         * does not pop the FIFO, and every later byte queues behind the stale one without ever
         * raising RXC: the bus wedges. So flush here, as the hardware does. A byte of the host's
         * that was on its way in is lost, as on a real wire; the next comes after its time. */
        avr_uart_t *u = uart0();
        if (u) {
            u->input.read = u->input.write; /* empty (uart_fifo_reset is only defined inside simavr) */
            avr_clear_interrupt(avr, &u->rxc);
        }
        if (S.pending) {
            S.dropped++;
            if (S.trace)
                fprintf(S.trace, "%llu drop-rxen-off\n", (unsigned long long)avr->cycle);
            avr_cycle_timer_register(avr, byte_cycles(), drop_timer, (void *)(uintptr_t)S.in_head);
        }
    }
    ucsrb_write(avr, addr, v, ucsrb_param);
}

/* Chained UDR0 read: the firmware took the byte, the next one may enter. */
static uint8_t udr_read_hook(struct avr_t *avr, avr_io_addr_t addr, void *param)
{
    uint8_t v = S.udr_read(avr, addr, S.udr_param);
    (void)param;
    if (S.trace)
        fprintf(S.trace, "%llu rd %02x\n", (unsigned long long)avr->cycle, v);
    S.pending = 0;
    push_next();
    return v;
}

/* Hand the bytes whose byte time is over to the host; runs again at the next one's. */
static avr_cycle_count_t out_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)when;
    (void)param;
    while (S.out_head != S.out_tail && S.out_due[S.out_head % sizeof(S.outq)] <= avr->cycle) {
        uint8_t b = S.outq[S.out_head % sizeof(S.outq)];
        S.out_head++;
        if (write(S.master, &b, 1) < 0 && errno != EAGAIN) {
            /* the client may have closed the port: drop */
        }
    }
    if (S.out_head == S.out_tail) {
        S.out_timer_on = 0;
        return 0;
    }
    return S.out_due[S.out_head % sizeof(S.outq)];
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    uint8_t b = (uint8_t)value;
    (void)irq;
    (void)param;
    S.tx_bytes++;
    if (S.trace)
        fprintf(S.trace, "%llu wr %02x\n", (unsigned long long)S.avr->cycle, b);
    if (baud_mismatch()) {
        S.baud_dropped++;
        return;
    }
    if (S.awaiting) {
        S.awaiting = 0;
        if (S.nlat < MAXLAT && S.avr->cycle >= S.req_end)
            S.lat[S.nlat++] = (uint32_t)(S.avr->cycle - S.req_end);
    }
    /* The host sees a byte when its stop bit is out, not when the firmware writes UDR0 (simavr
     * hands it over at once): otherwise a quick host answers the last byte of a status while
     * the firmware is still sending it, with its receiver off. */
    if (S.out_tail - S.out_head < sizeof(S.outq)) {
        S.outq[S.out_tail % sizeof(S.outq)] = b;
        S.out_due[S.out_tail % sizeof(S.outq)] = S.out_end = S.avr->cycle + byte_cycles();
        S.out_tail++;
        if (!S.out_timer_on) {
            S.out_timer_on = 1;
            avr_cycle_timer_register(S.avr, byte_cycles(), out_timer, NULL);
        }
    }
}

static void pin_change(struct avr_irq_t *irq, uint32_t value, void *param)
{
    int ch = (int)(intptr_t)param;
    avr_cycle_count_t now = S.avr->cycle;
    (void)irq;
    if (value) {
        S.rise[ch] = now;
    } else if (S.rise[ch]) {
        uint32_t w = (uint32_t)(now - S.rise[ch]);
        S.width[ch] = w;
        if (!S.wmin[ch] || w < S.wmin[ch])
            S.wmin[ch] = w;
        if (w > S.wmax[ch])
            S.wmax[ch] = w;
        S.last_fall[ch] = now;
    }
}

static avr_cycle_count_t prof_tick(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (!S.profiling)
        return 0;
    if (getenv("RDSIM_PROF_WINDOW") && !(S.awaiting && avr->cycle >= S.req_end))
        return when + 7;
    if (avr->state == cpu_Running)
        S.prof[(avr->pc >> 1) & 0x3FFF]++;
    else
        S.prof[0x3FFF]++;
    return when + 7;
}

/* Wait until wall time reaches simulated time target (s), or the host sends something. */
static void wait_for_wall(double target)
{
    double delay = S.free_running ? 0 : target - wall_s();
    if (delay > 20e-6) {
        struct pollfd fds[2] = {{S.master, POLLIN, 0}, {0, POLLIN, 0}};
        struct timespec ts;
        ts.tv_sec = (time_t)delay;
        ts.tv_nsec = (long)((delay - (double)ts.tv_sec) * 1e9);
        if (ppoll(fds, 2, &ts, NULL) > 0)
            S.woke = 1;
    }
}

/* Every 64 us of simulated time: a busy firmware runs faster than real time in simavr, so hold
 * it back here too, not only when it sleeps (else it runs tens of ms ahead, and then waits that
 * long at its next sleep while the host waits for the bytes it is about to send). */
static avr_cycle_count_t slice(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)param;
    wait_for_wall(sim_s());
    return when + SLICE_CYCLES;
}

/* The firmware sleeps for howLong cycles: wait until wall time reaches the simulated time at the
 * end of it (or until the host sends something). */
static void sleep_cb(avr_t *avr, avr_cycle_count_t howLong)
{
    S.nsleep++;
    S.sleep_cycles += howLong;
    wait_for_wall((double)(avr->cycle + howLong - S.cyc0) / (double)F_CPU);
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return x < y ? -1 : x > y;
}

static void save_eeprom(void)
{
    avr_eeprom_desc_t d;
    static uint8_t buf[1024], blank[1024];
    FILE *f;
    if (!S.eeprom_file[0])
        return;
    /* simavr 1.6's avr_ioctl answers -1 for EEPROM_GET even when its handler copied the data
     * (it reports the last io module's result): tell by the buffer instead, pre-filled with a
     * pattern erased EEPROM (0xFF) or any image is unlikely to match byte for byte. */
    for (size_t k = 0; k < sizeof(buf); k++)
        buf[k] = blank[k] = (uint8_t)(0x5A ^ (k * 7u));
    d.ee = buf;
    d.offset = 0;
    d.size = sizeof(buf);
    (void)avr_ioctl(S.avr, AVR_IOCTL_EEPROM_GET, &d);
    if (memcmp(buf, blank, sizeof(buf)) == 0)
        return;
    f = fopen(S.eeprom_file, "wb");
    if (f) {
        fwrite(buf, 1, sizeof(buf), f);
        fclose(f);
    }
}

static void load_eeprom(void)
{
    avr_eeprom_desc_t d;
    uint8_t buf[1024];
    size_t n;
    FILE *f = S.eeprom_file[0] ? fopen(S.eeprom_file, "rb") : NULL;
    if (!f)
        return;
    n = fread(buf, 1, sizeof(buf), f);
    fclose(f);
    d.ee = buf;
    d.offset = 0;
    d.size = (uint32_t)n;
    avr_ioctl(S.avr, AVR_IOCTL_EEPROM_SET, &d);
}

/* INT0/INT1 (PD2/PD3, servo channels 0 and 1) default to low-level triggering; with the pins low,
 * simavr 1.6 then polls them on every cycle ("strict" level triggering), which cut the simulation
 * to well under real time although the interrupts are never enabled. avr_reset turns it on again. */
static void no_level_polling(void)
{
    avr_extint_set_strict_lvl_trig(S.avr, 0, 0);
    avr_extint_set_strict_lvl_trig(S.avr, 1, 0);
}

static void quit(int code)
{
    save_eeprom();
    unlink(S.link);
    fflush(stdout);
    _exit(code); /* uart threads/joins of simavr parts would hang here otherwise */
}

#define PAINT 0xA5u
/* Paint the RAM above the registers and I/O with PAINT: crt0 then writes .data and clears .bss,
 * and the stack overwrites what it reaches. */
static void paint_ram(void)
{
    memset(S.avr->data + 0x100, PAINT, S.avr->ramend + 1u - 0x100u);
}

static void power_cycle(void)
{
    avr_reset(S.avr); /* drops the cycle timers too */
    paint_ram();
    no_level_polling();
    S.pending = 0;
    S.out_head = S.out_tail; /* a power cut: bytes not yet out are lost */
    S.out_timer_on = 0;
    avr_cycle_timer_register(S.avr, SLICE_CYCLES, slice, NULL);
}

static void command(const char *cmd)
{
    int k;
    if (!strcmp(cmd, "pulses")) {
        avr_cycle_count_t now = S.avr->cycle;
        printf("RDSIM pulses");
        for (k = 0; k < NCH; k++) {
            int fresh = S.last_fall[k] && now - S.last_fall[k] < 45u * (F_CPU / 1000u);
            printf(" %.3f", fresh ? S.width[k] / 16.0 : 0.0);
        }
        printf("\n");
    } else if (!strcmp(cmd, "jitter")) {
        printf("RDSIM jitter");
        for (k = 0; k < NCH; k++)
            printf(" %.3f %.3f", S.wmin[k] / 16.0, S.wmax[k] / 16.0);
        printf("\n");
    } else if (!strcmp(cmd, "stats")) {
        uint32_t *c = malloc(sizeof(uint32_t) * (S.nlat ? S.nlat : 1));
        double p50 = 0, p99 = 0, mx = 0, mn = 0;
        if (S.nlat) {
            memcpy(c, S.lat, sizeof(uint32_t) * S.nlat);
            qsort(c, S.nlat, sizeof(uint32_t), cmp_u32);
            mn = c[0] / 16.0;
            p50 = c[S.nlat / 2] / 16.0;
            p99 = c[(S.nlat * 99) / 100] / 16.0;
            mx = c[S.nlat - 1] / 16.0;
        }
        free(c);
        printf("RDSIM stats replies=%u latency_min_us=%.2f latency_p50_us=%.2f latency_p99_us=%.2f "
               "latency_max_us=%.2f rx_bytes=%llu tx_bytes=%llu sim_s=%.6f wall_s=%.6f byte_us=%.1f sleeps=%llu "
               "sleep_s=%.6f steps=%llu dropped=%llu baud_dropped=%llu stuck=%llu host_baud=%u avr_baud=%u\n",
               S.nlat, mn, p50, p99, mx, (unsigned long long)S.rx_bytes, (unsigned long long)S.tx_bytes, sim_s(),
               wall_s(), (double)byte_cycles() / 16.0, (unsigned long long)S.nsleep, S.sleep_cycles / 16e6,
               (unsigned long long)S.nrun, (unsigned long long)S.dropped, (unsigned long long)S.baud_dropped,
               (unsigned long long)S.stuck, S.host_baud, avr_baud());
    } else if (!strncmp(cmd, "watch ", 6)) {
        if (S.nwatch < 8)
            S.watch_pc[S.nwatch++] = (unsigned)strtoul(cmd + 6, NULL, 0);
        printf("RDSIM ok\n");
    } else if (!strncmp(cmd, "peek ", 5)) {
        unsigned a = (unsigned)strtoul(cmd + 5, NULL, 0);
        printf("RDSIM peek 0x%04x = 0x%02x\n", a, a <= S.avr->ramend ? S.avr->data[a] : 0);
    } else if (!strcmp(cmd, "pc")) {
        printf("RDSIM pc 0x%04x state=%d cycle=%llu sp=0x%04x ucsr0a=%02x ucsr0b=%02x sreg_i=%d pending=%d "
               "queued=%u\n",
               (unsigned)S.avr->pc, S.avr->state, (unsigned long long)S.avr->cycle,
               (unsigned)(S.avr->data[0x5D] | (S.avr->data[0x5E] << 8)), S.avr->data[0xC0], S.avr->data[0xC1],
               S.avr->sreg[7], S.pending, (unsigned)(S.in_tail - S.in_head));
    } else if (!strcmp(cmd, "trace on")) {
        char path[600];
        snprintf(path, sizeof(path), "%s.trace", S.link);
        S.trace = fopen(path, "w");
        printf("RDSIM ok\n");
    } else if (!strcmp(cmd, "trace off")) {
        if (S.trace)
            fclose(S.trace);
        S.trace = NULL;
        printf("RDSIM ok\n");
    } else if (!strcmp(cmd, "profile on")) {
        if (!S.prof)
            S.prof = calloc(0x4000, sizeof(uint32_t));
        memset(S.prof, 0, 0x4000 * sizeof(uint32_t));
        S.profiling = 1;
        avr_cycle_timer_register(S.avr, 7, prof_tick, NULL);
        printf("RDSIM ok\n");
    } else if (!strcmp(cmd, "profile off")) {
        char path[600];
        FILE *f;
        snprintf(path, sizeof(path), "%s.profile", S.link);
        f = fopen(path, "w");
        S.profiling = 0;
        for (k = 0; f && k < 0x4000; k++)
            if (S.prof[k])
                fprintf(f, "%x %u\n", k * 2, S.prof[k]);
        if (f)
            fclose(f);
        printf("RDSIM ok\n");
    } else if (!strcmp(cmd, "reset_stats")) {
        S.nlat = 0;
        memset(S.wmin, 0, sizeof(S.wmin));
        memset(S.wmax, 0, sizeof(S.wmax));
        S.rx_bytes = S.tx_bytes = S.dropped = S.baud_dropped = S.stuck = 0;
        printf("RDSIM ok\n");
    } else if (!strncmp(cmd, "vcc ", 4)) {
        S.avr->vcc = S.avr->avcc = (uint32_t)atoi(cmd + 4);
        printf("RDSIM ok\n");
    } else if (!strncmp(cmd, "temp ", 5)) {
        avr_raise_irq(avr_io_getirq(S.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_TEMP), (uint32_t)atoi(cmd + 5));
        printf("RDSIM ok\n");
    } else if (!strcmp(cmd, "reset")) {
        power_cycle();
        printf("RDSIM ok\n");
    } else if (!strncmp(cmd, "stack ", 6)) {
        uint32_t a = (uint32_t)strtoul(cmd + 6, NULL, 0), top = S.avr->ramend;
        while (a <= top && S.avr->data[a] == PAINT)
            a++;
        printf("RDSIM stack peak=%u low=0x%x\n", top >= a ? top - a + 1u : 0u, a);
    } else if (!strcmp(cmd, "opens")) {
        printf("RDSIM opens %u\n", S.opens);
    } else if (!strcmp(cmd, "quit")) {
        printf("RDSIM bye\n");
        quit(0);
    } else if (cmd[0]) {
        printf("RDSIM error unknown command %s\n", cmd);
    }
    fflush(stdout);
}

static void service(void)
{
    uint8_t buf[512];
    ssize_t n;
    struct pollfd fds[3] = {{S.master, POLLIN, 0}, {0, POLLIN, 0}, {S.inotify, POLLIN, 0}};
    if (poll(fds, S.inotify >= 0 ? 3 : 2, 0) <= 0)
        return;
    if (S.inotify >= 0 && (fds[2].revents & POLLIN)) {
        /* A client opened the port: DTR resets the board, the bootloader has the line. */
        char ev[4096];
        ssize_t m = read(S.inotify, ev, sizeof(ev));
        for (ssize_t off = 0; off + (ssize_t)sizeof(struct inotify_event) <= m;) {
            const struct inotify_event *e = (const struct inotify_event *)(const void *)(ev + off);
            if (e->mask & IN_OPEN) {
                S.opens++;
                power_cycle();
                S.boot_until = wall_s() + S.boot_ms / 1000.0;
            }
            off += (ssize_t)sizeof(struct inotify_event) + e->len;
        }
    }
    if (fds[0].revents & POLLIN) {
        n = read(S.master, buf, sizeof(buf));
        read_host_baud();
        if (S.boot_ms && wall_s() < S.boot_until)
            n = 0; /* the bootloader has the line: lost to the firmware */
        if (baud_mismatch()) {
            S.baud_dropped += n > 0 ? (uint64_t)n : 0u;
            n = 0;
        }
        for (ssize_t k = 0; k < n; k++)
            S.inq[(S.in_tail++) & 0xFFFF] = buf[k];
        push_next();
    }
    if (fds[1].revents & (POLLIN | POLLHUP)) {
        n = read(0, buf, sizeof(buf));
        if (n <= 0)
            quit(0); /* the test that started us is gone */
        for (ssize_t k = 0; k < n; k++) {
            if (buf[k] == '\n') {
                S.line[S.nline] = 0;
                command(S.line);
                S.nline = 0;
            } else if (S.nline + 1 < sizeof(S.line)) {
                S.line[S.nline++] = (char)buf[k];
            }
        }
    }
}

/* Safety net: a byte handed to simavr's UART that has not raised RXC after 50 byte times is
 * stuck there (a simavr state this harness does not know of): say so on stderr, count it, flush
 * simavr's FIFO and go on, as if the byte had been lost on the wire. */
static void unstick(void)
{
    avr_uart_t *u;
    if (!S.pending || S.avr->cycle - S.push_cycle < 50u * byte_cycles() || (S.avr->data[UCSR0A_ADDR] & 0x80u))
        return;
    u = uart0();
    if (u)
        u->input.read = u->input.write;
    S.stuck++;
    fprintf(stderr, "rdsim: a byte stuck in simavr's UART (flushed)\n");
    S.pending = 0;
    push_next();
}

static int open_pty(void)
{
    struct termios tio;
    char *name;
    S.master = posix_openpt(O_RDWR | O_NOCTTY);
    if (S.master < 0 || grantpt(S.master) || unlockpt(S.master) || !(name = ptsname(S.master)))
        return -1;
    /* Keep our own slave fd open and raw: no echo before the client opens it, and no EIO on
     * the master when the client closes. */
    S.slave = open(name, O_RDWR | O_NOCTTY);
    if (S.slave < 0)
        return -1;
    snprintf(S.slave_name, sizeof(S.slave_name), "%s", name);
    S.inotify = -1;
    if (S.boot_ms) { /* watched after our own open: only the client's opens count */
        S.inotify = inotify_init1(IN_NONBLOCK);
        if (S.inotify < 0 || inotify_add_watch(S.inotify, name, IN_OPEN) < 0)
            return -1;
    }
    tcgetattr(S.slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(S.slave, TCSANOW, &tio);
    tcgetattr(S.master, &tio);
    cfmakeraw(&tio);
    tcsetattr(S.master, TCSANOW, &tio);
    fcntl(S.master, F_SETFL, fcntl(S.master, F_GETFL) | O_NONBLOCK);
    unlink(S.link);
    if (symlink(name, S.link) != 0)
        return -1;
    return 0;
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    const char *elf = NULL;
    uint32_t flags = 0;
    int k, io;
    static const char ports[NCH] = {'D', 'D', 'D', 'D', 'D', 'D', 'B', 'B', 'B', 'B', 'C', 'C'};
    static const int bits[NCH] = {2, 3, 4, 5, 6, 7, 0, 1, 2, 3, 0, 1};
    for (k = 1; k < argc; k++) {
        if (!strcmp(argv[k], "--link") && k + 1 < argc)
            snprintf(S.link, sizeof(S.link), "%s", argv[++k]);
        else if (!strcmp(argv[k], "--reset-on-open") && k + 1 < argc)
            S.boot_ms = atoi(argv[++k]);
        else if (!strcmp(argv[k], "--eeprom") && k + 1 < argc)
            snprintf(S.eeprom_file, sizeof(S.eeprom_file), "%s", argv[++k]);
        else
            elf = argv[k];
    }
    if (!elf || !S.link[0]) {
        fprintf(stderr, "usage: rdsim FIRMWARE.elf --link PATH [--eeprom FILE] [--reset-on-open MS]\n");
        return 2;
    }
    signal(SIGPIPE, SIG_IGN);
    prctl(PR_SET_TIMERSLACK, 1UL); /* ns: precise short sleeps (default slack is 50 us) */
    /* A simulation that falls behind wall time looks to the host like a board that stopped answering:
     * its replies come later and later until the host's packet timeouts expire. Running at real time
     * takes 35-45 % of a core (measured), which a loaded 2-core machine (a test run with two workers) does not
     * always leave it, so it asks for a larger share where that is allowed (root or CAP_SYS_NICE). It
     * never takes more than real time needs: it sleeps whenever it has caught up with the wall clock. */
    if (!getenv("RDSIM_FREE") && setpriority(PRIO_PROCESS, 0, -10) != 0)
        errno = 0; /* not permitted: normal priority */
    memset(&fw, 0, sizeof(fw));
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "rdsim: cannot read %s\n", elf);
        return 2;
    }
    S.avr = avr_make_mcu_by_name("atmega328p");
    if (!S.avr)
        return 2;
    avr_init(S.avr);
    fw.frequency = F_CPU;
    fw.vcc = fw.avcc = 5000;
    avr_load_firmware(S.avr, &fw);
    paint_ram();
    S.avr->frequency = F_CPU;
    S.avr->vcc = S.avr->avcc = 5000;
    S.avr->log = LOG_ERROR;
    S.lat = calloc(MAXLAT, sizeof(uint32_t));
    no_level_polling();
    load_eeprom();
    avr_ioctl(S.avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
    avr_ioctl(S.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(S.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out, NULL);
    io = AVR_DATA_TO_IO(UDR0_ADDR);
    S.udr_read = S.avr->io[io].r.c;
    S.udr_param = S.avr->io[io].r.param;
    S.avr->io[io].r.c = udr_read_hook;
    if (getenv("RDSIM_TRACE_UCSRB")) {
        int j = AVR_DATA_TO_IO(UCSR0B_ADDR);
        ucsrb_write = S.avr->io[j].w.c;
        ucsrb_param = S.avr->io[j].w.param;
        S.avr->io[j].w.c = ucsrb_hook;
    }
    for (k = 0; k < NCH; k++)
        avr_irq_register_notify(avr_io_getirq(S.avr, AVR_IOCTL_IOPORT_GETIRQ(ports[k]), bits[k]), pin_change,
                                (void *)(intptr_t)k);
    avr_raise_irq(avr_io_getirq(S.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_TEMP), 338); /* 25 deg C */
    S.avr->sleep = sleep_cb;
    avr_cycle_timer_register(S.avr, SLICE_CYCLES, slice, NULL);
    if (open_pty() != 0) {
        fprintf(stderr, "rdsim: cannot create the pty link %s: %s\n", S.link, strerror(errno));
        return 2;
    }
    /* Run the firmware until its UART receiver is on, so the first byte a client sends is heard. */
    while (!(S.avr->data[UCSR0B_ADDR] & RXEN0_BIT) && S.avr->cycle < 100u * (F_CPU / 1000u))
        avr_run(S.avr);
    clock_gettime(CLOCK_MONOTONIC, &S.wall0);
    S.cyc0 = S.avr->cycle;
    S.free_running = getenv("RDSIM_FREE") != NULL;
    printf("RDSIM ready %s\n", S.link);
    fflush(stdout);
    for (unsigned n = 0;;) {
        int st = avr_run(S.avr);
        S.nrun++;
        if (S.trace && S.nwatch)
            for (int w = 0; w < S.nwatch; w++)
                if (S.avr->pc == S.watch_pc[w])
                    fprintf(S.trace, "%llu pc %04x\n", (unsigned long long)S.avr->cycle, S.watch_pc[w]);
        if (st == cpu_Done || st == cpu_Crashed) {
            printf("RDSIM crashed state=%d\n", st);
            quit(3);
        }
        if (S.woke || ++n >= 256) {
            S.woke = 0;
            n = 0;
            service();
            unstick();
        }
    }
}
