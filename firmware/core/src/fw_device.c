/*
 * fw_device.c - initialisation, the 5 ms tick (the gate and the scattered
 * convolution), input mailboxes, the TX queues and the read-outs.
 *
 * THE GATE AND THE FUTURE-OUTPUT RING (docs/firmware.md "The net", proofs there)
 *
 * Every tick n the input x(n) (last valid sample held, 0 after the link
 * timeout, 0 inside the deadband, 0 while the sample says STOP or lacks
 * ENABLE) goes through the gate, whose output is the accepted input a(n):
 *
 *     x(n) == 0                       a(n) = 0   (a stop: release, STOP, enable
 *                                                 lost, link lost: at once)
 *     x(n) != 0, run of length L      a(n) = x(n) once L >= qualify_ticks (and
 *                                                 ever after in this run), else 0
 *
 * so qualification delays only the start of a move; a run that ends before
 * it is accepted never changes a (spurious, counted). The change
 * dx = a(n) - a(n-1), when nonzero, is scattered forward into the ring F with
 * the taps in force now, exactly (Q30 parts g_k * dx, which sum to dx * 2^15):
 *
 *     F[(n + d_k) mod R] += g_k * dx;  Y += F[n mod R];  F[n mod R] = 0
 *     y(n) = sat(round(Y / 2^15))
 *
 * With one table Y(n) = sum_k g_k a(n - d_k): y is the convolution of the
 * accepted input with the taps, and a held a comes out exactly. A tick with
 * dx == 0 does no tap work; a ramp costs one multiply-add-store per tap.
 * A pending table (or table set), and the table of the set the rope length
 * selects, come into force at the first tick with no part due in F (at rest or
 * at a held speed), so every slot holds parts of one table (docs/firmware.md
 * "Table sets": why not at any tick).
 * States: SHAPE a != 0; DRAIN a == 0 with parts still due (or dropped by an
 * immediate stop); QUALIFY nothing accepted, nothing due, output 0.
 */
#include <stddef.h>
#include <string.h>

#include "fw_internal.h"

size_t fw_device_size(void) { return sizeof(fw_device_t); }

/* ---------------- init ---------------- */

static void use_table(fw_device_t *dev, unsigned idx, const uint8_t *img, uint32_t len, uint8_t slot)
{
    memcpy(dev->image[idx], img, len);
    dev->image_len[idx] = (uint16_t)len;
    fw_table_parse(&dev->taps[idx], dev->image[idx]);
    dev->slot_of[idx] = slot;
}

/* The clock of a port without timer_now: 0 (never called: see fw_device_init). */
static uint32_t clock_none(void *ctx)
{
    (void)ctx;
    return 0u;
}

int fw_device_init(fw_device_t *dev, const fw_port_t *port)
{
    if (dev == NULL) {
        return WIRE_ERR_BAD_REQUEST;
    }
    memset(dev, 0, sizeof *dev);
    if (port != NULL) {
        dev->port = *port;
    }
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        int32_t *ring = dev->port.rings[i];
#ifdef CRANE_RINGS_EXTERNAL
        if (ring == NULL) {
            return WIRE_ERR_BAD_REQUEST; /* no ring: the device stays uninitialised, its tick does nothing */
        }
#else
        if (ring == NULL) {
            ring = dev->ring[i];
        }
#endif
        memset(ring, 0, sizeof(int32_t) * CRANE_RING_TICKS);
        dev->axis[i].fut = ring;
        dev->axis[i].state = WIRE_STATE_QUALIFY;
    }
    dev->timed = (uint8_t)((dev->port.timer_counter != NULL || dev->port.timer_now != NULL) && dev->port.timer_per_tick != 0u);
    if (dev->port.timer_now == NULL) {
        /* Never called: untimed, or the counter is read instead (tick_clock). The stand-in makes
         * the tick's clock read a valid call for any state, which Eva can check: it cannot relate
         * timed to the two pointers. */
        dev->port.timer_now = clock_none;
    }
    dev->late_after = UINT32_MAX; /* no start kept yet: the first tick is never late */
    dev->tick_us = dev->port.tick_us ? dev->port.tick_us : WIRE_TICK_DEFAULT_PERIOD_US;
    dev->port.tick_us = dev->tick_us;

    uint8_t *def = dev->image[1]; /* scratch for the default image */
    uint16_t dlen = fw_table_default(def, dev->tick_us);
    use_table(dev, 0u, def, dlen, FW_SLOT_NONE);
    memset(dev->image[1], 0, sizeof dev->image[1]);
    dev->slot_of[1] = FW_SLOT_NONE;

    int result = WIRE_ERR_FLASH_ERROR;
    int best = -1;
    const uint8_t *best_img = NULL; /* slot best's view, as read and validated (never read again) */
    uint32_t best_seq = 0u;
    uint32_t best_len = 0u;
    if (dev->port.flash_read != NULL) {
        for (unsigned s = 0; s < 2u; s++) {
            const uint8_t *p = dev->port.flash_read(dev->port.ctx, s);
            uint32_t avail = dev->port.slot_size < FW_TABLE_MAX_BYTES ? dev->port.slot_size : FW_TABLE_MAX_BYTES;
            if (p == NULL) {
                continue;
            }
            uint32_t len = fw_table_claimed_len(p, avail);
            int err = fw_table_validate(p, len ? len : avail, dev->tick_us);
            if (err != WIRE_ERR_OK) {
                if (result == WIRE_ERR_FLASH_ERROR) {
                    result = err; /* report the first slot's reason when none is valid */
                }
                continue;
            }
            uint32_t seq = fw_ld32(p + WIRE_TABLE_HDR_OFF_SEQUENCE);
            if (best < 0 || fw_newer32(seq, best_seq)) { /* serial-number arithmetic, as COMMIT */
                best = (int)s;
                best_img = p;
                best_seq = seq;
                best_len = len;
            }
            result = WIRE_ERR_OK;
        }
    }
    if (best_img != NULL) {
        use_table(dev, 0u, best_img, best_len, (uint8_t)best);
        result = WIRE_ERR_OK;
    }
    dev->active_idx = 0u;
    dev->pending = 0u;
    dev->sample_age = FW_TICKS_SATURATED;
    dev->rope_age = FW_TICKS_SATURATED; /* no rope length yet: a COMMAND set starts in a rope fault */
    dev->tab_fresh = 1u;
    dev->telem_decim = 1u;
    dev->xbee.api_mode = 2u;
    dev->last_error = (uint8_t)result;
    fw_pair_init(dev);
    dev->magic = FW_DEVICE_MAGIC;
    return result;
}

/* ---------------- input ---------------- */

/* Post a sample to a mailbox (its one writer context): seq odd while the values and flags are
 * written, even again after (fw_mail_t). values[0 .. n - 1] for axes 0 .. n - 1, the rest 0;
 * -32768 becomes -32767. */
static void mail_post(fw_mail_t *m, const int16_t *values, unsigned n, uint8_t flags)
{
    const uint32_t s = m->seq;
    m->seq = s + 1u;
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        int16_t v = i < n ? values[i] : 0;
        m->value[i] = v < -32767 ? (int16_t)-32767 : v;
    }
    m->flags = flags;
    m->seq = s + 2u;
}

/* Take the newest sample of a mailbox (tick): 1 with values and flags copied when a whole new
 * one is there, 0 (nothing written) when none is or the writer was busy with it (then it is
 * taken at a later tick). */
static int mail_take(const fw_mail_t *m, uint32_t *seen, int16_t *values, uint8_t *flags)
{
    const uint32_t s = m->seq;
    if ((s & 1u) != 0u || s == *seen) {
        return 0;
    }
    int16_t v[CRANE_AXES];
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        v[i] = m->value[i];
    }
    const uint8_t fl = m->flags;
    if (m->seq != s) {
        return 0; /* the writer interrupted the copy */
    }
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        values[i] = v[i];
    }
    *flags = fl;
    *seen = s;
    return 1;
}

void fw_input_post_bench(fw_device_t *dev, const int16_t *values_q15, unsigned n)
{
    mail_post(&dev->bench_mail, values_q15, n, (uint8_t)WIRE_JOY_FLAG_ENABLE);
}

void fw_input_post_radio(fw_device_t *dev, const int16_t *values_q15, unsigned n, uint8_t flags)
{
    mail_post(&dev->radio_mail, values_q15, n, (uint8_t)(flags & WIRE_JOY_FLAGS_KNOWN));
}

void fw_device_joystick(fw_device_t *dev, int16_t value_q15)
{
    if (dev != NULL) {
        fw_input_post_bench(dev, &value_q15, 1u);
    }
}

int fw_device_joystick_axes(fw_device_t *dev, const int16_t *values_q15, unsigned n)
{
    if (dev == NULL || values_q15 == NULL || n == 0u || n > CRANE_AXES) {
        return WIRE_ERR_BAD_REQUEST;
    }
    for (unsigned i = 0; i < n; i++) {
        if (values_q15[i] == INT16_MIN) {
            return WIRE_ERR_BAD_REQUEST;
        }
    }
    fw_input_post_bench(dev, values_q15, n);
    return WIRE_ERR_OK;
}

int fw_device_rope_length(fw_device_t *dev, uint16_t length_mm)
{
    if (dev == NULL || dev->taps[dev->active_idx].rope_source != WIRE_ROPE_SRC_COMMAND) {
        return WIRE_ERR_WRONG_ROPE_SOURCE;
    }
    uint32_t count = ((dev->rope_mail >> 24) + 1u) & 0xFFu;
    dev->rope_mail = (count << 24) | length_mm; /* one store: the tick reads value and count together */
    return WIRE_ERR_OK;
}

/* ---------------- TX queues ---------------- */

static uint32_t ring_free(uint32_t head, uint32_t tail, uint32_t size) { return size - (head - tail); }

static int put_frame(uint8_t *ring, uint32_t size, volatile uint32_t *headp, uint32_t tail, uint8_t cmd, uint8_t seq,
                     const uint8_t *payload, uint32_t len)
{
    if (len > WIRE_SERIAL_MAX_PAYLOAD) {
        return -1;
    }
    uint32_t total = WIRE_SERIAL_MIN_LEN + len + WIRE_SERIAL_OVERHEAD;
    uint32_t head = *headp;
    if (ring_free(head, tail, size) < total) {
        return -1;
    }
    uint8_t hdr[WIRE_FRAME_HDR_SIZE];
    hdr[WIRE_FRAME_HDR_OFF_SYNC] = WIRE_SERIAL_SYNC;
    hdr[WIRE_FRAME_HDR_OFF_LEN] = (uint8_t)(WIRE_SERIAL_MIN_LEN + len);
    hdr[WIRE_FRAME_HDR_OFF_CMD] = cmd;
    hdr[WIRE_FRAME_HDR_OFF_SEQ] = seq;
    /* CRC-16 over the header from crc_from, then the payload, fed in pieces (no copy). */
    uint16_t crc = fw_crc16_update(0xFFFFu, hdr + WIRE_FRAME_CRC_FROM, WIRE_FRAME_HDR_SIZE - WIRE_FRAME_CRC_FROM);
    if (len) {
        crc = fw_crc16_update(crc, payload, len);
    }
    uint32_t mask = size - 1u;
    for (unsigned i = 0; i < WIRE_FRAME_HDR_SIZE; i++) {
        ring[head++ & mask] = hdr[i];
    }
    for (uint32_t i = 0; i < len; i++) {
        ring[head++ & mask] = payload[i];
    }
    for (unsigned i = 0; i < WIRE_FRAME_CRC_SIZE; i++) { /* little-endian */
        ring[head++ & mask] = (uint8_t)(crc >> (8u * i));
    }
    *headp = head; /* publish the whole frame at once */
    return 0;
}

int fw_tx_put_reply(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *payload, uint32_t len)
{
    return put_frame(dev->tx_reply, FW_TX_REPLY_BYTES, &dev->txr_head, dev->txr_tail, cmd, seq, payload, len);
}

int fw_tx_put_telem(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *payload, uint32_t len)
{
    return put_frame(dev->tx_telem, FW_TX_TELEM_BYTES, &dev->txt_head, dev->txt_tail, cmd, seq, payload, len);
}

uint32_t fw_tx_reply_free(const fw_device_t *dev) { return ring_free(dev->txr_head, dev->txr_tail, FW_TX_REPLY_BYTES); }

/* Frames never interleave: a frame once started is sent to its end before
 * the other queue is looked at. Replies go first. */
uint32_t fw_device_tx_take(fw_device_t *dev, uint8_t *buf, uint32_t max)
{
    uint32_t n = 0;
    if (dev == NULL || buf == NULL) {
        return 0u;
    }
    while (n < max) {
        if (dev->tx_src == FW_TX_SRC_NONE) {
            if (dev->txr_head != dev->txr_tail) {
                dev->tx_src = FW_TX_SRC_REPLY;
                dev->tx_left = (uint16_t)(dev->tx_reply[(dev->txr_tail + WIRE_FRAME_HDR_OFF_LEN) & (FW_TX_REPLY_BYTES - 1u)] +
                                        WIRE_SERIAL_OVERHEAD);
            } else if (dev->txt_head != dev->txt_tail) {
                dev->tx_src = FW_TX_SRC_TELEM;
                dev->tx_left = (uint16_t)(dev->tx_telem[(dev->txt_tail + WIRE_FRAME_HDR_OFF_LEN) & (FW_TX_TELEM_BYTES - 1u)] +
                                        WIRE_SERIAL_OVERHEAD);
            } else {
                break;
            }
        }
        if (dev->tx_src == FW_TX_SRC_REPLY) {
            uint32_t tail = dev->txr_tail;
            while (n < max && dev->tx_left > 0u) {
                buf[n++] = dev->tx_reply[tail++ & (FW_TX_REPLY_BYTES - 1u)];
                dev->tx_left--;
            }
            dev->txr_tail = tail;
        } else {
            uint32_t tail = dev->txt_tail;
            while (n < max && dev->tx_left > 0u) {
                buf[n++] = dev->tx_telem[tail++ & (FW_TX_TELEM_BYTES - 1u)];
                dev->tx_left--;
            }
            dev->txt_tail = tail;
        }
        if (dev->tx_left == 0u) {
            dev->tx_src = FW_TX_SRC_NONE;
        }
    }
    return n;
}

/* ---------------- the tick ----------------
 * fw_device_tick runs its documented phases (docs/firmware.md, "The tick") in order: timing (late
 * start), the table set (swap, rope), read input, per axis gate, immediate stop, scatter,
 * deliver and state, output, telemetry, timing (long tick). The phases every tick needs are
 * static inline helpers with one call site, folded back into one function; the ones a plain
 * tick does not need (a swap, a table set's rope, a rope fault, telemetry) are out of line
 * (FW_COLD), and so is the tap loop (scatter_taps, FW_NOINLINE: its registers are its own), so
 * the common tick's one function keeps few values live: few register saves, no spills, no work
 * for what does not happen. A tick never depends on which way a phase was reached: each
 * out-of-line phase is the same code the tick would run inline (docs/hil.md "The tick near its
 * bound" has the cycles). */

/* Out of line (GCC, Clang; other compilers may inline it): FW_COLD also lays it out away from the
 * common path and compiles it for size, for the phases a plain tick skips. */
#if defined(__GNUC__)
#define FW_NOINLINE __attribute__((noinline))
#define FW_COLD __attribute__((noinline, cold))
#else
#define FW_NOINLINE
#define FW_COLD
#endif

/* The port's clock: its counter register read directly when the port gives one (no call), else
 * timer_now. */
static inline uint32_t tick_clock(const fw_device_t *dev)
{
    const volatile uint32_t *const c = dev->port.timer_counter;
    return c != NULL ? *c : dev->port.timer_now(dev->port.ctx);
}

/* Timing, at the start: the overrun check "started late" (more than 1/8 period after the
 * previous start: the previous tick ran long or the timer was held off); the start time is
 * kept in last_start. Only with a timer (timer_counter or timer_now, and timer_per_tick: timed).
 * late_after is UINT32_MAX until a start has been kept, so the first tick is never late. */
static inline void tick_timing_start(fw_device_t *dev, uint8_t *overrun)
{
    const uint32_t t0 = tick_clock(dev);
    if ((uint32_t)(t0 - dev->last_start) > dev->late_after) {
        *overrun = 1u;
    }
    dev->last_start = t0;
    dev->late_after = dev->port.timer_per_tick + dev->port.timer_per_tick / 8u;
}

/* Timing, at the end: the overrun check "ran longer than one period" (since last_start). */
static inline void tick_timing_end(fw_device_t *dev, uint8_t *overrun)
{
    uint32_t t1 = tick_clock(dev);
    if ((uint32_t)(t1 - dev->last_start) > dev->port.timer_per_tick) {
        *overrun = 1u;
    }
}

/* Swap: a pending table (or set) comes into force at the first tick at which no part is due in F
 * (drain_left and discard_left 0 at the end of the last tick): at rest, or at a held speed
 * once the shaper has delivered the last change (Y = 2^15 a exactly). It does not wait for
 * rest or for the run being qualified (which goes on counting against the new qualify time).
 * Every later part comes from the new table, so each slot holds parts of one table only: the
 * output stays the convolution of one table with the accepted input (continuous, within the
 * input's range, the int32 bound of F holds). Swapping with parts of the old table still due
 * could superpose two tables' delays, e.g. a late old part after an early new one, briefly
 * reversing the command. (COMMIT's flash work itself still waits for rest where the port's
 * flash stops the tick: fw_protocol.c.) */
static inline int tick_swap(fw_device_t *dev, int idle)
{
    if (dev->pending && idle) {
        const uint8_t old_src = dev->taps[dev->active_idx].rope_source;
        dev->active_idx = (uint8_t)(dev->active_idx ^ 1u);
        dev->pending = 0u;
        if (dev->taps[dev->active_idx].rope_source != old_src) {
            /* Another rope source: nothing posted for the old one is a value of the new one
             * (a radio sample may have posted just before this swap), and the new one has none
             * yet (a COMMAND or RADIO set starts stale: a fault until its first value). */
            dev->rope_seen = (uint8_t)(dev->rope_mail >> 24);
            dev->rope_radio_seen = (uint8_t)(dev->rope_radio_mail >> 24);
            dev->rope_age = FW_TICKS_SATURATED;
        }
        return 1;
    }
    return 0;
}

/* Rope: the rope length of the set's source and the table it selects (docs/firmware.md "Table
 * sets"). COMMAND / RADIO: the newest ROPE_LENGTH / version 3 joystick sample's rope_mm, a fault
 * once it is rope_stale_ticks old (or none came);
 * ADC: the port's last count, a fault outside the NAMUR thresholds computed at parse, else mapped
 * to mm (the offset from the 4 mA length truncated toward zero, then clamped to 0..65535; |(c - c4)(L20 - L4)| < 2^12 2^16: no int32
 * overflow); NONE: table 0. A fault selects the robust table and blocks the input (rope_fault 1,
 * counted on entry); once it clears, driving waits for the input to read 0 (rope_fault 2). */
static inline void tick_rope(fw_device_t *dev, const fw_taps_t *t, int fresh)
{
    const uint8_t src = t->rope_source;
    if (src == WIRE_ROPE_SRC_NONE && dev->rope_fault == 0u) { /* a single table: nothing to do */
        dev->tab_want = 0u;
        return;
    }
    uint8_t fault = 0u;
    if (src == WIRE_ROPE_SRC_COMMAND || src == WIRE_ROPE_SRC_RADIO) {
        /* Only the source in force posts (ROPE_LENGTH refuses, the radio ISR skips the rope of a
         * sample otherwise), and a swap to another source resynchronises both (tick_swap). */
        const uint32_t m = src == WIRE_ROPE_SRC_RADIO ? dev->rope_radio_mail : dev->rope_mail;
        uint8_t *seen = src == WIRE_ROPE_SRC_RADIO ? &dev->rope_radio_seen : &dev->rope_seen;
        if ((uint8_t)(m >> 24) != *seen) {
            *seen = (uint8_t)(m >> 24);
            dev->rope_mm = (uint16_t)m;
            dev->rope_age = 0u;
        } else if (dev->rope_age != FW_TICKS_SATURATED) {
            dev->rope_age++;
        }
        fault = dev->rope_age >= t->rope_stale_ticks;
    } else if (src == WIRE_ROPE_SRC_ADC) {
        uint32_t c = dev->port.rope_adc != NULL ? dev->port.rope_adc(dev->port.ctx) : FW_TICKS_SATURATED;
        if (c < t->rope_adc_lo_lsb || c > t->rope_adc_hi_lsb) {
            fault = 1u;
        } else {
            int32_t num = ((int32_t)c - (int32_t)t->rope_adc_4ma_lsb) * ((int32_t)t->rope_20ma_mm - (int32_t)t->rope_4ma_mm);
            int32_t mm = (int32_t)t->rope_4ma_mm + num / ((int32_t)t->rope_adc_span_lsb + 1);
            dev->rope_mm = (uint16_t)(mm < 0 ? 0 : mm > 0xFFFF ? 0xFFFF : mm);
        }
    }
    if (fault) {
        if (dev->rope_fault != 1u) {
            fw_count(dev, FW_COUNTER_ROPE_FAULTS);
        }
        dev->rope_fault = 1u;
        dev->tab_want = t->robust_index;
        return;
    }
    if (dev->rope_fault == 1u) {
        dev->rope_fault = 2u;
        fresh = 1; /* the robust table's index is no history for the hysteresis */
    }
    dev->tab_want = src == WIRE_ROPE_SRC_NONE ? 0u : fw_set_select(t, dev->tab_want, dev->rope_mm, fresh);
}

/* The table set, before the input (a swap, then the rope's choice of table, which takes over new
 * increments at an idle tick). The tick runs this only when there is something to do: a pending
 * set at an idle tick, a set with a rope source, or a rope fault; otherwise it is exactly
 * "tab_want = 0, and at an idle tick tab_idx = 0" (tick_rope of a single table without a fault,
 * inline in fw_device_tick). tab_fresh (set at init) waits for the first tick that runs this:
 * tick_rope of rope source NONE without a fault ignores it, and a swap is fresh anyway. */
static FW_COLD void tick_tables(fw_device_t *dev, int idle)
{
    const int fresh = tick_swap(dev, idle) || dev->tab_fresh;
    dev->tab_fresh = 0u;
    tick_rope(dev, &dev->taps[dev->active_idx], fresh);
    if (idle) {
        dev->tab_idx = dev->tab_want;
    }
}

/* Every axis's input once a rope fault is set: it blocks every axis until it has cleared and
 * every axis reads 0 (then rope_fault goes from 2 to 0 and the next activation drives). Returns
 * drive with the block applied: 0 while the fault stays. */
static FW_COLD int tick_rope_block(fw_device_t *dev, const fw_taps_t *t, int drive)
{
    int any = 0;
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        int16_t v = drive ? dev->held[i] : 0;
        int32_t mag = v < 0 ? -(int32_t)v : (int32_t)v;
        any |= mag >= (int32_t)t->deadband_q15 && v != 0;
    }
    if (dev->rope_fault == 2u && !any) {
        dev->rope_fault = 0u; /* cleared and released: the next activation drives */
    }
    return dev->rope_fault != 0u ? 0 : drive; /* a rope fault stops the crane as a link loss does */
}

/* Read input: the newest mailbox sample (values and flags) is held; stale after
 * link_timeout_ticks (a link loss, counted once); a sample with STOP, or without ENABLE, or any
 * board fault, reads 0 on every axis; a rope fault blocks every axis until it has cleared and
 * every axis has read 0 (tick_rope_block). Returns whether the held values drive; axis i's
 * input is then tick_axis_input (inside the deadband an axis reads 0). */
static inline int tick_read_input(fw_device_t *dev, const fw_taps_t *t)
{
    int fresh = mail_take(&dev->bench_mail, &dev->bench_seen, dev->held, &dev->held_flags);
    fresh |= mail_take(&dev->radio_mail, &dev->radio_seen, dev->held, &dev->held_flags); /* the radio wins */
    if (fresh) {
        dev->sample_age = 0u;
        dev->link_up = 1u;
    } else if (dev->sample_age != FW_TICKS_SATURATED) {
        dev->sample_age++;
    }
    const int live = dev->sample_age < t->link_timeout_ticks;
    if (!live && dev->link_up) {
        dev->link_up = 0u;
        fw_count(dev, FW_COUNTER_LINK_LOSSES);
    }
    /* the board fault first: every tick reads it (the same cost in every state) */
    const int drive = dev->board_fault == 0u && live &&
                      (dev->held_flags & (WIRE_JOY_FLAG_STOP | WIRE_JOY_FLAG_ENABLE)) == WIRE_JOY_FLAG_ENABLE;
    return dev->rope_fault != 0u ? tick_rope_block(dev, t, drive) : drive;
}

/* Axis i's input x(n): its held value while the sample drives (drive_mask all ones), else 0
 * (drive_mask 0); 0 inside the deadband db. The same instructions either way, so a tick costs the
 * same whether the sample drives or not. */
/*@ requires \valid_read(dev) && i < CRANE_AXES;
    requires drive_mask == 0 || drive_mask == -1;
    requires 0 <= db <= 65535;
    assigns \nothing;
    // No drive (STOP, no ENABLE, link loss, board or rope fault): the axis reads 0 in this tick.
    ensures no_drive_reads_zero: drive_mask == 0 ==> \result == 0;
    ensures drive_reads_held: drive_mask == -1 ==> \result == 0 || \result == dev->held[i];
    ensures deadband: \result != 0 ==> \result >= db || \result <= -db;
*/
static inline int16_t tick_axis_input(const fw_device_t *dev, unsigned i, int32_t drive_mask, int32_t db)
{
    const int32_t v = (int32_t)dev->held[i] & drive_mask;
    const int32_t mag = v < 0 ? -v : v;
    return mag < db ? (int16_t)0 : (int16_t)v;
}

/* An axis at rest: no run to end, no change to scatter (accepted 0), no part due in F
 * (drain_left 0: slots n.. are empty), nothing being dropped, Y 0. With input 0 the phases
 * of tick_axis would give exactly input 0, output 0, QUALIFY and change nothing else, so the
 * tick skips them. run_len, accepted, drain_left and discard_left are adjacent in fw_axis_t
 * (checked at compile time below): one 8-byte read of the axis's object representation, all
 * zero exactly when the four are 0 (16-bit fields, no padding between them); drain_left and
 * discard_left, 4-byte aligned, likewise in one 4-byte read (axis_idle). */
_Static_assert(offsetof(fw_axis_t, accepted) == offsetof(fw_axis_t, run_len) + 2u &&
                   offsetof(fw_axis_t, drain_left) == offsetof(fw_axis_t, run_len) + 4u &&
                   offsetof(fw_axis_t, discard_left) == offsetof(fw_axis_t, run_len) + 6u,
               "fw_axis_t: run_len, accepted, drain_left, discard_left must be adjacent");
_Static_assert(offsetof(fw_axis_t, drain_left) % 4u == 0u, "fw_axis_t: drain_left must be 4-byte aligned");
static inline int axis_idle(const fw_axis_t *ax)
{
    uint32_t w; /* drain_left and discard_left: no part due in F, nothing being dropped */
    memcpy(&w, (const unsigned char *)ax + offsetof(fw_axis_t, drain_left), sizeof w);
    return w == 0u;
}
static inline int axis_at_rest(const fw_axis_t *ax)
{
    uint64_t w;
    memcpy(&w, (const unsigned char *)ax + offsetof(fw_axis_t, run_len), sizeof w);
    return w == 0u && ax->y_acc == 0;
}

/* Gate: x == 0 ends the run at once (a(n) = 0: the stop is never delayed); a nonzero run is
 * accepted once it has lasted q ticks, and from then on a(n) = x(n). A run that ends before
 * that is spurious (counted) and never produced an a != 0. While an immediate stop drops the
 * old parts (discard_left) nothing is accepted: a start may wait, a stop never does. A table
 * with NO_DRIVE (the built-in default) accepts nothing. */
/*@ requires \valid(ax) && \valid_read(t) && \valid(dev);
    requires \separated(ax, &dev->counters[FW_COUNTER_SPURIOUS]);
    requires \separated(t, &dev->counters[FW_COUNTER_SPURIOUS]) && \separated(ax, t);
    assigns ax->run_len, ax->run_accepted, dev->counters[FW_COUNTER_SPURIOUS];
    // The gate passes x or nothing.
    ensures gate_passes_or_blocks: \result == 0 || \result == x;
    // A stop (release, STOP, no ENABLE, link loss, board or rope fault: x == 0) is never delayed.
    ensures stop_at_once: x == 0 ==> \result == 0 && ax->run_len == 0 && ax->run_accepted == 0;
    ensures no_drive: (t->flags & WIRE_TABLE_FLAG_NO_DRIVE) != 0 ==> \result == 0 && ax->run_accepted == 0;
    // run_len counts the current nonzero run (saturating at 65535).
    ensures run_counts: x != 0 && (t->flags & WIRE_TABLE_FLAG_NO_DRIVE) == 0 ==>
        ax->run_len == (\old(ax->run_len) < 65535 ? \old(ax->run_len) + 1 : 65535);
    // A run is accepted only in the tick it has lasted the qualify time, and stays accepted
    // (until it ends) from then on; so a run shorter than qualify_ticks is never accepted.
    ensures accepted_only_qualified: ax->run_accepted != 0 ==>
        x != 0 && (\old(ax->run_accepted) != 0 || ax->run_len >= t->qualify_ticks);
    ensures passes_only_accepted: \result != 0 <==> ax->run_accepted != 0;
*/
static inline int16_t tick_gate(fw_device_t *dev, fw_axis_t *ax, const fw_taps_t *t, int16_t x)
{
    if ((t->flags & WIRE_TABLE_FLAG_NO_DRIVE) != 0u) { /* accepts nothing, counts nothing */
        ax->run_len = 0u;
        ax->run_accepted = 0u;
        return 0;
    }
    if (x == 0) {
        if (ax->run_len > 0u && !ax->run_accepted) {
            fw_count(dev, FW_COUNTER_SPURIOUS);
        }
        ax->run_len = 0u;
        ax->run_accepted = 0u;
        return 0;
    }
    if (ax->run_len < UINT16_MAX) { /* saturating; q <= UINT16_MAX, so a long run is accepted */
        ax->run_len++;
    }
    if (!ax->run_accepted && ax->run_len >= t->qualify_ticks && ax->discard_left == 0u) {
        ax->run_accepted = 1u;
    }
    return ax->run_accepted ? x : 0;
}

/* Immediate stop (a STOP sample under a table with STOP_IMMEDIATE): Y and the accepted input
 * go to 0 in this tick, and the parts still in F (slots n .. n + drain_left, after this tick's
 * decrement) are dropped unread, one per tick as the read side reaches them: O(1) now, no
 * clearing loop. */
static inline void tick_immediate_stop(const fw_device_t *dev, fw_axis_t *ax, const fw_taps_t *t)
{
    /* Unconditional under STOP: at rest (Y, a and F all zero) it changes nothing, and with the
     * last part due in slot n it gives the same y = 0 the delivery would. */
    if ((dev->held_flags & WIRE_JOY_FLAG_STOP) != 0u && (t->flags & WIRE_TABLE_FLAG_STOP_IMMEDIATE) != 0u) {
        ax->y_acc = 0;
        ax->accepted = 0;
        if ((uint32_t)ax->drain_left + 1u > ax->discard_left) {
            ax->discard_left = (uint16_t)(ax->drain_left + 1u);
        }
        ax->drain_left = 0u;
    }
}

/* One part of the scatter: F[(n + d) mod R] += g * dx, the sum formed in uint32 (tick_scatter). */
/*@ // The ring slot of the part of delay dd scattered at tick n, and what a slot holds after a
    // part g * udx is added to old (the uint32 sum of the code, read back as int32).
    logic integer slot(integer n, integer dd) = (uint32_t)(n + dd) % CRANE_RING_TICKS;
    logic integer added(integer old, integer g, integer udx) = (int32_t)(uint32_t)((uint32_t)old + (uint32_t)(g * udx));
*/
/*@ requires \valid(fut + (0 .. FW_RING_MASK));
    assigns fut[slot(n, d)];
    ensures in_ring: 0 <= slot(n, d) <= FW_RING_MASK;
    ensures part_added: fut[slot(n, d)] == added(\old(fut[slot(n, d)]), g, udx);
*/
static inline void scatter_part(int32_t *fut, uint32_t n, uint32_t udx, uint32_t d, uint32_t g)
{
    /* % of the power of two CRANE_RING_TICKS (fw_device_def.h): the same AND with FW_RING_MASK
     * in the compiled code, in a form the provers reason about */
    const uint32_t j = (n + d) % (uint32_t)CRANE_RING_TICKS;
    fut[j] = (int32_t)((uint32_t)fut[j] + g * udx);
}

/* The tap loop: scatter_part for the taps p .. end - 1 of the pool of t (nothing when p >= end).
 * The parts may be added in any order (uint32 sums: each slot's sum is the same in any order;
 * delays strictly increasing touch every slot once anyway). One tap a pass in C, which is what
 * WP proves; GCC unrolls it four times (the pragma: a jump into the unrolled body for the first
 * num_taps mod 4 taps), so the loop test and branch are paid once per four taps: 13.34 estimated
 * cycles a tap on the LPC1768 (docs/hil.md "The tick near its bound"). The loop test p < end
 * bounds every read by end - 1 < FW_POOL_TAPS (Eva's proof of the tick's reads, docs/proofs.md). */
/*@ // The taps p .. end - 1 of t fall in distinct ring slots at tick n: so they do for a validated
    // table, whose delays are strictly increasing and below the ring's length (check_taps'
    // accepted_bounds) and lie in one table (parse_tab's in_pool).
    predicate distinct_slots(fw_taps_t *t, integer p, integer end, integer n) =
      \forall integer i, k; p <= i < k < end ==> slot(n, t->delay[i]) != slot(n, t->delay[k]);
    // Taps p0 .. p - 1 have each added its part to its slot, between L0 and L.
    predicate parts_done{L0, L}(int32_t *fut, fw_taps_t *t, integer p0, integer p, integer n, integer udx) =
      \forall integer k; p0 <= k < p ==>
        \at(fut[slot(n, t->delay[k])], L) == added(\at(fut[slot(n, t->delay[k])], L0), \at(t->gain[k], L0), udx);
    // Every slot that none of the taps p0 .. p - 1 falls in is as it was at L0.
    predicate others_kept{L0, L}(int32_t *fut, fw_taps_t *t, integer p0, integer p, integer n) =
      \forall integer j; 0 <= j <= FW_RING_MASK ==>
        (\forall integer k; p0 <= k < p ==> slot(n, \at(t->delay[k], L0)) != j) ==> \at(fut[j], L) == \at(fut[j], L0);
*/
/*@ requires \valid(fut + (0 .. FW_RING_MASK));
    requires \valid_read(t);
    requires \separated(fut + (0 .. FW_RING_MASK), t);
    requires end <= FW_POOL_TAPS;
    assigns fut[0 .. FW_RING_MASK];
    // The increment split: every tap's slot gains exactly its part g_k * udx (scatter_part's
    // part_added), and no other slot changes, when the taps' slots are distinct (a validated
    // table's: not a precondition, since Eva cannot show that relation at the call).
    behavior in_order:
      assumes p <= end && distinct_slots(t, p, end, n);
      ensures parts: parts_done{Pre, Post}(fut, t, p, end, n, udx);
      ensures others: others_kept{Pre, Post}(fut, t, p, end, n);
*/
static FW_NOINLINE void scatter_taps(int32_t *fut, const fw_taps_t *t, uint32_t p, uint32_t end, uint32_t n,
                                     uint32_t udx)
{
#pragma GCC unroll 4
    /*@ for in_order: loop invariant pos: \at(p, Pre) <= p <= end;
        for in_order: loop invariant parts: parts_done{Pre, Here}(fut, t, \at(p, Pre), p, n, udx);
        for in_order: loop invariant others: others_kept{Pre, Here}(fut, t, \at(p, Pre), p, n);
        loop assigns p, fut[0 .. FW_RING_MASK];
        loop variant end - p;
    */
    while (p < end) {
        scatter_part(fut, n, udx, t->delay[p], t->gain[p]);
        p++;
    }
}

/* Scatter: dx = a(n) - a(n-1) != 0 goes to F[n + d_k] as g_k * dx for every tap of the table in
 * force, tb of the set t (Q30, exact: the parts sum to dx * 2^15). |g_k dx| <= 2^15 * 65534 < 2^31,
 * and a slot holds parts of the same due tick only, whose sum is bounded the same way
 * (docs/firmware.md); the sums are formed in uint32 so that even a table outside the validator's
 * bounds wraps instead of overflowing (the output stage then saturates). */
static inline void tick_scatter(fw_axis_t *ax, const fw_taps_t *t, const fw_tab_t *tb, uint32_t n, int16_t a, int unshaped)
{
    int32_t dx = (int32_t)a - (int32_t)ax->accepted;
    ax->accepted = a;
    if (dx != 0) {
        const uint32_t udx = (uint32_t)dx;
        if (unshaped) { /* one tap of gain 1 at delay 0: the whole part is due now */
            scatter_part(ax->fut, n, udx, 0u, (uint32_t)WIRE_TABLE_GAIN_ONE_Q15);
            return;
        }
        /* first + num_taps <= FW_POOL_TAPS for every table fw_table_parse records (parse_tab's
         * in_pool), so the clamp never changes end: it states what the parse proved on end alone,
         * the form Eva can use */
        uint32_t first = tb->first;
        uint32_t end = first + tb->num_taps;
        if (end > (uint32_t)FW_POOL_TAPS) {
            end = FW_POOL_TAPS;
        }
        scatter_taps(ax->fut, t, first, end, n, udx);
        if (tb->max_delay > ax->drain_left) {
            ax->drain_left = tb->max_delay;
        }
    }
}

/* Deliver: Y += F[n], F[n] = 0 (dropped instead during an immediate stop's discard), then
 * y = round(Y / 2^15) to nearest, ties toward +infinity, saturated to -32767..32767. */
/*@ requires \valid(ax) && \valid(ax->fut + (0 .. CRANE_RING_TICKS - 1));
    requires \separated(ax, ax->fut + (0 .. CRANE_RING_TICKS - 1));
    requires y_bounded: -4611686018427387904 <= ax->y_acc <= 4611686018427387904; // |Y| <= 2^62: see docs/proofs.md
    assigns ax->fut[n & FW_RING_MASK], ax->discard_left, ax->y_acc;
    // Saturation: never outside full scale, never -32768 (checked by Eva, proofs/eva_deliver.c:
    // the unsigned shift is beyond the provers of Debian bookworm's WP).
    ensures full_scale: -32767 <= \result <= 32767;
    ensures saturates_high: ax->y_acc >= 32767 * 32768 ==> \result == 32767;
    ensures saturates_low: ax->y_acc <= -32767 * 32768 ==> \result == -32767;
    ensures slot_emptied: ax->fut[n & FW_RING_MASK] == 0;
    // y_bounded again after the tick, for any parts (an unvalidated table's among them)
    ensures y_kept: -4611686018427387904 <= ax->y_acc <= 4611686018427387904;
*/
static inline int16_t tick_deliver(fw_axis_t *ax, uint32_t n)
{
    //@ assert slot_in_ring: 0 <= (n & FW_RING_MASK) <= FW_RING_MASK;
    const uint32_t j = n & FW_RING_MASK;
    const int32_t part = ax->fut[j];
    ax->fut[j] = 0;
    if (ax->discard_left > 0u) {
        ax->discard_left--;
    } else {
        ax->y_acc += part;
    }
    const int64_t full = (int64_t)32767 * (int64_t)WIRE_TABLE_GAIN_ONE_Q15;
    const int64_t yq = ax->y_acc;
    /* Y is kept within +-2^62 (y_bounded), so that Y += part (|part| < 2^31) never overflows: never
     * touched for a validated table (|Y| <= 32767 * 2^15), and only on the saturated paths. */
    const int64_t y_max = (int64_t)1 << 62;
    if (yq >= full) {
        if (yq > y_max) {
            ax->y_acc = y_max;
        }
        return 32767;
    }
    if (yq <= -full) {
        if (yq < -y_max) {
            ax->y_acc = -y_max;
        }
        return -32767;
    }
    /* |yq| < 32767 * 2^15 < 2^30: the biased value is in (0, 2^31). */
    uint32_t biased = (uint32_t)((int32_t)yq + ((int32_t)1 << 30) + ((int32_t)1 << 14));
    return (int16_t)((int32_t)(biased >> 15) - (int32_t)32768);
}

/* The output stage's compensation of one axis (docs/firmware.md "Actuator compensation"), after
 * the shaped command y is saturated (tick_deliver), before the board's output. c is the axis's
 * block of the table in force; prev, the output of the last tick, is ax->output.
 *
 *   hysteresis  e = 0 if y == 0; else e = sign(y) if (e_prev == sign(y) and |y| > release) or
 *               |y| >= engage; else e = 0
 *   map         m = round(|y| * S_side / 2^15)  (+ D_side when e != 0), at most 32767;
 *               target = sign(y) * m           (side: y > 0 positive, y < 0 negative)
 *   rate        out = prev + clamp(target - prev, -rate, rate)  (rate 0: out = target)
 *   stop        STOP under STOP_IMMEDIATE: out = 0 and e = 0 in this tick, the rate limit bypassed
 *
 * Q formats: y, D, engage, release, rate, out are Q15 of full scale in int16 range
 * (|.| <= 32767); S is unsigned Q15 (32768 = 1.0). The validator keeps D <= 16384, S <= 57344,
 * but the bounds below hold for any u16 field (a table the validator never saw cannot overflow
 * the tick). Rounding: m is |y| S / 2^15 rounded half up on the magnitude, so the map is odd
 * (equal sides give out(-y) = -out(y)). Bounds: |y| S <= 32767 * 65535 < 2^31, + 2^14 < 2^32
 * (uint32: no wrap); m <= 65535 after the shift, + D <= 131070 (uint32), then saturated to 32767.
 * target - prev is within [-65534, 65534] (int32); out lies between prev and target, both within
 * [-32767, 32767], so by induction from out = 0 at init |out| <= 32767: never beyond full scale,
 * never -32768.
 * Zero stays zero: y == 0 gives target 0 (e = 0, m = 0), so at rest (prev 0) out is 0 exactly;
 * after motion it is 0 within ceil(|prev| / rate) ticks. Monotonic (rate 0): for y(n) >= y(n-1),
 * out(n) >= out(n-1) - the engaged side can only be lost by |y| falling to release or below or
 * y leaving its sign, and gained by |y| rising to engage (release < engage), and m does not
 * decrease in |y| within a side (tests/firmware/test_fw_actuator.py checks both through the
 * library). */
/*@ requires \valid_read(dev) && \valid(ax) && \valid_read(t) && i < CRANE_AXES;
    requires \separated(ax, t) && \separated(ax, &dev->held_flags);
    requires -32767 <= y <= 32767;
    requires prev_in_scale: -32767 <= ax->output <= 32767;
    assigns ax->act_dir, ax->drain_left;
    // Saturation of the output stage: for any u16 block, never outside full scale.
    ensures full_scale: -32767 <= \result <= 32767;
    ensures stop_zero: ((dev->held_flags & WIRE_JOY_FLAG_STOP) != 0 && (t->flags & WIRE_TABLE_FLAG_STOP_IMMEDIATE) != 0)
                       ==> \result == 0 && ax->act_dir == 0;
    ensures zero_stays_zero: y == 0 && \old(ax->output) == 0 ==> \result == 0;
    // A nonzero output keeps the axis out of rest: drain_left > 0 (never lowered here).
    ensures ramp_not_at_rest: \result != 0 ==> ax->drain_left > 0;
    ensures drain_kept: ax->drain_left >= \old(ax->drain_left);
*/
static FW_NOINLINE int16_t tick_actuator(const fw_device_t *dev, fw_axis_t *ax, const fw_taps_t *t, unsigned i,
                                         int16_t y)
{
    const fw_act_t *c = &t->act[i];
    const int stop_now = (dev->held_flags & WIRE_JOY_FLAG_STOP) != 0u && (t->flags & WIRE_TABLE_FLAG_STOP_IMMEDIATE) != 0u;
    if (stop_now || y == 0) {
        ax->act_dir = 0;
        if (stop_now) {
            return 0;
        }
    }
    const int32_t prev = ax->output;
    int32_t target = 0;
    if (y != 0) {
        const int8_t dir = y > 0 ? (int8_t)1 : (int8_t)-1;
        const uint32_t side = y > 0 ? 0u : 1u;
        const uint32_t mag = y > 0 ? (uint32_t)y : (uint32_t)-(int32_t)y; /* 1 .. 32767 */
        if (!((ax->act_dir == dir && mag > c->release) || mag >= c->engage)) {
            ax->act_dir = 0;
        } else {
            ax->act_dir = dir;
        }
        uint32_t m = (mag * c->scale[side] + (1u << 14)) >> 15; /* <= 65535 */
        if (ax->act_dir != 0) {
            m += c->deadband[side];
        }
        if (m > 32767u) {
            m = 32767u;
        }
        target = dir > 0 ? (int32_t)m : -(int32_t)m;
    }
    if (c->rate != 0u) {
        const int32_t r = (int32_t)c->rate;
        const int32_t d = target - prev;
        if (d > r) {
            target = prev + r;
        } else if (d < -r) {
            target = prev - r;
        }
    }
    if (target != 0 && ax->drain_left == 0u) {
        ax->drain_left = 1u; /* an output still ramping to rest: the axis is neither at rest nor idle */
    }
    return (int16_t)target;
}

/* State: SHAPE while the accepted input is nonzero, DRAIN while parts are still due (or being
 * dropped), else QUALIFY (output 0). */
static inline void tick_state(fw_axis_t *ax)
{
    if (ax->accepted != 0) {
        ax->state = WIRE_STATE_SHAPE;
    } else if (ax->drain_left > 0u || ax->discard_left > 0u) { /* parts due, or being dropped, or a ramp */
        ax->state = WIRE_STATE_DRAIN;
    } else {
        ax->state = WIRE_STATE_QUALIFY;
    }
}

/* One axis not at rest (or with an input): its phases in order. The table of the set that new
 * increments use is t->tab[tab_idx] (fixed during a tick). */
static inline void tick_axis(fw_device_t *dev, fw_axis_t *ax, const fw_taps_t *t, unsigned i, int16_t x, uint32_t n)
{
    if (ax->drain_left > 0u) {
        ax->drain_left--; /* slot n is read this tick: n + 1 .. n + drain_left may hold parts */
    }
    ax->input = x;
    const int16_t a = tick_gate(dev, ax, t, x);
    tick_immediate_stop(dev, ax, t);
    tick_scatter(ax, t, &t->tab[dev->tab_idx], n, a, (t->unshaped_axes >> i) & 1u);
    const int16_t y = tick_deliver(ax, n);
    ax->command = y;
    if (((t->act_axes >> i) & 1u) != 0u) {
        ax->output = tick_actuator(dev, ax, t, i, y);
    } else {
        ax->output = y;
    }
    tick_state(ax);
}

/* Output: axis 0's shaped command to the DAC, the others' to the port's axis outputs. */
static inline void tick_output(fw_device_t *dev)
{
    if (dev->port.dac_write != NULL) {
        dev->port.dac_write(dev->port.ctx, dev->axis[0].output);
    }
    if (dev->port.axis_write != NULL) {
        for (unsigned i = 1; i < CRANE_AXES; i++) {
            dev->port.axis_write(dev->port.ctx, i, dev->axis[i].output);
        }
    }
}

/* Telemetry: every telem_decim-th tick one sample (tick, axis 0's state, input and output, the
 * table index and the rope fault state after the tick, then state, input and output of every
 * other axis) is queued; a full queue drops it, counted. Called while telemetry is on. */
static FW_COLD void tick_telemetry(fw_device_t *dev, uint32_t n)
{
    {
        if (++dev->telem_count >= dev->telem_decim) {
            uint8_t p[FW_TELEM_SAMPLE_BYTES];
            dev->telem_count = 0u;
            fw_st32(p + WIRE_TELEMETRY_SAMPLE_OFF_TICK, n);
            p[WIRE_TELEMETRY_SAMPLE_OFF_STATE] = dev->axis[0].state;
            fw_st16(p + WIRE_TELEMETRY_SAMPLE_OFF_INPUT, (uint16_t)dev->axis[0].input);
            fw_st16(p + WIRE_TELEMETRY_SAMPLE_OFF_OUTPUT, (uint16_t)dev->axis[0].output);
            p[WIRE_TELEMETRY_SAMPLE_OFF_TABLE_INDEX] = dev->tab_idx;
            p[WIRE_TELEMETRY_SAMPLE_OFF_ROPE_FAULT] = dev->rope_fault;
            for (unsigned i = 1; i < CRANE_AXES; i++) {
                uint8_t *q = p + WIRE_TELEMETRY_SAMPLE_OFF_MORE_AXES + WIRE_TELEM_AXIS_SIZE * (i - 1u);
                q[WIRE_TELEM_AXIS_OFF_STATE] = dev->axis[i].state;
                fw_st16(q + WIRE_TELEM_AXIS_OFF_INPUT, (uint16_t)dev->axis[i].input);
                fw_st16(q + WIRE_TELEM_AXIS_OFF_OUTPUT, (uint16_t)dev->axis[i].output);
            }
            if (fw_tx_put_telem(dev, WIRE_ASYNC_TELEMETRY_SAMPLE, 0u, p, sizeof p) != 0) {
                fw_count(dev, FW_COUNTER_TELEMETRY_DROPPED);
            }
        }
    }
}

int16_t fw_device_tick(fw_device_t *dev)
{
    if (dev == NULL || dev->magic != FW_DEVICE_MAGIC) {
        return 0;
    }
    const int timed = dev->timed;
    uint8_t overrun = 0u;
    if (timed) {
        tick_timing_start(dev, &overrun);
    }

    /* Idle: no part is due in any axis's F (at rest, or at a held speed once the last change is
     * delivered). A pending set and the table the rope length selects both come into force only
     * then, so every slot of every F holds parts of one table (docs/firmware.md "Table sets"). */
    int idle = 1;
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        idle &= axis_idle(&dev->axis[i]);
    }
    const fw_taps_t *t = &dev->taps[dev->active_idx];
    if ((dev->pending && idle) || t->rope_source != WIRE_ROPE_SRC_NONE || dev->rope_fault != 0u) {
        tick_tables(dev, idle);
        t = &dev->taps[dev->active_idx];
    } else {
        /* One table in force, nothing to swap, no fault: tick_tables would do just this (tick_rope of
         * rope source NONE without a fault ignores fresh, so tab_fresh waits for the first tick that
         * needs it: a swap, which is fresh anyway, or a set's rope). */
        dev->tab_want = 0u;
        if (idle) {
            dev->tab_idx = 0u;
        }
    }
    const uint32_t n = dev->tick;

    const int32_t drive_mask = -(int32_t)tick_read_input(dev, t);
    const int32_t db = (int32_t)t->deadband_q15;
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        fw_axis_t *ax = &dev->axis[i];
        const int16_t x = tick_axis_input(dev, i, drive_mask, db);
        if (x == 0 && axis_at_rest(ax)) { /* at rest and staying there: a few compares (the command,
                                           * y of Y = 0, is 0 already; an output still ramping under
                                           * a rate limit kept drain_left > 0: not at rest) */
            ax->input = 0;
            ax->output = 0;
            ax->state = WIRE_STATE_QUALIFY;
        } else {
            tick_axis(dev, ax, t, i, x, n);
        }
    }
    dev->tick = n + 1u;

    tick_output(dev);
    if (dev->telem_on) {
        tick_telemetry(dev, n);
    }

    if (timed) {
        tick_timing_end(dev, &overrun);
    }
    if (overrun) {
        fw_count(dev, FW_COUNTER_OVERRUNS);
    }
    return dev->axis[0].output;
}

/* ---------------- read-outs ---------------- */

uint8_t fw_device_state(const fw_device_t *dev)
{
    uint8_t st = WIRE_STATE_QUALIFY;
    for (unsigned i = 0; dev != NULL && i < CRANE_AXES; i++) {
        if (dev->axis[i].state == WIRE_STATE_SHAPE) {
            return WIRE_STATE_SHAPE;
        }
        if (dev->axis[i].state == WIRE_STATE_DRAIN) {
            st = WIRE_STATE_DRAIN;
        }
    }
    return st;
}
int16_t fw_device_input(const fw_device_t *dev) { return dev ? dev->axis[0].input : 0; }
int16_t fw_device_output(const fw_device_t *dev) { return dev ? dev->axis[0].output : 0; }
unsigned fw_device_axes(void) { return CRANE_AXES; }
uint8_t fw_device_axis_state(const fw_device_t *dev, unsigned axis)
{
    return dev != NULL && axis < CRANE_AXES ? dev->axis[axis].state : 0u;
}
int16_t fw_device_axis_input(const fw_device_t *dev, unsigned axis)
{
    return dev != NULL && axis < CRANE_AXES ? dev->axis[axis].input : 0;
}
int16_t fw_device_axis_command(const fw_device_t *dev, unsigned axis)
{
    return dev != NULL && axis < CRANE_AXES ? dev->axis[axis].command : 0;
}
int16_t fw_device_axis_output(const fw_device_t *dev, unsigned axis)
{
    return dev != NULL && axis < CRANE_AXES ? dev->axis[axis].output : 0;
}
uint32_t fw_device_ticks(const fw_device_t *dev) { return dev ? dev->tick : 0u; }

uint32_t fw_device_counter(const fw_device_t *dev, unsigned which)
{
    if (dev == NULL || which >= FW_COUNTER_COUNT) {
        return 0u;
    }
    uint32_t v = dev->counters[which] - dev->counter_base[which];
    if (which == FW_COUNTER_SERIAL_DROPPED) {
        v += dev->rx_overflow - dev->rx_overflow_base;
    }
    return v;
}

uint32_t fw_device_active_sequence(const fw_device_t *dev)
{
    return dev ? dev->taps[dev->active_idx].sequence : 0u;
}

uint8_t fw_device_active_slot(const fw_device_t *dev) { return dev ? dev->slot_of[dev->active_idx] : FW_SLOT_NONE; }
uint8_t fw_device_pending(const fw_device_t *dev) { return dev ? dev->pending : 0u; }
uint8_t fw_device_last_error(const fw_device_t *dev) { return dev ? dev->last_error : 0u; }
uint16_t fw_device_rope_mm(const fw_device_t *dev) { return dev ? dev->rope_mm : 0u; }
uint8_t fw_device_table_index(const fw_device_t *dev) { return dev ? dev->tab_idx : 0u; }
uint8_t fw_device_rope_fault(const fw_device_t *dev) { return dev ? dev->rope_fault : 0u; }

void fw_device_board_fault(fw_device_t *dev, uint8_t fault_bits)
{
    if (dev == NULL) {
        return;
    }
    const uint8_t added = (uint8_t)(fault_bits & WIRE_BOARD_FAULTS_KNOWN & (uint8_t)~dev->board_fault);
    if ((added & WIRE_BOARD_FAULT_CLOCK) != 0u) {
        fw_count(dev, FW_COUNTER_CLOCK_FAULTS);
    }
    dev->board_fault = (uint8_t)(dev->board_fault | added);
}

uint8_t fw_device_board_faults(const fw_device_t *dev) { return dev ? dev->board_fault : 0u; }
