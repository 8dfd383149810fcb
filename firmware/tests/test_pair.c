/* test_pair.c - the pairing record on a port of the test's own: flash that fails on demand
 * (erase, program, or a read-back that differs), a port with fewer than two pairing slots, a
 * slot beyond the pairing slots holding a valid record, a port whose flash stops the tick, and
 * a teach-in by an I/O sample frame. The record images are written here from wire.json's layout
 * (generated offsets), with the test's own CRC-32; the expected outcomes are the rules of
 * docs/firmware.md "Pairing and replay". */
#include "fw_test_util.h"

#define NSLOT 5u /* 0, 1: tables; 2, 3: pairing records; 4: a slot beyond them */
#define FSLOT 512u

enum { FAIL_NONE, FAIL_ERASE, FAIL_PROGRAM, FAIL_READBACK };

typedef struct fake {
    uint8_t mem[NSLOT][FSLOT];
    uint8_t bad[FSLOT];     /* what a read-back of a failing slot shows */
    int fail;               /* FAIL_*: applies to the pairing slots 2 and 3 */
    unsigned erases[NSLOT]; /* erase calls per slot */
    /* Bytes the radio delivers while a pairing record is being programmed (the radio ISR runs
     * during the write on a port whose flash does not stop interrupts); fed once. */
    const uint8_t *isr_bytes;
    uint32_t isr_len;
} fake_t;

static fake_t F;
static fw_port_t P;
static tdev_t T; /* its dev runs on P; its native port is unused */
static uint8_t isr_buf[160];

static int f_erase(void *ctx, unsigned slot)
{
    fake_t *f = ctx;
    if (slot >= NSLOT) {
        return -1;
    }
    f->erases[slot]++;
    if (f->fail == FAIL_ERASE && (slot == 2u || slot == 3u)) {
        return -1;
    }
    memset(f->mem[slot], 0xFF, FSLOT);
    return 0;
}

static int f_program(void *ctx, unsigned slot, uint32_t off, const uint8_t *d, uint32_t n)
{
    fake_t *f = ctx;
    if (slot >= NSLOT || off > FSLOT || n > FSLOT - off) {
        return -1;
    }
    if (f->fail == FAIL_PROGRAM && (slot == 2u || slot == 3u)) {
        return -1;
    }
    for (uint32_t i = 0; i < n; i++) {
        f->mem[slot][off + i] &= d[i]; /* NOR: programming only clears bits */
    }
    if ((slot == 2u || slot == 3u) && f->isr_len > 0u) {
        const uint32_t len = f->isr_len;
        f->isr_len = 0u;
        feed_radio(&T, f->isr_bytes, len);
    }
    return 0;
}

static const uint8_t *f_read(void *ctx, unsigned slot)
{
    fake_t *f = ctx;
    if (slot >= NSLOT) {
        return NULL;
    }
    if (f->fail == FAIL_READBACK && (slot == 2u || slot == 3u)) {
        memcpy(f->bad, f->mem[slot], FSLOT);
        f->bad[WIRE_PAIR_OFF_ADDR64] ^= 0x01u; /* one bit that did not program */
        return f->bad;
    }
    return f->mem[slot];
}

static void boot(void)
{
    fw_device_init(&T.dev, &P);
}

/* A fresh erased fake flash and a port with two pairing slots whose flash does not stall. */
static void fresh(void)
{
    memset(&F, 0, sizeof F);
    memset(F.mem, 0xFF, sizeof F.mem);
    memset(&P, 0, sizeof P);
    P.ctx = &F;
    P.slot_size = FSLOT;
    P.flash_erase = f_erase;
    P.flash_program = f_program;
    P.flash_read = f_read;
    P.tick_us = TICK_US;
    P.pair_slots = 2u;
    memset(&T, 0, sizeof T);
    boot();
}

static void put64(uint8_t *p, uint64_t v)
{
    put32(p, (uint32_t)v);
    put32(p + 4, (uint32_t)(v >> 32));
}

static uint64_t get64(const uint8_t *p)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--) {
        v = (v << 8) | p[i];
    }
    return v;
}

/* A valid record image in slot `slot`, written straight into the fake flash. */
static void plant_record(unsigned slot, uint16_t flags, uint64_t addr, uint16_t session, uint32_t sequence)
{
    uint8_t *r = F.mem[slot];
    memset(r, 0xFF, FSLOT);
    memset(r, 0, WIRE_PAIR_SIZE);
    put32(r + WIRE_PAIR_OFF_MAGIC, WIRE_PAIR_MAGIC);
    put16(r + WIRE_PAIR_OFF_LAYOUT_VERSION, WIRE_PAIR_LAYOUT_VERSION);
    put16(r + WIRE_PAIR_OFF_FLAGS, flags);
    put64(r + WIRE_PAIR_OFF_ADDR64, addr);
    put16(r + WIRE_PAIR_OFF_SESSION, session);
    put32(r + WIRE_PAIR_OFF_SEQUENCE, sequence);
    put32(r + WIRE_PAIR_OFF_CRC32, ref_crc32(r, WIRE_PAIR_OFF_CRC32));
}

typedef struct pair_get {
    uint8_t status, paired, session_known, teach, slot;
    uint64_t addr64;
    uint16_t session;
    uint32_t sequence;
} pair_get_t;

static pair_get_t pair_get(void)
{
    uint8_t rep[64];
    assert_int_equal(transact(&T, WIRE_CMD_PAIR_GET, 3, NULL, 0, rep), WIRE_PAIR_GET_REP_SIZE);
    pair_get_t g;
    g.status = rep[WIRE_PAIR_GET_REP_OFF_STATUS];
    g.paired = rep[WIRE_PAIR_GET_REP_OFF_PAIRED];
    g.addr64 = get64(rep + WIRE_PAIR_GET_REP_OFF_ADDR64);
    g.session_known = rep[WIRE_PAIR_GET_REP_OFF_SESSION_KNOWN];
    g.session = (uint16_t)(rep[WIRE_PAIR_GET_REP_OFF_SESSION] | rep[WIRE_PAIR_GET_REP_OFF_SESSION + 1] << 8);
    g.teach = rep[WIRE_PAIR_GET_REP_OFF_TEACH];
    g.slot = rep[WIRE_PAIR_GET_REP_OFF_RECORD_SLOT];
    g.sequence = (uint32_t)rep[WIRE_PAIR_GET_REP_OFF_RECORD_SEQUENCE] |
                 (uint32_t)rep[WIRE_PAIR_GET_REP_OFF_RECORD_SEQUENCE + 1] << 8 |
                 (uint32_t)rep[WIRE_PAIR_GET_REP_OFF_RECORD_SEQUENCE + 2] << 16 |
                 (uint32_t)rep[WIRE_PAIR_GET_REP_OFF_RECORD_SEQUENCE + 3] << 24;
    return g;
}

static int status_cmd(uint8_t cmd, const uint8_t *req, uint32_t n)
{
    uint8_t rep[64];
    assert_int_equal(transact(&T, cmd, 4, req, n, rep), 1);
    return rep[0];
}

static int pair_set(uint64_t addr)
{
    uint8_t req[8];
    put64(req, addr);
    return status_cmd(WIRE_CMD_PAIR_SET, req, 8);
}

static int pair_teach(uint8_t seconds) { return status_cmd(WIRE_CMD_PAIR_TEACH, &seconds, 1); }

static uint8_t last_error(void)
{
    uint8_t rep[128];
    assert_true(transact(&T, WIRE_CMD_STATUS, 5, NULL, 0, rep) > (int)WIRE_STATUS_REP_OFF_LAST_ERROR);
    return rep[WIRE_STATUS_REP_OFF_LAST_ERROR];
}

/* One RX64 sample of the test remote (session, seq, value, ENABLE), then a main-loop pass and a
 * tick; returns the tick's output. */
static int16_t sample(uint16_t session, uint16_t seq, int16_t value)
{
    uint8_t d[64], x[160];
    uint32_t n = make_rx_sess(d, 1, session, seq, value, JOY_ENABLE);
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    fw_device_poll(&T.dev);
    return fw_device_tick(&T.dev);
}

/* A one-tap table in force (output = input), link timeout 20 ticks, with an ADC calibration
 * (centre 512, span 500) so I/O sample frames drive too. */
static void load_table(void)
{
    uint8_t b[64];
    const uint16_t dl[1] = {0}, g[1] = {32768};
    uint32_t len = make_table(b, 1, dl, g, 0, 0, 20, 1);
    put16(b + WIRE_TABLE_HDR_OFF_ADC_CENTRE_LSB, 512);
    put16(b + WIRE_TABLE_HDR_OFF_ADC_SPAN_LSB, 500);
    reseal(b, len);
    assert_int_equal(load_via_protocol(&T, b, len), 0);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_pending(&T.dev), 0);
}

/* Paired with the test remote, its session 1 written (one sample at rest), then driving. */
static void paired_and_driving(void)
{
    load_table();
    assert_int_equal(pair_set(TEST_REMOTE64), WIRE_ERR_OK);
    assert_int_equal(sample(1, 0, 0), 0);
    for (uint16_t k = 1; k <= 10; k++) {
        assert_int_equal(sample(1, k, 6000), 6000);
    }
}

/* Bring the crane to rest (release, then ticks until the link timeout has passed). */
static uint16_t to_rest(uint16_t seq)
{
    (void)sample(1, seq++, 0);
    for (int k = 0; k < 40; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_output(&T.dev), 0);
    return seq;
}

/* A port with one pairing slot is not a port with pairing slots: the pairing lives in RAM
 * only (no flash is erased for it) and a reset leaves the board unpaired. */
static void one_pairing_slot_is_ram_only(void **st)
{
    (void)st;
    fresh();
    P.pair_slots = 1u;
    boot();
    assert_int_equal(pair_set(TEST_REMOTE64), WIRE_ERR_OK);
    pair_get_t g = pair_get();
    assert_int_equal(g.paired, 1);
    assert_int_equal(g.slot, 0xFF);
    assert_int_equal(F.erases[2] + F.erases[3] + F.erases[4], 0);
    boot();
    assert_int_equal(pair_get().paired, 0);
}

/* Only slots 2 and 3 hold pairing records: a valid, newer record in the slot after them is not
 * read at boot. */
static void a_record_beyond_the_pairing_slots_is_ignored(void **st)
{
    (void)st;
    fresh();
    plant_record(2, WIRE_PAIR_FLAG_PAIRED, 0x0013A200AAAAAAAAull, 0, 5);
    plant_record(4, WIRE_PAIR_FLAG_PAIRED, 0x0013A200BBBBBBBBull, 0, 6);
    boot();
    pair_get_t g = pair_get();
    assert_int_equal(g.status, WIRE_ERR_OK);
    assert_true(g.addr64 == 0x0013A200AAAAAAAAull);
    assert_int_equal(g.slot, 2);
    assert_int_equal(g.sequence, 5);
}

/* PAIR_SET and PAIR_CLEAR whose record write fails (erase, program, or a read-back that
 * differs): FLASH_ERROR, the record in force unchanged, and the paired remote's running session
 * keeps driving (a failed command is not a new pairing); STATUS last_error is FLASH_ERROR. */
static void failed_pairing_writes_change_nothing(void **st)
{
    (void)st;
    for (int mode = FAIL_ERASE; mode <= FAIL_READBACK; mode++) {
        for (int clear = 0; clear <= 1; clear++) {
            fresh();
            paired_and_driving();
            uint16_t seq = to_rest(11);
            const pair_get_t before = pair_get();
            F.fail = mode;
            int r = clear ? status_cmd(WIRE_CMD_PAIR_CLEAR, NULL, 0) : pair_set(TEST_REMOTE64);
            assert_int_equal(r, WIRE_ERR_FLASH_ERROR);
            assert_int_equal(last_error(), WIRE_ERR_FLASH_ERROR);
            pair_get_t g = pair_get();
            assert_int_equal(g.paired, 1);
            assert_true(g.addr64 == TEST_REMOTE64);
            assert_int_equal(g.slot, before.slot);
            assert_int_equal(g.sequence, before.sequence);
            assert_int_equal(g.session, 1);
            assert_int_equal(g.session_known, 1);
            F.fail = FAIL_NONE;
            assert_int_equal(sample(1, seq, 7000), 7000); /* still the same session: drives */
            assert_int_equal(sample(1, (uint16_t)(seq - 5u), 3000), 7000); /* and an old seq is stale */
        }
    }
}

/* A new session whose record write fails does not drive, and STATUS says FLASH_ERROR; when the
 * flash works again a later sample of that session gets it written and drives. */
static void a_failed_session_write_does_not_drive(void **st)
{
    (void)st;
    fresh();
    paired_and_driving();
    uint16_t seq = to_rest(11);
    F.fail = FAIL_PROGRAM;
    assert_int_equal(sample(2, 0, 5000), 0);
    assert_int_equal(last_error(), WIRE_ERR_FLASH_ERROR);
    assert_int_equal(pair_get().session, 1);
    F.fail = FAIL_NONE;
    assert_int_equal(sample(2, 1, 5000), 0); /* written by this pass, after its sample waited */
    assert_int_equal(pair_get().session, 2);
    assert_int_equal(sample(2, 2, 5000), 5000);
    (void)seq;
}

/* A teach-in whose capture cannot be written: the teach-in ends, the old pairing stays in
 * force, STATUS says FLASH_ERROR. */
static void a_failed_teach_in_write_keeps_the_old_pairing(void **st)
{
    (void)st;
    fresh();
    paired_and_driving();
    uint16_t seq = to_rest(11);
    assert_int_equal(pair_teach(5), WIRE_ERR_OK);
    F.fail = FAIL_ERASE;
    uint8_t d[64], x[160];
    uint32_t n = make_rx_sess(d, 1, 9, 0, 0, JOY_ENABLE);
    feed_radio(&T, x, make_xbee(x, d, n, 2));
    fw_device_poll(&T.dev);
    F.fail = FAIL_NONE;
    pair_get_t g = pair_get();
    assert_int_equal(g.teach, 0);
    assert_int_equal(g.session, 1);
    assert_true(g.addr64 == TEST_REMOTE64);
    assert_int_equal(last_error(), WIRE_ERR_FLASH_ERROR);
    assert_int_equal(sample(1, seq, 4000), 4000);
}

/* A remote on the module's ADC (I/O sample frames, no session) taught in: paired with its
 * address and no session known, so any session of a data-frame remote from that address
 * starts afresh; its I/O samples drive. */
static void a_teach_in_by_an_io_frame_pairs_without_a_session(void **st)
{
    (void)st;
    fresh();
    load_table();
    assert_int_equal(pair_teach(5), WIRE_ERR_OK);
    uint8_t d[64], x[160];
    uint16_t dio = DIO_DRIVE, raw = 512;
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 1, MASK_JOY, &dio, &raw), 2));
    fw_device_poll(&T.dev);
    pair_get_t g = pair_get();
    assert_int_equal(g.paired, 1);
    assert_int_equal(g.teach, 0);
    assert_true(g.addr64 == TEST_REMOTE64);
    assert_int_equal(g.session_known, 0);
    assert_int_equal(g.session, 0);
    raw = 1012; /* centre + span: full speed */
    feed_radio(&T, x, make_xbee(x, d, make_io(d, 1, 1, MASK_JOY, &dio, &raw), 2));
    assert_int_equal(fw_device_tick(&T.dev), 32767);
}

/* Where the flash stops the tick, a new session is written only at rest: mid-move its samples
 * wait (the crane comes to a stop on the link timeout), and once at rest the next one is
 * written and the session drives. */
static void a_stalling_flash_writes_a_new_session_only_at_rest(void **st)
{
    (void)st;
    fresh();
    P.flash_stalls_tick = 1u;
    boot();
    paired_and_driving();
    uint16_t seq = 0;
    int16_t out = 0;
    for (int k = 0; k < 10; k++) {
        out = sample(2, seq++, 6000);
    }
    assert_int_equal(pair_get().session, 1); /* moving: not written */
    assert_int_equal(out, 6000);           /* the held input until the link timeout */
    for (int k = 0; k < 40; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(fw_device_output(&T.dev), 0);
    assert_int_equal(sample(2, seq++, 6000), 0); /* at rest: written in this pass */
    assert_int_equal(pair_get().session, 2);
    assert_int_equal(sample(2, seq++, 6000), 6000);
}

/* Arm the radio ISR to deliver, during the next pairing-record program, one data sample of
 * `src` (session, seq, value 0). */
static void isr_during_write(uint64_t src, uint16_t session, uint16_t seq)
{
    uint8_t d[64];
    uint32_t n = make_rx_sess(d, 1, session, seq, 0, JOY_ENABLE);
    for (int i = 0; i < 8; i++) {
        d[1 + i] = (uint8_t)(src >> (56 - 8 * i)); /* the RX64 source, big endian */
    }
    F.isr_len = make_xbee(isr_buf, d, n, 2);
    F.isr_bytes = isr_buf;
}

/* A new session's samples keep arriving while its record is being written: they wait (the
 * record is not in force yet), and the session is written once - one record, one sequence. */
static void a_session_is_written_once_even_when_its_samples_arrive_during_the_write(void **st)
{
    (void)st;
    fresh();
    paired_and_driving();
    uint16_t seq = to_rest(11);
    const uint32_t seq0 = pair_get().sequence;
    const unsigned wait0 = fw_device_counter(&T.dev, FW_COUNTER_RADIO_SESSION_WAIT);
    isr_during_write(TEST_REMOTE64, 2, 1);
    assert_int_equal(sample(2, 0, 0), 0);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SESSION_WAIT) - wait0, 2);
    for (int k = 0; k < 3; k++) {
        fw_device_poll(&T.dev);
    }
    pair_get_t g = pair_get();
    assert_int_equal(g.session, 2);
    assert_int_equal(g.sequence, seq0 + 1u);
    assert_int_equal(sample(2, 2, 3000), 3000);
    (void)seq;
}

/* A second remote captured while the teach-in's record is being written is not kept for the
 * next teach-in: that one starts empty and waits for its own sample. */
static void a_capture_during_the_teach_in_write_does_not_carry_over(void **st)
{
    (void)st;
    fresh();
    load_table();
    assert_int_equal(pair_teach(5), WIRE_ERR_OK);
    isr_during_write(0x0013A200BBBBBBBBull, 7, 0);
    uint8_t d[64], x[160];
    feed_radio(&T, x, make_xbee(x, d, make_rx_sess(d, 1, 1, 0, 0, JOY_ENABLE), 2));
    fw_device_poll(&T.dev);
    pair_get_t g = pair_get();
    assert_true(g.addr64 == TEST_REMOTE64);
    assert_int_equal(g.teach, 0);
    assert_int_equal(pair_teach(5), WIRE_ERR_OK);
    for (int k = 0; k < 3; k++) {
        fw_device_poll(&T.dev);
    }
    g = pair_get();
    assert_int_equal(g.teach, 1);
    assert_true(g.addr64 == TEST_REMOTE64);
}

/* While a teach-in is armed no record is written but its capture. The window: a remote's new
 * session asks to be written while the main loop writes the session before it, and PAIR_TEACH
 * is already complete in the frame buffer (it waited for the host to read replies). The
 * request then waits through the teach-in and is written when the teach-in has timed out. */
static void a_teach_in_writes_nothing_but_its_capture(void **st)
{
    (void)st;
    fresh();
    paired_and_driving();
    (void)to_rest(11);
    uint8_t f[16], d[64], x[160], out[4096];
    (void)fw_device_tx_take(&T.dev, out, sizeof out);
    /* Fill the reply queue: PAIR_GETs until one waits for room (poll handles none). */
    const uint32_t get_reply = WIRE_SERIAL_OVERHEAD + 2u + WIRE_PAIR_GET_REP_SIZE;
    int guard = 0;
    do {
        feed_serial(&T, f, make_frame(f, WIRE_CMD_PAIR_GET, 7, NULL, 0));
        assert_true(++guard < 1000);
    } while (fw_device_poll(&T.dev) > 0);
    const uint8_t secs = 1;
    feed_serial(&T, f, make_frame(f, WIRE_CMD_PAIR_TEACH, 6, &secs, 1));
    /* Room for the waiting PAIR_GET's reply only: it runs, PAIR_TEACH waits, complete. */
    assert_int_equal(fw_device_tx_take(&T.dev, out, get_reply), get_reply);
    assert_int_equal(fw_device_poll(&T.dev), 1);
    isr_during_write(TEST_REMOTE64, 3, 0);
    feed_radio(&T, x, make_xbee(x, d, make_rx_sess(d, 1, 2, 0, 0, JOY_ENABLE), 2));
    (void)fw_device_tx_take(&T.dev, out, sizeof out);
    assert_int_equal(fw_device_poll(&T.dev), 1); /* writes session 2 (3 asks meanwhile), arms */
    (void)fw_device_tx_take(&T.dev, out, sizeof out);
    pair_get_t g = pair_get();
    assert_int_equal(g.teach, 1);
    assert_int_equal(g.session, 2);
    const uint32_t seq0 = g.sequence;
    for (uint32_t k = 0; k + 1u < 1000000u / TICK_US; k++) {
        fw_device_tick(&T.dev);
        fw_device_poll(&T.dev);
    }
    g = pair_get();
    assert_int_equal(g.teach, 1);
    assert_int_equal(g.sequence, seq0);
    fw_device_tick(&T.dev);
    fw_device_poll(&T.dev);
    g = pair_get();
    assert_int_equal(g.teach, 0);
    assert_int_equal(g.session, 3); /* the request is served after the teach-in */
    assert_int_equal(g.sequence, seq0 + 1u);
}

/* PAIR_TEACH 0 cancels a teach-in at any time, also while the crane moves (an unpaired board
 * driven by the bench input), with exactly one reply; a refused PAIR_TEACH gets one reply too. */
static void pair_teach_0_cancels_any_time_with_one_reply(void **st)
{
    (void)st;
    fresh();
    load_table();
    assert_int_equal(pair_teach(5), WIRE_ERR_OK);
    fw_device_joystick(&T.dev, 9000);
    assert_int_equal(fw_device_tick(&T.dev), 9000);
    const uint8_t cases[3][2] = {{0, WIRE_ERR_OK}, {5, WIRE_ERR_NOT_AT_REST}, {WIRE_PAIR_TEACH_MAX_S + 1, WIRE_ERR_BAD_REQUEST}};
    for (unsigned c = 0; c < 3; c++) {
        uint8_t f[16], out[512];
        (void)fw_device_tx_take(&T.dev, out, sizeof out);
        feed_serial(&T, f, make_frame(f, WIRE_CMD_PAIR_TEACH, (uint8_t)(20 + c), &cases[c][0], 1));
        fw_device_poll(&T.dev);
        const uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
        unsigned replies = 0;
        for (uint32_t i = 0; i + 6u <= got; i += out[i + 1] + WIRE_SERIAL_OVERHEAD) {
            if (out[i + 2] == (WIRE_CMD_PAIR_TEACH | WIRE_SERIAL_REPLY_BIT)) {
                replies++;
                assert_int_equal(out[i + 3], 20 + c);
                assert_int_equal(out[i + 4], cases[c][1]);
            }
        }
        assert_int_equal(replies, 1);
        fw_device_joystick(&T.dev, 9000);
        assert_int_equal(fw_device_tick(&T.dev), 9000); /* still moving */
        assert_int_equal(pair_get().teach, 0);
    }
}

/* A replay of an older session while a newer one waits to be written (the flash stops the tick,
 * so the newer session of a remote that restarted mid-move is written only at rest): the older
 * one is stale - newer than the record's session is not enough, it must be newer than the
 * session the board already tracks - and it is never written. */
static void an_older_session_is_stale_while_a_newer_one_waits(void **st)
{
    (void)st;
    fresh();
    P.flash_stalls_tick = 1u;
    boot();
    load_table();
    assert_int_equal(pair_set(TEST_REMOTE64), WIRE_ERR_OK);
    assert_int_equal(sample(5, 0, 0), 0); /* session 5 written at rest */
    assert_int_equal(sample(5, 1, 6000), 6000);
    assert_int_equal(sample(7, 0, 6000), 6000); /* the remote restarted: 7 waits, the held input drives on */
    assert_int_equal(pair_get().session, 5);
    const uint32_t stale0 = fw_device_counter(&T.dev, FW_COUNTER_RADIO_STALE);
    const uint32_t wait0 = fw_device_counter(&T.dev, FW_COUNTER_RADIO_SESSION_WAIT);
    (void)sample(6, 100, 6000); /* a recording of session 6 played back */
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_STALE), stale0 + 1u);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SESSION_WAIT), wait0);
    for (int k = 0; k < 40; k++) {
        fw_device_tick(&T.dev);
    }
    assert_int_equal(sample(7, 1, 0), 0); /* at rest: session 7 is written, never 6 */
    assert_int_equal(pair_get().session, 7);
    assert_int_equal(sample(7, 2, 2000), 2000);
}

/* PAIR_GET's status byte is written, not left to what the stack held. */
static void __attribute__((noinline)) dirty_stack(void)
{
    volatile uint8_t junk[8192];
    for (unsigned i = 0; i < sizeof junk; i++) {
        junk[i] = 0xA5u;
    }
}

static void pair_get_status_is_ok_whatever_the_stack_held(void **st)
{
    (void)st;
    fresh();
    for (int k = 0; k < 4; k++) {
        dirty_stack();
        assert_int_equal(pair_get().status, WIRE_ERR_OK);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(one_pairing_slot_is_ram_only),
        cmocka_unit_test(a_record_beyond_the_pairing_slots_is_ignored),
        cmocka_unit_test(failed_pairing_writes_change_nothing),
        cmocka_unit_test(a_failed_session_write_does_not_drive),
        cmocka_unit_test(a_failed_teach_in_write_keeps_the_old_pairing),
        cmocka_unit_test(a_teach_in_by_an_io_frame_pairs_without_a_session),
        cmocka_unit_test(a_stalling_flash_writes_a_new_session_only_at_rest),
        cmocka_unit_test(pair_get_status_is_ok_whatever_the_stack_held),
        cmocka_unit_test(a_session_is_written_once_even_when_its_samples_arrive_during_the_write),
        cmocka_unit_test(a_capture_during_the_teach_in_write_does_not_carry_over),
        cmocka_unit_test(a_teach_in_writes_nothing_but_its_capture),
        cmocka_unit_test(pair_teach_0_cancels_any_time_with_one_reply),
        cmocka_unit_test(an_older_session_is_stale_while_a_newer_one_waits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
