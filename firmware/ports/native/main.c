/*
 * crane_fw_native - the firmware core on a PC: the serial protocol and the
 * radio input on two pseudo-terminals, the tick on a 5 ms real-time timer,
 * the two flash slots in a file. See usage() for the options.
 */
#define _XOPEN_SOURCE 700
#define _DEFAULT_SOURCE

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "fw_device_def.h"
#include "fw_native.h"

static volatile sig_atomic_t g_stop;
static fw_device_t g_dev;
static fw_native_port_t g_np;
static uint8_t *g_flash;
static int g_flash_fd = -1;
static uint32_t g_slot_size = 4096u;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: crane_fw_native [options]\n"
            "  Runs the firmware core: the serial protocol (wire.json) on one pty, XBee API\n"
            "  frames carrying joystick samples on another. Prints, flushed, on stdout:\n"
            "    protocol: /dev/pts/N\n"
            "    radio: /dev/pts/M\n"
            "  then ticks until SIGINT/SIGTERM (or --ticks).\n"
            "options:\n"
            "  --flash FILE     keep the flash slots A/B in FILE (created erased if missing);\n"
            "                   default: a temporary file removed at exit\n"
            "  --api-mode 1|2   XBee API mode of the radio pty (default 2, escaped)\n"
            "  --tick-us US     tick period in microseconds (default %u)\n"
            "  --ticks N        stop after N ticks (default 0: run until a signal)\n"
            "  --fast           do not wait for the real-time timer: run ticks back to back\n"
            "                   (deterministic batch runs; overrun detection is off)\n"
            "  --slot-size B    bytes per flash slot (default 4096)\n"
            "  --help           this text\n"
            "At exit a summary (ticks, counters) goes to stderr.\n",
            (unsigned)WIRE_TICK_DEFAULT_PERIOD_US);
}

static int save_flash(void)
{
    if (g_flash_fd < 0) {
        return 0;
    }
    size_t total = 2u * (size_t)g_slot_size;
    if (pwrite(g_flash_fd, g_flash, total, 0) != (ssize_t)total) {
        return -1;
    }
    return fsync(g_flash_fd);
}

static int (*ram_erase)(void *, unsigned);
static int (*ram_program)(void *, unsigned, uint32_t, const uint8_t *, uint32_t);

static int file_erase(void *ctx, unsigned slot)
{
    int r = ram_erase(ctx, slot);
    if (r == 0 && save_flash() != 0) {
        return -1;
    }
    return r;
}

static int file_program(void *ctx, unsigned slot, uint32_t off, const uint8_t *d, uint32_t len)
{
    int r = ram_program(ctx, slot, off, d, len);
    if (save_flash() != 0) {
        return -1;
    }
    return r;
}

static uint32_t timer_us(void *ctx)
{
    (void)ctx;
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u);
}

static int open_pty(char *name, size_t name_len, int *slave_fd)
{
    int m = posix_openpt(O_RDWR | O_NOCTTY);
    if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0) {
        return -1;
    }
    const char *sn = ptsname(m);
    if (sn == NULL) {
        return -1;
    }
    snprintf(name, name_len, "%s", sn);
    /* Hold the slave open ourselves: the master never sees a hang-up when a
     * client closes, and raw mode is set before any client arrives (no echo). */
    int s = open(name, O_RDWR | O_NOCTTY);
    if (s < 0) {
        return -1;
    }
    struct termios tio;
    if (tcgetattr(s, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(s, TCSANOW, &tio);
    }
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    *slave_fd = s;
    return m;
}

static long parse_long(const char *opt, const char *v, long lo, long hi)
{
    char *end = NULL;
    errno = 0;
    long x = v ? strtol(v, &end, 10) : 0;
    if (v == NULL || *v == '\0' || *end != '\0' || errno != 0 || x < lo || x > hi) {
        fprintf(stderr, "crane_fw_native: %s needs an integer in %ld..%ld, got %s\n", opt, lo, hi, v ? v : "nothing");
        exit(2);
    }
    return x;
}

int main(int argc, char **argv)
{
    const char *flash_path = NULL;
    long api_mode = 2, tick_us = WIRE_TICK_DEFAULT_PERIOD_US, max_ticks = 0;
    int fast = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--flash") == 0 && v) {
            flash_path = v;
            i++;
        } else if (strcmp(a, "--api-mode") == 0) {
            api_mode = parse_long(a, v, 1, 2);
            i++;
        } else if (strcmp(a, "--tick-us") == 0) {
            tick_us = parse_long(a, v, WIRE_TICK_MIN_US, WIRE_TICK_MAX_US);
            i++;
        } else if (strcmp(a, "--ticks") == 0) {
            max_ticks = parse_long(a, v, 0, 0x7FFFFFFF);
            i++;
        } else if (strcmp(a, "--slot-size") == 0) {
            g_slot_size = (uint32_t)parse_long(a, v, FW_TABLE_MAX_BYTES, 1 << 20);
            i++;
        } else if (strcmp(a, "--fast") == 0) {
            fast = 1;
        } else {
            fprintf(stderr, "crane_fw_native: unknown or incomplete option %s\n", a);
            usage(stderr);
            return 2;
        }
    }

    size_t total = 2u * (size_t)g_slot_size;
    g_flash = malloc(total); /* the PC side of the port; the core itself has no heap */
    if (g_flash == NULL) {
        return 1;
    }
    memset(g_flash, 0xFF, total);
    char tmp_path[] = "/tmp/crane_fw_flash_XXXXXX";
    int tmp = 0;
    if (flash_path == NULL) {
        g_flash_fd = mkstemp(tmp_path);
        flash_path = tmp_path;
        tmp = 1;
    } else {
        g_flash_fd = open(flash_path, O_RDWR | O_CREAT, 0644);
    }
    if (g_flash_fd < 0) {
        fprintf(stderr, "crane_fw_native: cannot open flash file %s: %s\n", flash_path, strerror(errno));
        return 1;
    }
    ssize_t got = pread(g_flash_fd, g_flash, total, 0);
    if (got < 0) {
        got = 0;
    }
    if ((size_t)got < total) {
        memset(g_flash + got, 0xFF, total - (size_t)got);
        save_flash();
    }

    fw_native_port_ram(&g_np, g_flash, g_slot_size, (uint32_t)tick_us);
    ram_erase = g_np.port.flash_erase;
    ram_program = g_np.port.flash_program;
    g_np.port.flash_erase = file_erase;
    g_np.port.flash_program = file_program;
    if (!fast) {
        g_np.port.timer_now = timer_us;
        g_np.port.timer_per_tick = (uint32_t)tick_us;
    }
    int init = fw_device_init(&g_dev, &g_np.port);
    fw_device_set_api_mode(&g_dev, (uint8_t)api_mode);

    char pname[128], rname[128];
    int ps = -1, rs = -1;
    int pm = open_pty(pname, sizeof pname, &ps);
    int rm = open_pty(rname, sizeof rname, &rs);
    if (pm < 0 || rm < 0) {
        fprintf(stderr, "crane_fw_native: cannot open ptys: %s\n", strerror(errno));
        return 1;
    }
    printf("protocol: %s\nradio: %s\n", pname, rname);
    fflush(stdout);
    fprintf(stderr, "crane_fw_native: flash %s (init: %d, active slot %u, sequence %u), api mode %ld, tick %ld us%s\n",
            flash_path, init, fw_device_active_slot(&g_dev), fw_device_active_sequence(&g_dev), api_mode, tick_us,
            fast ? ", fast" : "");

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    uint8_t buf[512];
    uint8_t out[1024];
    size_t out_len = 0;
    long ticks = 0;
    while (!g_stop && (max_ticks == 0 || ticks < max_ticks)) {
        ssize_t n;
        while ((n = read(rm, buf, sizeof buf)) > 0) {
            for (ssize_t i = 0; i < n; i++) {
                fw_device_radio_byte(&g_dev, buf[i]);
            }
        }
        while ((n = read(pm, buf, sizeof buf)) > 0) {
            for (ssize_t i = 0; i < n; i++) {
                fw_device_serial_byte(&g_dev, buf[i]);
            }
        }
        fw_device_tick(&g_dev);
        ticks++;
        fw_device_poll(&g_dev);
        for (;;) {
            if (out_len < sizeof out) {
                out_len += fw_device_tx_take(&g_dev, out + out_len, (uint32_t)(sizeof out - out_len));
            }
            if (out_len == 0) {
                break;
            }
            n = write(pm, out, out_len);
            if (n <= 0) {
                if (out_len == sizeof out) {
                    out_len = 0; /* nobody reads the pty: drop, as a UART with no listener */
                }
                break;
            }
            memmove(out, out + n, out_len - (size_t)n);
            out_len -= (size_t)n;
        }
        if (!fast) {
            next.tv_nsec += tick_us * 1000L;
            while (next.tv_nsec >= 1000000000L) {
                next.tv_nsec -= 1000000000L;
                next.tv_sec++;
            }
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR && !g_stop) {
            }
        }
    }
    fprintf(stderr,
            "crane_fw_native: %ld ticks, overruns %u, link losses %u, serial dropped %u, radio dropped %u, "
            "radio samples %u, seq gaps %u, spurious %u\n",
            ticks, fw_device_counter(&g_dev, FW_COUNTER_OVERRUNS), fw_device_counter(&g_dev, FW_COUNTER_LINK_LOSSES),
            fw_device_counter(&g_dev, FW_COUNTER_SERIAL_DROPPED), fw_device_counter(&g_dev, FW_COUNTER_RADIO_DROPPED),
            fw_device_counter(&g_dev, FW_COUNTER_RADIO_SAMPLES), fw_device_counter(&g_dev, FW_COUNTER_RADIO_SEQ_GAPS),
            fw_device_counter(&g_dev, FW_COUNTER_SPURIOUS));
    close(pm);
    close(rm);
    close(ps);
    close(rs);
    close(g_flash_fd);
    if (tmp) {
        unlink(tmp_path);
    }
    free(g_flash);
    return 0;
}
