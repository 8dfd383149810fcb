/* test_io.c - XBee I/O sample frames (API 0x82/0x83) as joystick input: decoding, the
 * 10-bit ADC to Q15 conversion (rounding, saturation, calibration), the deadband, the enable
 * and stop DIO lines, several samples per frame, and every malformed case dropped and counted.
 * Frames are written out by hand here (big-endian fields of the XBee manual), independent of
 * the core's decoder; expected Q15 values are computed in the test from the written formula. */
#include "fw_test_util.h"

static tdev_t T;

/* A one-tap table (output = input) with an ADC calibration and a deadband, in force. */
static void load_adc_table(uint16_t centre, uint16_t span, uint16_t deadband)
{
    uint8_t b[64];
    const uint16_t dl[1] = {0}, g[1] = {32768};
    uint32_t len = make_table(b, 1, dl, g, 0, deadband, 20, 1);
    put16(b + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB, centre);
    put16(b + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB, span);
    reseal(b, len);
    assert_int_equal(load_via_protocol(&T, b, len), 0);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    tdev_pair(&T, 0); /* paired with TEST_REMOTE64, the source make_io writes */
}

/* Send one single-sample joystick frame (mode 2) and return the input of the next tick. */
static int16_t input_of(uint16_t raw, uint16_t dio)
{
    uint8_t d[64], x[160];
    uint32_t n = make_io(d, 1, 1, MASK_JOY, &dio, &raw);
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    fw_device_tick(&T.dev);
    return fw_device_input(&T.dev);
}

/* The written rule: round((raw - c) * 32767 / span), halves away from zero, clamped to +-32767. */
static int32_t expect_q15(int32_t raw, int32_t c, int32_t span)
{
    int32_t m = raw - c;
    int32_t a = m < 0 ? -m : m;
    int64_t twice = 2 * (int64_t)a * 32767; /* compare 2 * a * 32767 / span with k + 1/2 */
    int64_t q = twice / (2 * span);
    if (twice - q * 2 * span >= span) {
        q++;
    }
    if (q > 32767) {
        q = 32767;
    }
    return m < 0 ? (int32_t)-q : (int32_t)q;
}

static void conversion_boundaries(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    const struct { uint16_t raw; int16_t q; } cases[] = {
        {512, 0},      {912, 32767},  {112, -32767}, /* centre and the calibrated ends */
        {913, 32767},  {1023, 32767}, {111, -32767}, {0, -32767}, /* past the ends: saturated */
        {513, 82},     {511, -82},    /* 32767 / 400 = 81.92 */
        {712, 16384},  {312, -16384}, /* 16383.5: the tie goes away from zero, both sides */
        {911, 32685},  {113, -32685}, /* 399 * 32767 / 400 = 32685.08 */
    };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        assert_int_equal(expect_q15(cases[i].raw, 512, 400), cases[i].q); /* the table is the rule */
        assert_int_equal(input_of(cases[i].raw, DIO_DRIVE), cases[i].q);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), sizeof cases / sizeof cases[0]);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 0);
}

/* Every 10-bit reading under several calibrations (odd and even spans, the widest and the
 * narrowest allowed) against the written rule: never -32768, symmetric about the centre. */
static void conversion_exhaustive(void **st)
{
    (void)st;
    const uint16_t cal[][2] = {{512, 400}, {511, 511}, {300, 64}, {959, 64}, {600, 333}};
    for (unsigned c = 0; c < sizeof cal / sizeof cal[0]; c++) {
        tdev_new(&T);
        load_adc_table(cal[c][0], cal[c][1], 0);
        for (uint32_t raw = 0; raw <= WIRE_IO_ADC_MAX_LSB; raw++) {
            int16_t got = input_of((uint16_t)raw, DIO_DRIVE);
            assert_int_equal(got, expect_q15((int32_t)raw, cal[c][0], cal[c][1]));
            assert_true(got != INT16_MIN);
        }
    }
}

/* The table's deadband applies to the converted value: below it 0, at it passed. */
static void deadband_on_adc(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 164); /* raw 514 -> 163.8 -> 164; raw 513 -> 82 */
    assert_int_equal(input_of(513, DIO_DRIVE), 0);
    assert_int_equal(input_of(511, DIO_DRIVE), 0);
    assert_int_equal(input_of(514, DIO_DRIVE), 164);
    assert_int_equal(input_of(510, DIO_DRIVE), -164);
    tdev_new(&T);
    load_adc_table(512, 400, 165);
    assert_int_equal(input_of(514, DIO_DRIVE), 0);
    assert_int_equal(input_of(515, DIO_DRIVE), expect_q15(515, 512, 400));
}

/* Without a calibration (span 0: the erased-flash default and every table that leaves it out)
 * an I/O frame is dropped and counted; the data-frame joystick is unaffected. */
static void uncalibrated_table_drops(void **st)
{
    (void)st;
    tdev_new(&T);
    load_one_tap(&T);
    assert_int_equal(input_of(900, DIO_DRIVE), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 1);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 0);
    tdev_new(&T); /* the built-in default table (NO_DRIVE, span 0) */
    assert_int_equal(input_of(900, DIO_DRIVE), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 1);
}

/* ENABLE from DIO1 (held = 0), STOP from DIO2 (pressed or broken = 1). */
static void enable_and_stop_lines(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    assert_int_equal(input_of(912, DIO_DRIVE), 32767);
    assert_int_equal(input_of(912, DIO_NO_ENABLE), 0);             /* dead-man released */
    assert_int_equal(input_of(912, DIO_STOP), 0);                  /* STOP pressed */
    assert_int_equal(input_of(912, DIO_STOP | DIO_NO_ENABLE), 0);
    assert_int_equal(input_of(912, 0xFFFFu & ~(DIO_NO_ENABLE | DIO_STOP)), 32767); /* other lines ignored */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 5);
}

/* IT > 1: the newest sample gives the value; STOP if any sample shows it, ENABLE only if all do. */
static void several_samples_per_frame(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    uint8_t d[128], x[300];
    const uint16_t adc[3] = {600, 700, 812};
    const uint16_t dio_ok[3] = {DIO_DRIVE, DIO_DRIVE, DIO_DRIVE};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 3, MASK_JOY, dio_ok, adc), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), expect_q15(812, 512, 400));
    const uint16_t dio_stop_first[3] = {DIO_STOP, DIO_DRIVE, DIO_DRIVE};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 3, MASK_JOY, dio_stop_first, adc), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0);
    const uint16_t dio_gap[3] = {DIO_DRIVE, DIO_NO_ENABLE, DIO_DRIVE};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 3, MASK_JOY, dio_gap, adc), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0);
    /* the largest count accepted, then one more */
    uint16_t many[WIRE_IO_MAX_SAMPLES + 1], dios[WIRE_IO_MAX_SAMPLES + 1];
    for (unsigned i = 0; i <= WIRE_IO_MAX_SAMPLES; i++) {
        many[i] = (uint16_t)(520 + i);
        dios[i] = DIO_DRIVE;
    }
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, WIRE_IO_MAX_SAMPLES, MASK_JOY, dios, many), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), expect_q15(520 + WIRE_IO_MAX_SAMPLES - 1, 512, 400));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 4);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 0);
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, WIRE_IO_MAX_SAMPLES + 1, MASK_JOY, dios, many), 2));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), 1);
}

/* Other ADC channels and DIO lines may be sampled too: the joystick value is A0's. */
static void other_channels_skipped(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    uint8_t d[128], x[300];
    const uint32_t mask = MASK_JOY | (1u << (9 + 3)) | (1u << (9 + 5)) | (1u << 7); /* + A3, A5, D7 */
    const uint16_t adc[6] = {300, 1000, 5, 912, 0, 1023};
    const uint16_t dio[2] = {1u << 7, DIO_DRIVE};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 2, mask, dio, adc), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 32767); /* the second sample's A0 = 912 */
    fw_device_set_api_mode(&T.dev, 1);               /* the same in API mode 1 */
    const uint16_t adc2[6] = {300, 1000, 5, 312, 0, 1023};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 2, mask, dio, adc2), 1));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), -16384);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 2);
}

/* Channels right after the joystick's (A1, A2): the value is still A0's, and every channel's
 * value is range-checked, not only the joystick's; a frame is read to its own end only (the
 * bytes a longer earlier frame left in the buffer behind it are not samples). */
static void neighbouring_channels_read_in_place(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    uint8_t d[128], x[300];
    const uint32_t mask = MASK_JOY | (1u << (9 + 1)) | (1u << (9 + 2)); /* A0, A1, A2 */
    const uint16_t dio[2] = {DIO_DRIVE, DIO_DRIVE};
    const uint16_t adc[6] = {700, 100, 900, 812, 3, 1023};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 2, mask, dio, adc), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), expect_q15(812, 512, 400));
    for (unsigned bad = 0; bad < 6; bad++) { /* any one value above 1023 drops the frame */
        uint16_t v[6];
        memcpy(v, adc, sizeof v);
        v[bad] = 1024;
        const uint32_t before = fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED);
        feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 2, mask, dio, v), 2));
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), before + 1);
    }
    /* a long frame of 0xFF bytes (dropped: not a frame type the board takes), then a valid one */
    memset(d, 0xFF, sizeof d);
    d[0] = 0x8A; /* modem status, padded: dropped */
    feed_radio(&T, x, make_xbee(x, d, 100, 2));
    const uint16_t adc1[3] = {612, 100, 900};
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 1, mask, dio, adc1), 2));
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), expect_q15(612, 512, 400));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 2);
}

/* Only the four frame types are decoded: a frame of another type (modem status 0x8A, TX status
 * 0x89, AT response 0x88) whose bytes after a 16-bit-source header would read as a valid I/O
 * sample is dropped as a frame (radio_dropped), never decoded (which would count it foreign). */
static void other_frame_types_are_never_decoded(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    uint8_t d[128], x[300];
    const uint16_t dio[1] = {DIO_DRIVE}, adc[1] = {912};
    const uint8_t types[3] = {0x8A, 0x89, 0x88};
    for (unsigned i = 0; i < 3; i++) {
        uint32_t n = make_io(d, 0, 1, MASK_JOY, dio, adc); /* 0x83 layout */
        d[0] = types[i];
        const uint32_t drop0 = fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED);
        feed_radio(&T, x, make_xbee(x, d, n, 2));
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), drop0 + 1u);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_FOREIGN), 0);
    }
}

/* Malformed I/O frames: dropped and counted one each, input stays 0. */
static void malformed_frames_dropped(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    uint8_t d[128], x[300];
    const uint16_t adc[2] = {912, 912}, dio[2] = {DIO_DRIVE, DIO_DRIVE}, big[1] = {1024};
    uint32_t k = 0;
    const uint32_t masks[] = {
        MASK_JOY & ~(1u << (9 + WIRE_IO_ADC_CHANNEL)), /* no A0 */
        MASK_JOY & ~(1u << WIRE_IO_ENABLE_DIO),        /* no enable line */
        MASK_JOY & ~(1u << WIRE_IO_STOP_DIO),          /* no stop line */
        MASK_JOY | 0x8000u,                            /* reserved bit */
    };
    for (unsigned i = 0; i < sizeof masks / sizeof masks[0]; i++) {
        feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 1, masks[i], dio, adc), 2));
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    }
    uint32_t n = make_io(d, 1, 0, MASK_JOY, dio, adc); /* count 0 */
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    n = make_io(d, 1, 1, MASK_JOY, dio, big); /* an 11-bit value */
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    n = make_io(d, 1, 2, MASK_JOY, dio, adc); /* count says 2, one byte short */
    feed_radio(&T, x, make_xbee(x, d, n - 1, 2));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    n = make_io(d, 1, 2, MASK_JOY, dio, adc); /* count says 2, the frame ends where sample 2 starts */
    feed_radio(&T, x, make_xbee(x, d, n - 4u, 2)); /* (a sample: DIO word and A0, 4 bytes) */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    feed_radio(&T, x, make_xbee(x, d, n - 3u, 2)); /* ... or one byte into its DIO word */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    n = make_io(d, 1, 1, MASK_JOY, dio, adc); /* one byte too many */
    d[n] = 0;
    feed_radio(&T, x, make_xbee(x, d, n + 1, 2));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    feed_radio(&T, x, make_xbee(x, d, 11 + 2, 2)); /* header, no mask */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    d[0] = 0x83;
    feed_radio(&T, x, make_xbee(x, d, 3, 2)); /* 0x83 shorter than its source */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_DROPPED), ++k);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_input(&T.dev), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 0);
}

/* The same pairing rules as data frames: an I/O frame from another 64-bit source, from a
 * 16-bit source, or with a broadcast bit in its RX options moves nothing and is counted. */
static void pairing_rules(void **st)
{
    (void)st;
    tdev_new(&T);
    load_adc_table(512, 400, 0);
    uint8_t d[64], x[160];
    const uint16_t raw = 912, dio = DIO_DRIVE;
    uint32_t samples = fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES);
    uint32_t n = make_io(d, 1, 1, MASK_JOY, &dio, &raw);
    d[8] ^= 0x01u; /* another remote: the last byte of its address differs */
    for (int k = 0; k < 200; k++) {
        feed_radio(&T, x, make_xbee(x, d, n, 2));
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_input(&T.dev), 0);
        assert_int_equal(fw_device_output(&T.dev), 0);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_FOREIGN), 200);
    n = make_io(d, 0, 1, MASK_JOY, &dio, &raw); /* a 16-bit source: never paired */
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_FOREIGN), 201);
    const uint8_t opts[2] = {WIRE_RX_OPT_ADDRESS_BROADCAST, WIRE_RX_OPT_PAN_BROADCAST};
    for (unsigned i = 0; i < 2; i++) { /* the paired remote, but sent to broadcast */
        n = make_io(d, 1, 1, MASK_JOY, &dio, &raw);
        d[10] = opts[i];
        feed_radio(&T, x, make_xbee(x, d, n, 2));
        fw_device_tick(&T.dev);
        assert_int_equal(fw_device_input(&T.dev), 0);
        assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_BROADCAST), i + 1u);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), samples);
    assert_int_equal(input_of(912, DIO_DRIVE), 32767); /* the paired remote, unicast: drives */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), samples + 1u);
}

/* A table with a calibration out of bounds is refused with BAD_ADC_CAL at COMMIT. */
static void calibration_validated(void **st)
{
    (void)st;
    const struct { uint16_t c, s; int err; } cases[] = {
        {0, 0, WIRE_ERR_OK},           {512, 0, WIRE_ERR_BAD_ADC_CAL},
        {512, WIRE_IO_SPAN_MIN_LSB - 1, WIRE_ERR_BAD_ADC_CAL}, {512, WIRE_IO_SPAN_MIN_LSB, WIRE_ERR_OK},
        {400, 400, WIRE_ERR_OK},       {399, 400, WIRE_ERR_BAD_ADC_CAL},
        {623, 400, WIRE_ERR_OK},       {624, 400, WIRE_ERR_BAD_ADC_CAL},
        {511, 511, WIRE_ERR_OK},       {512, 512, WIRE_ERR_BAD_ADC_CAL},
        {0xFFFF, 0xFFFF, WIRE_ERR_BAD_ADC_CAL},
    };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        uint8_t b[64];
        const uint16_t dl[1] = {0}, g[1] = {32768};
        uint32_t len = make_table(b, 1, dl, g, 0, 0, 20, 1);
        put16(b + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB, cases[i].c);
        put16(b + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB, cases[i].s);
        reseal(b, len);
        assert_int_equal(fw_table_validate(b, len, TICK_US), cases[i].err);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(conversion_boundaries),
        cmocka_unit_test(conversion_exhaustive),
        cmocka_unit_test(deadband_on_adc),
        cmocka_unit_test(uncalibrated_table_drops),
        cmocka_unit_test(enable_and_stop_lines),
        cmocka_unit_test(several_samples_per_frame),
        cmocka_unit_test(other_channels_skipped),
        cmocka_unit_test(neighbouring_channels_read_in_place),
        cmocka_unit_test(other_frame_types_are_never_decoded),
        cmocka_unit_test(malformed_frames_dropped),
        cmocka_unit_test(pairing_rules),
        cmocka_unit_test(calibration_validated),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
