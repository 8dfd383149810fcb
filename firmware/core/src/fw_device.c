/*
 * fw_device.c - initialisation, the 5 ms tick (the Petri net and the sparse
 * convolution), input mailboxes, the TX queues and the read-outs.
 *
 * THE NET AND THE CONVOLUTION
 *
 * Every tick n the accepted raw input u[n] (last valid sample, zero after the
 * link timeout, zero inside the deadband) is written into the delay line
 * ring[n mod R]. The convolution reads Q = qualify_ticks later:
 *
 *     y[n] = round( sum_i g_i * ring[n - Q - d_i] / 32768 )
 *
 * A run of nonzero input (an activation) is accepted when it has lasted Q
 * ticks. A run that ends (input back to 0) after fewer than Q ticks is
 * spurious: its samples, all younger than Q ticks and so not yet read, are
 * zeroed in the ring one per tick as the read side reaches them (an
 * interval [zero_from, zero_to) remembers them: O(1) per tick), and it is
 * counted. The convolution therefore only ever
 * sees accepted input, delayed by Q: y is exactly the convolution of the
 * accepted input with the taps, whatever the state, and a state change never
 * makes the output jump.
 *
 * States (read side, r = n - Q):
 *   SHAPE    ring[r] != 0: accepted input is being read;
 *   DRAIN    ring[r] == 0 but an accepted sample is still under a tap
 *            (fewer than max_delay + 1 ticks since the last nonzero read);
 *   QUALIFY  the whole window ring[r - max_delay .. r] is zero, output 0;
 *            a new activation is being stored and qualified, or none.
 * A new activation during DRAIN is qualified the same way while the drain
 * goes on (the state stays DRAIN until either its accepted samples reach the
 * read side - SHAPE - or the drain ends - QUALIFY); if it is spurious it is
 * zeroed and never shows. After the release at tick n_rel (first zero input
 * after an accepted run) the net is back in QUALIFY at tick
 * n_rel + Q + max_delay exactly.
 *
 * Fixed point: input and output Q15 (int16, -32767..32767 = -1..1 of full
 * speed), gains unsigned Q15 (uint16, sum exactly 32768 = 1.0, checked by
 * table validation). Products g_i * x are Q30 in int32 (|g x| <= 2^15 *
 * 32767 < 2^30); they are accumulated in int64. Because the gains are >= 0
 * and sum to 2^15, |acc| <= 2^15 * max|x| < 2^30, and acc / 2^15 is a
 * weighted mean of the window's samples, so it lies within [min x, max x].
 * Rounding: y = floor((acc + 2^14) / 2^15), round to nearest with ties toward
 * +infinity; computed on a biased unsigned value (acc + 2^30 >= 0) so no
 * right shift of a negative number is involved. Rounding a value in
 * [min x, max x] to an integer cannot leave that integer interval, so no
 * saturation is needed; a held input x gives acc = 2^15 x and y = x exactly.
 * Cost: one multiply-accumulate per tap per tick.
 */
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

int fw_device_init(fw_device_t *dev, const fw_port_t *port)
{
    if (dev == NULL) {
        return WIRE_ERR_BAD_REQUEST;
    }
    memset(dev, 0, sizeof *dev);
    if (port != NULL) {
        dev->port = *port;
    }
    dev->tick_us = dev->port.tick_us ? dev->port.tick_us : WIRE_TICK_DEFAULT_PERIOD_US;
    dev->port.tick_us = dev->tick_us;

    uint8_t *def = dev->image[1]; /* scratch for the default image */
    uint16_t dlen = fw_table_default(def, dev->tick_us);
    use_table(dev, 0u, def, dlen, FW_SLOT_NONE);
    memset(dev->image[1], 0, sizeof dev->image[1]);
    dev->slot_of[1] = FW_SLOT_NONE;

    int result = WIRE_ERR_FLASH_ERROR;
    int best = -1;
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
            if (best < 0 || seq > best_seq) {
                best = (int)s;
                best_seq = seq;
                best_len = len;
            }
            result = WIRE_ERR_OK;
        }
    }
    if (best >= 0) {
        use_table(dev, 0u, dev->port.flash_read(dev->port.ctx, (unsigned)best), best_len, (uint8_t)best);
        result = WIRE_ERR_OK;
    }
    dev->active_idx = 0u;
    dev->pending = 0u;
    dev->state = WIRE_STATE_QUALIFY;
    dev->quiet = FW_TICKS_SATURATED;
    dev->idle = 1u;
    dev->sample_age = FW_TICKS_SATURATED;
    dev->telem_decim = 1u;
    dev->xbee.api_mode = 2u;
    dev->last_error = (uint8_t)result;
    dev->magic = FW_DEVICE_MAGIC;
    return result;
}

/* ---------------- input ---------------- */

static uint32_t mail_word(uint32_t old, int16_t v)
{
    uint32_t count = ((old >> 16) + 1u) & 0xFFFFu;
    return (count << 16) | (uint16_t)v;
}

void fw_input_post_bench(fw_device_t *dev, int16_t value_q15)
{
    if (value_q15 < -32767) {
        value_q15 = -32767;
    }
    dev->bench_mail = mail_word(dev->bench_mail, value_q15);
}

void fw_input_post_radio(fw_device_t *dev, int16_t value_q15)
{
    if (value_q15 < -32767) {
        value_q15 = -32767;
    }
    dev->radio_mail = mail_word(dev->radio_mail, value_q15);
}

void fw_device_joystick(fw_device_t *dev, int16_t value_q15)
{
    if (dev != NULL) {
        fw_input_post_bench(dev, value_q15);
    }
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
 * fw_device_tick runs its documented phases (docs/firmware.md, "The tick") in order, each a
 * static inline helper with one call site, so the compiler folds them back into one function:
 * timing (late start), swap, read input, qualify, convolve, state, output, telemetry, timing
 * (long tick). */

/* Timing, at the start: the overrun check "started late" (more than 1/8 period after the
 * previous start: the previous tick ran long or the timer was held off); the start time is
 * kept in last_start. Only with a timer (timer_now and timer_per_tick). */
static inline void tick_timing_start(fw_device_t *dev, uint8_t *overrun)
{
    uint32_t t0 = dev->port.timer_now(dev->port.ctx);
    uint32_t per = dev->port.timer_per_tick;
    if (dev->have_last_start && (uint32_t)(t0 - dev->last_start) > per + per / 8u) {
        *overrun = 1u;
    }
    dev->last_start = t0;
    dev->have_last_start = 1u;
}

/* Timing, at the end: the overrun check "ran longer than one period" (since last_start). */
static inline void tick_timing_end(fw_device_t *dev, uint8_t *overrun)
{
    uint32_t t1 = dev->port.timer_now(dev->port.ctx);
    if ((uint32_t)(t1 - dev->last_start) > dev->port.timer_per_tick) {
        *overrun = 1u;
    }
}

static void swap_table(fw_device_t *dev)
{
    /* Called only when idle (no run being qualified, no spurious samples left
     * to zero: a new qualify time moves the read side) and when no accepted
     * sample was written for more than the new table's qualify time plus its
     * last delay (see the caller): every ring slot the new table can read is
     * already zero, so the history needs no clearing - a memset of the whole
     * ring here would cost more than the rest of the tick. quiet keeps
     * counting; it is a property of the input, not of the table. */
    dev->active_idx = (uint8_t)(dev->active_idx ^ 1u);
    dev->run_len = 0u;
    dev->run_accepted = 0u;
    dev->drain_left = 0u;
    dev->pending = 0u;
}

/* Swap: a pending table comes into force when the net was idle at the end of the last tick,
 * no spurious sample is left to zero, and no accepted sample is younger than the new table's
 * qualify time plus its last delay. */
static inline void tick_swap(fw_device_t *dev)
{
    if (dev->pending && dev->idle && dev->zero_from == dev->zero_to) {
        const fw_taps_t *next = &dev->taps[dev->active_idx ^ 1u]; /* one read of the volatile index */
        if (dev->quiet > (uint32_t)next->qualify_ticks + next->max_delay) {
            swap_table(dev);
        }
    }
}

/* Read input: the newest mailbox sample is held; stale after link_timeout_ticks (a link loss,
 * counted once); inside the deadband it reads 0. */
static inline int16_t tick_read_input(fw_device_t *dev, const fw_taps_t *t)
{
    uint32_t bm = dev->bench_mail;
    uint32_t rm = dev->radio_mail;
    int fresh = 0;
    if ((uint16_t)(bm >> 16) != dev->bench_seen) {
        dev->bench_seen = (uint16_t)(bm >> 16);
        dev->held = (int16_t)(uint16_t)bm;
        fresh = 1;
    }
    if ((uint16_t)(rm >> 16) != dev->radio_seen) {
        dev->radio_seen = (uint16_t)(rm >> 16);
        dev->held = (int16_t)(uint16_t)rm;
        fresh = 1;
    }
    if (fresh) {
        dev->sample_age = 0u;
        dev->link_up = 1u;
    } else if (dev->sample_age != FW_TICKS_SATURATED) {
        dev->sample_age++;
    }
    int16_t x = 0;
    if (dev->sample_age < t->link_timeout_ticks) {
        x = dev->held;
    } else if (dev->link_up) {
        dev->link_up = 0u;
        fw_count(dev, FW_COUNTER_LINK_LOSSES);
    }
    int32_t mag = x < 0 ? -(int32_t)x : (int32_t)x;
    if (mag < (int32_t)t->deadband_q15) {
        x = 0;
    }
    return x;
}

/* Qualify, on the write side: x (already in ring[n]) extends or ends the current run; a run
 * that reaches q ticks is accepted, one that ends before is spurious. */
static inline void tick_qualify(fw_device_t *dev, int16_t x, uint32_t n, uint32_t q)
{
    if (x != 0) {
        if (dev->run_len < UINT16_MAX) { /* saturating */
            dev->run_len++;
        }
        if (!dev->run_accepted && dev->run_len >= q) {
            dev->run_accepted = 1u;
        }
        if (dev->run_accepted) {
            dev->quiet = 0u;
        } else if (dev->quiet != FW_TICKS_SATURATED) {
            dev->quiet++;
        }
    } else {
        if (dev->run_len > 0u && !dev->run_accepted) {
            /* Spurious: the run n-run_len .. n-1 is younger than q ticks, not yet read.
             * Rather than zero it here (up to q stores in one tick), remember it: the read
             * side zeroes each of its samples on reaching it, before any tap reads it (tap
             * delay 0 reads a sample first). An interval still pending is merged: between
             * it and this run there can only be zeros, since an accepted run needs q ticks
             * and the pending interval is younger than q (see docs/firmware.md). */
            if (dev->zero_from == dev->zero_to) {
                dev->zero_from = n - dev->run_len;
            }
            dev->zero_to = n;
            fw_count(dev, FW_COUNTER_SPURIOUS);
        }
        dev->run_len = 0u;
        dev->run_accepted = 0u;
        if (dev->quiet != FW_TICKS_SATURATED) {
            dev->quiet++;
        }
    }
}

/* Convolve, on the read side r = n - q: zero a spurious sample reached for the first time,
 * then y = round(sum_i g_i * ring[r - d_i] / 2^15) (see the header comment). */
static inline int16_t tick_convolve(fw_device_t *dev, const fw_taps_t *t, uint32_t r)
{
    if ((uint32_t)(r - dev->zero_from) < (uint32_t)(dev->zero_to - dev->zero_from)) {
        dev->ring[r & FW_RING_MASK] = 0; /* a spurious sample, reached for the first time */
        if (r + 1u == dev->zero_to) {
            dev->zero_from = dev->zero_to;
        }
    }
    int64_t acc = 0;
    for (uint32_t i = 0; i < t->num_taps; i++) {
        acc += (int64_t)((int32_t)t->gain[i] * (int32_t)dev->ring[(r - t->delay[i]) & FW_RING_MASK]);
    }
    /* |acc| < 2^30 (see the header comment): the biased value is in [0, 2^31). */
    uint64_t biased = (uint64_t)(acc + ((int64_t)1 << 30) + ((int64_t)1 << 14));
    return (int16_t)((int32_t)(uint32_t)(biased >> 15) - (int32_t)32768);
}

/* State: SHAPE while accepted input is read, DRAIN until the last tap has passed it, else
 * QUALIFY; and whether the net is idle for a swap at the next tick. */
static inline void tick_state(fw_device_t *dev, const fw_taps_t *t, uint32_t r)
{
    if (dev->ring[r & FW_RING_MASK] != 0) {
        dev->state = WIRE_STATE_SHAPE;
        dev->drain_left = t->max_delay;
    } else if (dev->drain_left > 0u) {
        dev->state = WIRE_STATE_DRAIN;
        dev->drain_left--;
    } else {
        dev->state = WIRE_STATE_QUALIFY;
    }
    dev->idle = (uint8_t)(dev->run_len == 0u && dev->quiet > (uint32_t)t->qualify_ticks + t->max_delay);
}

/* Output: the shaped command to the DAC. */
static inline void tick_output(fw_device_t *dev, int16_t y)
{
    if (dev->port.dac_write != NULL) {
        dev->port.dac_write(dev->port.ctx, y);
    }
}

/* Telemetry: every telem_decim-th tick one sample (tick, state, input, output) is queued;
 * a full queue drops it, counted. */
static inline void tick_telemetry(fw_device_t *dev, uint32_t n, int16_t x, int16_t y)
{
    if (dev->telem_on) {
        if (++dev->telem_count >= dev->telem_decim) {
            uint8_t p[WIRE_TELEMETRY_SAMPLE_SIZE];
            dev->telem_count = 0u;
            fw_st32(p + WIRE_TELEMETRY_SAMPLE_OFF_TICK, n);
            p[WIRE_TELEMETRY_SAMPLE_OFF_STATE] = dev->state;
            fw_st16(p + WIRE_TELEMETRY_SAMPLE_OFF_INPUT, (uint16_t)x);
            fw_st16(p + WIRE_TELEMETRY_SAMPLE_OFF_OUTPUT, (uint16_t)y);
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
    const int timed = dev->port.timer_now != NULL && dev->port.timer_per_tick != 0u;
    uint8_t overrun = 0u;
    if (timed) {
        tick_timing_start(dev, &overrun);
    }

    tick_swap(dev);
    const fw_taps_t *t = &dev->taps[dev->active_idx];
    const uint32_t n = dev->tick;           /* the write side */
    const uint32_t r = n - t->qualify_ticks; /* the read side */

    int16_t x = tick_read_input(dev, t);
    dev->input = x;
    dev->ring[n & FW_RING_MASK] = x;
    tick_qualify(dev, x, n, t->qualify_ticks);

    int16_t y = tick_convolve(dev, t, r);
    tick_state(dev, t, r);
    dev->output = y;
    dev->tick = n + 1u;

    tick_output(dev, y);
    tick_telemetry(dev, n, x, y);

    if (timed) {
        tick_timing_end(dev, &overrun);
    }
    if (overrun) {
        fw_count(dev, FW_COUNTER_OVERRUNS);
    }
    return y;
}

/* ---------------- read-outs ---------------- */

uint8_t fw_device_state(const fw_device_t *dev) { return dev ? dev->state : 0u; }
int16_t fw_device_input(const fw_device_t *dev) { return dev ? dev->input : 0; }
int16_t fw_device_output(const fw_device_t *dev) { return dev ? dev->output : 0; }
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
