/*
 * fuzz_table.c - libFuzzer harness of table validation (fw_table_validate), and of the tick
 * running every table it accepts.
 *
 * Input: byte 0 configures the run, the rest is the table image.
 *   byte 0 bit 0   write the image's correct CRC-32 into its last 4 bytes first (so the fuzzer
 *                  explores the checks behind the CRC)
 *   byte 0 bit 1   the device tick is the image's own sample_period_us (else the default tick)
 *   byte 0 bit 2   fw_table_validate is also given every shorter prefix of the image
 *
 * Checks, for an image the validator accepts, every bound the tick relies on, recomputed here
 * (docs/firmware.md "Taps table"): 1..CRANE_MAX_TAPS taps, the exact length, the CRC, known
 * flags, the period, delays 0 and strictly increasing below CRANE_RING_TICKS, gains summing to
 * exactly 1.0, link timeout <= link.max_timeout_us and below a nonzero qualify time; for a table
 * set ('TSET', docs/firmware.md "Table sets") the same per table, plus the table count, the
 * walked length, the total taps, a known rope source (NONE only with one table), the robust
 * index, the breakpoints and the hysteresis, reserved 0. A refused image never comes into force.
 * An accepted one is booted from flash (it must come into force with its sequence) and, a single
 * table or a set of one table without a rope source, driven by full-scale bench steps of both
 * signs: the tick invariants of fuzz_common.h and the held-input promises (fuzz_check_held) for
 * that table (a set with a rope source starts in a rope fault: it is booted, not driven).
 */
#include "fuzz_common.h"

static fuzz_board_t board;

/* The length a set image claims by walking its tables (0: it cannot be a set of this build),
 * recomputed independently of fw_table.c. */
static uint32_t set_claimed(const uint8_t *img, uint32_t avail)
{
    if (avail < WIRE_SET_HEADER_SIZE) {
        return 0u;
    }
    uint32_t n = fuzz_ld16(img + WIRE_SET_HDR_OFF_NUM_TABLES);
    if (n == 0u || n > CRANE_MAX_TABLES) {
        return 0u;
    }
    uint32_t pos = WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (n - 1u);
    uint32_t total = 0u;
    for (uint32_t i = 0; i < n; i++) {
        if (pos + WIRE_SET_TABLE_HEAD_SIZE > avail) {
            return 0u;
        }
        uint32_t k = fuzz_ld16(img + pos);
        total += k;
        if (k == 0u || k > CRANE_MAX_TAPS || total > CRANE_SET_MAX_TAPS) {
            return 0u;
        }
        pos += WIRE_SET_TABLE_HEAD_SIZE + WIRE_TABLE_TAP_SIZE * k;
    }
    if ((fuzz_ld16(img + WIRE_TABLE_HDR_OFF_FLAGS) & WIRE_TABLE_FLAG_ACTUATOR) != 0u) {
        if (pos + WIRE_ACT_HEAD_SIZE > avail) {
            return 0u;
        }
        uint32_t axes = fuzz_ld16(img + pos);
        if (axes == 0u || axes > CRANE_AXES) {
            return 0u;
        }
        pos += WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * axes;
    }
    return pos + WIRE_TABLE_CRC_SIZE;
}

/* The actuator blocks of an accepted set (section at sec): every field within
 * table_set.actuator_limits, a nonzero rate crossing full scale within max_full_travel_us. */
static void check_actuator(const uint8_t *sec, uint32_t tick_us)
{
    const uint32_t axes = fuzz_ld16(sec);
    for (uint32_t i = 0; i < axes; i++) {
        const uint8_t *b = sec + WIRE_ACT_HEAD_SIZE + WIRE_ACT_SIZE * i;
        for (uint32_t side = 0; side < 2u; side++) {
            const uint32_t d = fuzz_ld16(b + WIRE_ACT_OFF_DEADBAND_POS_Q15 + 2u * side);
            const uint32_t sc = fuzz_ld16(b + WIRE_ACT_OFF_SCALE_POS_Q15 + 2u * side);
            FUZZ_CHECK(d <= WIRE_ACT_DEADBAND_MAX_Q15, "accepted dead band %u", d);
            FUZZ_CHECK(sc >= WIRE_ACT_SCALE_MIN_Q15 && sc <= WIRE_ACT_SCALE_MAX_Q15, "accepted scale %u", sc);
        }
        const uint32_t on = fuzz_ld16(b + WIRE_ACT_OFF_ENGAGE_Q15);
        const uint32_t off = fuzz_ld16(b + WIRE_ACT_OFF_RELEASE_Q15);
        const uint64_t rate = fuzz_ld16(b + WIRE_ACT_OFF_RATE_Q15_PER_TICK);
        FUZZ_CHECK(on >= 1u && on <= WIRE_ACT_ENGAGE_MAX_Q15 && off < on, "accepted engage %u release %u", on, off);
        FUZZ_CHECK(rate == 0u || rate * (WIRE_ACT_MAX_FULL_TRAVEL_US / tick_us) >= 32767u, "accepted rate %llu",
                   (unsigned long long)rate);
    }
}

/* One table's taps (n at tap0): delays 0, strictly increasing, in the ring; gains sum 1.0. */
static void check_taps(const uint8_t *tap0, uint32_t n)
{
    uint64_t gains = 0u;
    for (uint32_t k = 0; k < n; k++) {
        const uint8_t *tap = tap0 + WIRE_TABLE_TAP_SIZE * k;
        uint32_t d = fuzz_ld16(tap + WIRE_TAP_OFF_DELAY_TICKS);
        if (k == 0u) {
            FUZZ_CHECK(d == 0u, "accepted first delay %u", d);
        } else {
            uint32_t prev = fuzz_ld16(tap - WIRE_TABLE_TAP_SIZE + WIRE_TAP_OFF_DELAY_TICKS);
            FUZZ_CHECK(d > prev, "accepted delay %u after %u", d, prev);
        }
        FUZZ_CHECK(d < CRANE_RING_TICKS, "accepted delay %u", d);
        gains += fuzz_ld16(tap + WIRE_TAP_OFF_GAIN_Q15);
    }
    FUZZ_CHECK(gains == WIRE_TABLE_GAIN_ONE_Q15, "accepted a gain sum of %llu", (unsigned long long)gains);
}

/* The bounds of an accepted set (the common header fields are checked by check_accepted). */
static void check_accepted_set(const uint8_t *img, uint32_t len, uint32_t tick_us)
{
    FUZZ_CHECK(fuzz_ld16(img + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION) == WIRE_SET_LAYOUT_VERSION, "accepted set version");
    FUZZ_CHECK(set_claimed(img, len) == len, "accepted a set of %u bytes", len);
    const uint32_t n = fuzz_ld16(img + WIRE_SET_HDR_OFF_NUM_TABLES);
    uint32_t pos = WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (n - 1u);
    for (uint32_t i = 0; i < n; i++) {
        uint32_t k = fuzz_ld16(img + pos);
        check_taps(img + pos + WIRE_SET_TABLE_HEAD_SIZE, k);
        pos += WIRE_SET_TABLE_HEAD_SIZE + WIRE_TABLE_TAP_SIZE * k;
    }
    if ((fuzz_ld16(img + WIRE_TABLE_HDR_OFF_FLAGS) & WIRE_TABLE_FLAG_ACTUATOR) != 0u) {
        check_actuator(img + pos, tick_us); /* the section follows the tables */
    }
    const uint32_t src = img[WIRE_SET_HDR_OFF_ROPE_SOURCE];
    FUZZ_CHECK(src == WIRE_ROPE_SRC_NONE || src == WIRE_ROPE_SRC_ADC || src == WIRE_ROPE_SRC_COMMAND ||
                   src == WIRE_ROPE_SRC_RADIO, "accepted rope source %u", src);
    FUZZ_CHECK(src != WIRE_ROPE_SRC_NONE || n == 1u, "accepted %u tables without a rope source", n);
    FUZZ_CHECK(img[WIRE_SET_HDR_OFF_ROBUST_INDEX] < n, "accepted robust index %u", img[WIRE_SET_HDR_OFF_ROBUST_INDEX]);
    FUZZ_CHECK(img[WIRE_SET_HDR_OFF_RESERVED] == 0u, "accepted reserved bits");
    FUZZ_CHECK((img[WIRE_SET_HDR_OFF_UNSHAPED_AXES] >> CRANE_AXES) == 0u, "accepted unshaped axes 0x%02x of %u axes",
               img[WIRE_SET_HDR_OFF_UNSHAPED_AXES], (unsigned)CRANE_AXES);
    const uint32_t h = fuzz_ld16(img + WIRE_SET_HDR_OFF_HYSTERESIS_MM);
    uint32_t prev = 0u;
    for (uint32_t i = 0; i + 1u < n; i++) {
        uint32_t b = fuzz_ld16(img + WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * i);
        FUZZ_CHECK(b > prev && 2u * h < b - prev, "accepted breakpoint %u after %u (hysteresis %u)", b, prev, h);
        prev = b;
    }
}

/* The bounds, recomputed independently of fw_table.c. */
static void check_accepted(const uint8_t *img, uint32_t len, uint32_t tick_us)
{
    if (fuzz_ld32(img + WIRE_TABLE_HDR_OFF_MAGIC) == WIRE_SET_MAGIC) {
        check_accepted_set(img, len, tick_us);
        goto common;
    }
    {
        uint32_t n = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_NUM_TAPS);
        FUZZ_CHECK(n >= 1u && n <= CRANE_MAX_TAPS, "accepted %u taps", n);
        FUZZ_CHECK(len == WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_TAP_SIZE * n + WIRE_TABLE_CRC_SIZE, "accepted %u bytes",
                   len);
        FUZZ_CHECK(fuzz_ld32(img + WIRE_TABLE_HDR_OFF_MAGIC) == WIRE_TABLE_MAGIC, "accepted a bad magic");
        FUZZ_CHECK(fuzz_ld16(img + WIRE_TABLE_HDR_OFF_LAYOUT_VERSION) == WIRE_TABLE_LAYOUT_VERSION, "accepted version");
        check_taps(img + WIRE_TABLE_HEADER_SIZE, n);
    }
common:
    FUZZ_CHECK(fuzz_ld32(img + len - WIRE_TABLE_CRC_SIZE) == fw_crc32(img, len - WIRE_TABLE_CRC_SIZE),
               "accepted a bad CRC");
    uint16_t flags = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_FLAGS);
    const int is_set = fuzz_ld32(img + WIRE_TABLE_HDR_OFF_MAGIC) == WIRE_SET_MAGIC;
    FUZZ_CHECK((flags & ~(is_set ? WIRE_SET_FLAGS_KNOWN : WIRE_TABLE_FLAGS_KNOWN)) == 0u, "accepted flags 0x%04x", flags);

    FUZZ_CHECK(fuzz_ld32(img + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US) == tick_us, "accepted another period");
    uint64_t q = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    uint64_t lt = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_LINK_TIMEOUT_TICKS);
    FUZZ_CHECK(lt * tick_us <= WIRE_LINK_MAX_TIMEOUT_US, "accepted a link timeout of %llu us",
               (unsigned long long)(lt * tick_us));
    FUZZ_CHECK(q == 0u || lt < q, "accepted link timeout %llu with qualify %llu", (unsigned long long)lt,
               (unsigned long long)q);
}

/* Boot the image from flash and drive the tick with full-scale steps. */
static void run_accepted(const uint8_t *img, uint32_t len, uint32_t tick_us)
{
    fuzz_board_init(&board, img, len, tick_us, 1, 0u);
    FUZZ_CHECK(board.init_rc == WIRE_ERR_OK, "boot refused an accepted table: %d", board.init_rc);
    FUZZ_CHECK(fw_device_active_slot(&board.dev) == 0u, "slot %u in force", fw_device_active_slot(&board.dev));
    FUZZ_CHECK(fw_device_active_sequence(&board.dev) == fuzz_ld32(img + WIRE_TABLE_HDR_OFF_SEQUENCE),
               "sequence %u in force", fw_device_active_sequence(&board.dev));
    const uint8_t *tap0 = img + WIRE_TABLE_HEADER_SIZE;
    uint32_t n = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_NUM_TAPS);
    if (fuzz_ld32(img + WIRE_TABLE_HDR_OFF_MAGIC) == WIRE_SET_MAGIC) {
        if (img[WIRE_SET_HDR_OFF_ROPE_SOURCE] != WIRE_ROPE_SRC_NONE) {
            return; /* no rope length comes: a rope fault, nothing drives */
        }
        tap0 = img + WIRE_SET_HEADER_SIZE + WIRE_SET_TABLE_HEAD_SIZE; /* the one table */
        n = fuzz_ld16(img + WIRE_SET_HEADER_SIZE);
    }
    uint32_t d = fuzz_ld16(tap0 + WIRE_TABLE_TAP_SIZE * (n - 1u) + WIRE_TAP_OFF_DELAY_TICKS);
    uint32_t q = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_QUALIFY_TICKS);
    uint16_t flags = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_FLAGS);
    /* Phases: +full, -full (the largest change, 65534), a value near the deadband, release.
     * Each long enough for the held checks where that fits in the budget of ticks. */
    uint32_t hold = q + d + 3u;
    if (hold > 600u) {
        hold = 600u;
    }
    uint16_t deadband = fuzz_ld16(img + WIRE_TABLE_HDR_OFF_DEADBAND_Q15);
    int32_t near = deadband > 32767u ? 32767 : (int32_t)deadband;
    const int16_t phase[4] = {32767, -32767, (int16_t)near, 0};
    fuzz_track_t t;
    fuzz_track_init(&t, &board.dev);
    for (unsigned p = 0; p < 4u; p++) {
        for (uint32_t i = 0; i < hold; i++) {
            if (phase[p] != 0) {
                fw_device_joystick(&board.dev, phase[p]);
            }
            int16_t y = fw_device_tick(&board.dev);
            fuzz_check_tick(&t, &board.dev, y);
            fuzz_check_held(&t, fw_device_axis_command(&board.dev, 0u), q, d, flags);
            fuzz_check_counters(&t, &board.dev, 0);
        }
    }
}

/* The length an image's header claims, read here apart from the core (wire_gen.h's layout): a
 * taps table's WIRE_TABLE_BYTES(num_taps); a set's header, breakpoints, each table's head and
 * taps, and the CRC, as far as the first k bytes hold the table heads (else 0: unknown). */
static uint32_t claimed_len(const uint8_t *img, uint32_t k)
{
    if (k < WIRE_TABLE_HEADER_SIZE) {
        return 0u;
    }
    if (fuzz_ld32(img + WIRE_SET_HDR_OFF_MAGIC) != WIRE_SET_MAGIC) {
        return WIRE_TABLE_BYTES(fuzz_ld16(img + WIRE_TABLE_HDR_OFF_NUM_TAPS));
    }
    if (k < WIRE_SET_HEADER_SIZE) {
        return 0u;
    }
    uint32_t n = fuzz_ld16(img + WIRE_SET_HDR_OFF_NUM_TABLES);
    if (n == 0u) {
        return 0u;
    }
    uint32_t pos = WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * (n - 1u);
    for (uint32_t i = 0; i < n; i++) {
        if (pos + WIRE_SET_TABLE_HEAD_SIZE > k) {
            return 0u;
        }
        pos += WIRE_SET_TABLE_HEAD_SIZE + WIRE_TABLE_TAP_SIZE * fuzz_ld16(img + pos + WIRE_SET_TAB_OFF_NUM_TAPS);
    }
    return pos + WIRE_TABLE_CRC_SIZE;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1u || size - 1u > FUZZ_SLOT_BYTES) {
        return 0;
    }
    uint8_t cfg = data[0];
    uint32_t len = (uint32_t)(size - 1u);
    static uint8_t img[FUZZ_SLOT_BYTES];
    memcpy(img, data + 1, len);
    if ((cfg & 1u) && len >= WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_CRC_SIZE) {
        fuzz_st32(img + len - WIRE_TABLE_CRC_SIZE, fw_crc32(img, len - WIRE_TABLE_CRC_SIZE));
    }
    uint32_t tick_us = WIRE_TICK_DEFAULT_PERIOD_US;
    if ((cfg & 2u) && len >= WIRE_TABLE_HEADER_SIZE) {
        tick_us = fuzz_ld32(img + WIRE_TABLE_HDR_OFF_SAMPLE_PERIOD_US);
    }
    if (cfg & 4u) {
        for (uint32_t k = 0; k < len; k++) {
            /* A prefix is accepted only at the length its own header claims (a taps table's tap
             * count, or a set's tables: a set whose CRC also holds at a shorter length it claims
             * is a valid set of its own), never shorter, and never without its CRC. */
            int rc = fw_table_validate(img, k, tick_us);
            FUZZ_CHECK(rc != WIRE_ERR_OK || k == claimed_len(img, k), "prefix of %u bytes accepted", k);
        }
    }
    int rc = fw_table_validate(img, len, tick_us);
    FUZZ_CHECK(rc >= WIRE_ERR_OK && rc < WIRE_ERR_COUNT, "validate returned %d", rc);
    FUZZ_CHECK(fw_table_validate(img, len, tick_us) == rc, "validate is not a function of its input");
    if (rc != WIRE_ERR_OK) {
        /* A refused image never comes into force: a board booting it runs no slot. */
        /* (Only when the slot holds exactly the image: boot reads the length the header claims,
         * so a longer image's valid prefix, or a shorter one padded with erased bytes, may boot.) */
        uint32_t claimed = len >= WIRE_TABLE_HEADER_SIZE ? fuzz_ld16(img + WIRE_TABLE_HDR_OFF_NUM_TAPS) : 0u;
        int exact = claimed == 0u || claimed > CRANE_MAX_TAPS || len == WIRE_TABLE_BYTES(claimed);
        if (len >= WIRE_TABLE_HEADER_SIZE && fuzz_ld32(img + WIRE_TABLE_HDR_OFF_MAGIC) == WIRE_SET_MAGIC) {
            const uint32_t walked = set_claimed(img, len);
            exact = walked == 0u || walked == len; /* boot reads the length the walk claims */
        }
        if (exact && tick_us >= WIRE_TICK_MIN_US && tick_us <= WIRE_TICK_MAX_US) {
            fuzz_board_init(&board, img, len, tick_us, 1, 0u);
            FUZZ_CHECK(fw_device_active_slot(&board.dev) == FW_SLOT_NONE, "refused image (%d) in force", rc);
            FUZZ_CHECK(board.init_rc != WIRE_ERR_OK, "refused image (%d) but init OK", rc);
        }
        return 0;
    }
    check_accepted(img, len, tick_us);
    if (tick_us >= WIRE_TICK_MIN_US && tick_us <= WIRE_TICK_MAX_US) {
        run_accepted(img, len, tick_us);
    }
    return 0;
}
