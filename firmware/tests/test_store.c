/* test_store.c - the A/B table store: boot choice, commit, swap once no part is due, power cuts. */
#include "fw_test_util.h"

static tdev_t T;

static uint32_t table_a(uint8_t *b, uint32_t seq)
{
    uint16_t d[3] = {0, 10, 20}, g[3] = {8192, 16384, 8192};
    return make_table(b, 3, d, g, 20, 0, 19, seq);
}

static uint32_t table_b(uint8_t *b, uint32_t seq)
{
    uint16_t d[5] = {0, 4, 9, 15, 40}, g[5] = {1000, 2000, 3000, 4000, 22768};
    return make_table(b, 5, d, g, 40, 100, 30, seq);
}

static void boot_defaults_on_erased_flash(void **st)
{
    (void)st;
    tdev_new(&T);
    assert_int_equal(fw_device_active_slot(&T.dev), 0xFF);
    assert_int_equal(fw_device_active_sequence(&T.dev), 0);
    /* default: NO_DRIVE - no designed table, no motion (and so no unshaped step on a link
     * loss): the bench input and the radio input are both ignored. */
    uint8_t d[40], x[100];
    tdev_pair(&T, 0xFFFFu);
    for (int k = 0; k < 50; k++) {
        fw_device_joystick(&T.dev, 30000);
        assert_int_equal(fw_device_tick(&T.dev), 0);
        assert_int_equal(fw_device_input(&T.dev), 30000); /* the input is read; the gate refuses it */
        feed_radio(&T, x, make_xbee(x, d, make_rx(d, 1, (uint16_t)k, 30000), 2));
        assert_int_equal(fw_device_tick(&T.dev), 0);
        assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
    }
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_RADIO_SAMPLES), 50);
    assert_int_equal(fw_device_counter(&T.dev, FW_COUNTER_SPURIOUS), 0);
}

/* Sequences compare by serial-number arithmetic: after 0xFFFFFFFF comes 0. The old lockout: a
 * table of sequence 0xFFFFFFFF made every later COMMIT fail (nothing is "above" it), across
 * reboots. Now a COMMIT of 0 is newer, it is in force after a reboot too, and an older one
 * (0xFFFFFFFF again) is still refused. */
static void sequence_wraps_without_lockout(void **st)
{
    (void)st;
    uint8_t a[200], b[200];
    uint32_t la = table_a(a, 0xFFFFFFFFu);
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    memcpy(T.flash, a, la);
    tdev_boot(&T);
    assert_int_equal(fw_device_active_sequence(&T.dev), 0xFFFFFFFFu);
    uint32_t lb = table_b(b, 0u);
    assert_int_equal(load_via_protocol(&T, b, lb), WIRE_ERR_OK);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_active_sequence(&T.dev), 0u);
    tdev_boot(&T); /* both slots valid: 0 is newer than 0xFFFFFFFF */
    assert_int_equal(fw_device_active_slot(&T.dev), 1);
    assert_int_equal(fw_device_active_sequence(&T.dev), 0u);
    la = table_a(a, 0xFFFFFFFFu);
    assert_int_equal(load_via_protocol(&T, a, la), WIRE_ERR_BAD_SEQUENCE);
    la = table_a(a, 0x80000000u); /* 2^31 ahead: newer neither way, refused */
    assert_int_equal(load_via_protocol(&T, a, la), WIRE_ERR_BAD_SEQUENCE);
    la = table_a(a, 1u);
    assert_int_equal(load_via_protocol(&T, a, la), WIRE_ERR_OK);
}

static void boot_picks_newest_valid_slot(void **st)
{
    (void)st;
    uint8_t a[200], b[200];
    uint32_t la = table_a(a, 7), lb = table_b(b, 9);
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    memcpy(T.flash, a, la);
    memcpy(T.flash + SLOT, b, lb);
    tdev_boot(&T);
    assert_int_equal(fw_device_active_slot(&T.dev), 1);
    assert_int_equal(fw_device_active_sequence(&T.dev), 9);
    T.flash[SLOT + 30] ^= 0x40; /* corrupt B: A wins */
    tdev_boot(&T);
    assert_int_equal(fw_device_active_slot(&T.dev), 0);
    assert_int_equal(fw_device_active_sequence(&T.dev), 7);
    T.flash[3] ^= 0x01; /* both bad: default, with the error of slot A reported */
    assert_int_equal(fw_device_init(&T.dev, &T.np.port), WIRE_ERR_BAD_MAGIC);
    assert_int_equal(fw_device_active_slot(&T.dev), 0xFF);
}

static void commit_goes_to_idle_slot_and_swaps_when_idle(void **st)
{
    (void)st;
    uint8_t a[200], b[200];
    tdev_new(&T);
    uint32_t la = table_a(a, 1);
    assert_int_equal(load_via_protocol(&T, a, la), WIRE_ERR_OK);
    assert_int_equal(fw_device_pending(&T.dev), 1);
    fw_device_tick(&T.dev);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    assert_int_equal(fw_device_active_slot(&T.dev), 0);
    assert_memory_equal(T.flash, a, la);
    /* Start a move, then commit B in its ramp: B comes into force at the first tick with no
     * part of A due (the ramp delivered, the speed held), not only at rest. */
    for (int k = 0; k < 30; k++) {
        fw_device_joystick(&T.dev, 8000);
        fw_device_tick(&T.dev);
    }
    uint32_t lb = table_b(b, 2);
    assert_int_equal(load_via_protocol(&T, b, lb), WIRE_ERR_OK);
    assert_memory_equal(T.flash + SLOT, b, lb); /* programmed into the idle slot B */
    uint8_t rep[16], req[6];
    put16(req, lb);
    put32(req + 2, ref_crc32(b, lb - 4)); /* the table's own CRC names it */
    assert_true(transact(&T, WIRE_CMD_COMMIT, 9, req, 6, rep) >= 1);
    assert_int_equal(rep[0], WIRE_ERR_BUSY);
    /* A accepted the run at its 20th tick (k = 19): 2000, 6000 from k = 29, 8000 from k = 39;
     * its last part is due at k = 39, so B is in force from tick k = 40 on. */
    int k = 30;
    int16_t y[200];
    for (; k < 100; k++) {
        fw_device_joystick(&T.dev, 8000);
        y[k] = fw_device_tick(&T.dev);
        assert_int_equal(fw_device_active_sequence(&T.dev), k < 40 ? 1 : 2);
        assert_int_equal(y[k], k < 39 ? 6000 : 8000); /* the swap changes nothing by itself */
    }
    assert_int_equal(fw_device_active_slot(&T.dev), 1);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    /* Released: the stop is shaped by B (taps 0, 4, 9, 15, 40 with gains 1000 .. 22768). */
    int32_t left = 32768;
    const uint16_t bd[5] = {0, 4, 9, 15, 40}, bg[5] = {1000, 2000, 3000, 4000, 22768};
    for (k = 0; k <= 45; k++) {
        fw_device_joystick(&T.dev, 0);
        int16_t yk = fw_device_tick(&T.dev);
        for (int i = 0; i < 5; i++) {
            if (bd[i] == k) {
                left -= bg[i];
            }
        }
        assert_int_equal(yk, (8000 * left + 16384) / 32768);
    }
    assert_int_equal(fw_device_output(&T.dev), 0);
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_QUALIFY);
    /* An older sequence is refused, the table in force stays. */
    uint32_t lo = table_a(a, 2);
    assert_int_equal(load_via_protocol(&T, a, lo), WIRE_ERR_BAD_SEQUENCE);
    assert_int_equal(fw_device_active_sequence(&T.dev), 2);
    /* A bad table is refused with its code. */
    lo = table_a(a, 3);
    a[WIRE_TABLE_HEADER_SIZE + 2] ^= 1, reseal(a, lo);
    assert_int_equal(load_via_protocol(&T, a, lo), WIRE_ERR_BAD_GAIN_SUM);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_BAD_GAIN_SUM);
    assert_int_equal(fw_device_pending(&T.dev), 0);
}

/* The flash work copies the committed table into the free image, and not one byte past its end
 * (the A/B store's copy, copy_bytes: its WP contract assigns dst[0 .. len - 1] only). */
static void commit_copies_only_the_table(void **st)
{
    (void)st;
    uint8_t a[200];
    tdev_new(&T);
    const unsigned free_idx = T.dev.active_idx ^ 1u;
    memset(T.dev.image[free_idx], 0xA5, sizeof T.dev.image[free_idx]);
    uint32_t la = table_a(a, 1);
    assert_int_equal(load_via_protocol(&T, a, la), WIRE_ERR_OK);
    assert_int_equal(fw_device_pending(&T.dev), 1);
    assert_memory_equal(T.dev.image[free_idx], a, la);
    for (uint32_t i = la; i < FW_TABLE_MAX_BYTES; i++) {
        assert_int_equal(T.dev.image[free_idx][i], 0xA5);
    }
}

/* Cut the power after every possible number of programmed bytes of a table write:
 * after the reboot the device runs the old table or the new one, whole. */
static void power_cut_at_every_byte(void **st)
{
    (void)st;
    uint8_t a[200], b[200], c[200];
    uint32_t la = table_a(a, 5), lb = table_b(b, 6), lc = table_a(c, 7);
    unsigned old_seen = 0, new_seen = 0;
    for (int variant = 0; variant < 2; variant++) {
        /* variant 0: A active in slot 0, B written to slot 1.
         * variant 1: B active in slot 1, C written over the older slot 0. */
        for (uint32_t cut = 0; cut <= lb + 1; cut++) {
            tdev_new(&T);
            assert_int_equal(load_via_protocol(&T, a, la), WIRE_ERR_OK);
            fw_device_tick(&T.dev);
            const uint8_t *nt = b;
            uint32_t nl = lb, new_seq = 6, old_seq = 5;
            if (variant == 1) {
                assert_int_equal(load_via_protocol(&T, b, lb), WIRE_ERR_OK);
                fw_device_tick(&T.dev);
                nt = c, nl = lc, new_seq = 7, old_seq = 6;
            }
            fw_native_flash_cut_after(&T.np, (int32_t)cut);
            int r = load_via_protocol(&T, nt, nl);
            assert_true(r == WIRE_ERR_OK || r == WIRE_ERR_FLASH_ERROR);
            assert_int_equal(r == WIRE_ERR_OK, cut >= nl);
            fw_native_flash_cut_after(&T.np, -1); /* power back */
            tdev_boot(&T);
            uint32_t seq = fw_device_active_sequence(&T.dev);
            assert_true(seq == old_seq || seq == new_seq);
            if (cut < nl) {
                assert_int_equal(seq, old_seq);
                old_seen++;
            } else {
                assert_int_equal(seq, new_seq);
                new_seen++;
            }
            /* the table in force is one of the two images, byte for byte (read back by protocol) */
            uint8_t req[4] = {0, 0, 0, 200}, rep[260];
            int n = transact(&T, WIRE_CMD_READ_TABLE, 3, req, 4, rep);
            const uint8_t *want = seq == new_seq ? nt : (variant ? b : a);
            uint32_t wl = seq == new_seq ? nl : (variant ? lb : la);
            assert_int_equal(n, 3 + (int)wl);
            assert_memory_equal(rep + 3, want, wl);
        }
    }
    assert_true(old_seen > 0 && new_seen > 0);
}


/* ---- a port whose flash work stops the tick (as the LPC1768's IAP calls do) ----
 * The core must queue a COMMIT's flash work and run it only while the net is at rest. The
 * drivers below record the net as the erase and program calls find it. */
static tdev_t *g_stall_dev;
static unsigned g_moving_flash_calls, g_flash_calls;

static int net_moving(const fw_device_t *d)
{
    return fw_device_state(d) != WIRE_STATE_QUALIFY || fw_device_input(d) != 0 || fw_device_output(d) != 0;
}

static int (*g_ram_erase)(void *, unsigned);
static int (*g_ram_program)(void *, unsigned, uint32_t, const uint8_t *, uint32_t);

static int watched_erase(void *ctx, unsigned slot)
{
    g_flash_calls++;
    g_moving_flash_calls += (unsigned)net_moving(&g_stall_dev->dev);
    return g_ram_erase(ctx, slot);
}

static int watched_program(void *ctx, unsigned slot, uint32_t off, const uint8_t *d, uint32_t n)
{
    g_flash_calls++;
    g_moving_flash_calls += (unsigned)net_moving(&g_stall_dev->dev);
    return g_ram_program(ctx, slot, off, d, n);
}

/* Boot t on its RAM flash (kept as it is) with flash_stalls_tick set. */
static void tdev_boot_stalling(tdev_t *t)
{
    fw_native_port_ram(&t->np, t->flash, SLOT, TICK_US);
    g_ram_erase = t->np.port.flash_erase;
    g_ram_program = t->np.port.flash_program;
    t->np.port.flash_erase = watched_erase;
    t->np.port.flash_program = watched_program;
    t->np.port.flash_stalls_tick = 1u;
    g_stall_dev = t;
    g_flash_calls = g_moving_flash_calls = 0u;
    fw_device_init(&t->dev, &t->np.port);
}

static void tick_with(tdev_t *t, int16_t u)
{
    fw_device_joystick(&t->dev, u);
    fw_device_tick(&t->dev);
}

/* Stage tab and send its COMMIT (seq); returns the COMMIT reply's length at once, -1 if none. */
static int stage_and_commit(tdev_t *t, const uint8_t *tab, uint32_t len, uint8_t seq, uint8_t *rep)
{
    uint8_t req[260];
    put16(req, 0);
    memcpy(req + 2, tab, len);
    assert_true(transact(t, WIRE_CMD_WRITE_TABLE, (uint8_t)(seq - 1), req, 2 + len, rep) >= 1);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    put16(req, len);
    put32(req + 2, ref_crc32(tab, len - 4));
    return transact(t, WIRE_CMD_COMMIT, seq, req, 6, rep);
}

/* One main-loop pass: poll, then the reply to (cmd, seq) among the queued bytes: its payload
 * length (payload copied to rep), -1 if none came. */
static int poll_for(tdev_t *t, uint8_t cmd, uint8_t seq, uint8_t *rep)
{
    fw_device_poll(&t->dev);
    uint8_t out[600];
    uint32_t got = fw_device_tx_take(&t->dev, out, sizeof out);
    for (uint32_t i = 0; i + 6 <= got; i += out[i + 1] + 4u) {
        if (out[i + 2] == (uint8_t)(cmd | 0x80) && out[i + 3] == seq) {
            memcpy(rep, out + i + 4, out[i + 1] - 2u);
            return (int)(out[i + 1] - 2u);
        }
    }
    return -1;
}

static void commit_while_moving_waits_for_rest(void **st)
{
    (void)st;
    uint8_t a[200], b[200], rep[64];
    uint32_t la = table_a(a, 1), lb = table_b(b, 2);
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    tdev_boot_stalling(&T);
    /* At rest: the flash work runs in the same poll, the reply comes at once. */
    assert_true(stage_and_commit(&T, a, la, 2, rep) >= 1);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    assert_int_equal(g_flash_calls, 2); /* one erase, one program */
    for (int k = 0; k < 25 && fw_device_active_sequence(&T.dev) != 1; k++) {
        tick_with(&T, 0);
    }
    assert_int_equal(fw_device_active_sequence(&T.dev), 1);
    /* Moving (table A: Q 20, last delay 20): the COMMIT of B is queued, nothing touches flash. */
    for (int k = 0; k < 30; k++) {
        tick_with(&T, 8000);
    }
    assert_int_equal(fw_device_state(&T.dev), WIRE_STATE_SHAPE);
    g_flash_calls = 0u;
    assert_int_equal(stage_and_commit(&T, b, lb, 4, rep), -1);
    /* A STATUS sent behind it waits too (the host waits for the COMMIT reply first). */
    uint8_t f[16];
    feed_serial(&T, f, make_frame(f, WIRE_CMD_STATUS, 5, NULL, 0));
    int k = 0;
    for (; k < 100; k++) {
        tick_with(&T, 8000);
        assert_int_equal(fw_device_poll(&T.dev), 0);
        assert_int_equal(fw_device_tx_take(&T.dev, rep, sizeof rep), 0);
    }
    assert_int_equal(g_flash_calls, 0);
    /* Released at tick r: back in QUALIFY with zero output at r + last delay = r + 20. */
    int rest_at = -1;
    for (k = 0; k < 60; k++) {
        tick_with(&T, 0);
        int moving = net_moving(&T.dev);
        fw_device_poll(&T.dev);
        if (g_flash_calls) {
            assert_false(moving);
            rest_at = k;
            break;
        }
    }
    assert_int_equal(rest_at, 20);
    assert_int_equal(g_moving_flash_calls, 0);
    /* The COMMIT reply first (slot 1, sequence 2), then the STATUS reply, in order. */
    uint8_t out[200];
    uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
    assert_true(got >= 2u * 6u);
    assert_int_equal(out[2], WIRE_CMD_COMMIT | 0x80);
    assert_int_equal(out[3], 4);
    assert_int_equal(out[4], WIRE_ERR_OK);
    assert_int_equal(out[5], 1);
    assert_int_equal(out[6] | (out[7] << 8), 2);
    uint32_t second = out[1] + 4u;
    assert_int_equal(out[second + 2], WIRE_CMD_STATUS | 0x80);
    assert_int_equal(out[second + 3], 5);
    assert_memory_equal(T.flash + SLOT, b, lb);
    assert_int_equal(fw_device_pending(&T.dev), 1);
}

static void commit_gives_up_after_the_idle_wait(void **st)
{
    (void)st;
    uint8_t a[200], rep[64];
    uint32_t la = table_a(a, 1);
    const uint32_t limit = FW_FLASH_IDLE_WAIT_US / TICK_US; /* 400 ticks */
    memset(&T, 0, sizeof T);
    memset(T.flash, 0xFF, sizeof T.flash);
    tdev_boot_stalling(&T);
    /* The erased board's default table does not drive: load a one-tap table first (at rest,
     * so at once), then move and commit A. */
    uint8_t one[64];
    const uint16_t d1[1] = {0}, g1[1] = {32768};
    uint32_t l1 = make_table(one, 1, d1, g1, 0, 0, 20, 1);
    assert_true(stage_and_commit(&T, one, l1, 2, rep) >= 1 && rep[0] == WIRE_ERR_OK);
    la = table_a(a, 2);
    g_flash_calls = 0u;
    for (int k = 0; k < 5; k++) {
        tick_with(&T, -5000);
    }
    assert_int_equal(fw_device_output(&T.dev), -5000);
    assert_int_equal(stage_and_commit(&T, a, la, 2, rep), -1);
    for (uint32_t k = 0; k < limit; k++) {
        tick_with(&T, -5000);
        fw_device_poll(&T.dev);
        assert_int_equal(fw_device_tx_take(&T.dev, rep, sizeof rep), 0);
    }
    tick_with(&T, -5000);
    uint8_t out[64];
    fw_device_poll(&T.dev);
    uint32_t got = fw_device_tx_take(&T.dev, out, sizeof out);
    assert_int_equal(got, 7); /* a status-only reply */
    assert_int_equal(out[2], WIRE_CMD_COMMIT | 0x80);
    assert_int_equal(out[3], 2);
    assert_int_equal(out[4], WIRE_ERR_FLASH_ERROR);
    assert_int_equal(g_flash_calls, 0);
    assert_int_equal(fw_device_last_error(&T.dev), WIRE_ERR_FLASH_ERROR);
    assert_int_equal(fw_device_pending(&T.dev), 0);
    assert_int_equal(fw_device_active_slot(&T.dev), 0);
    assert_int_equal(fw_device_active_sequence(&T.dev), 1);
    /* Nothing was queued any more: the same COMMIT again, at rest, goes through. */
    for (int k = 0; k < 30; k++) {
        tick_with(&T, 0);
    }
    uint8_t req[6];
    put16(req, la);
    put32(req + 2, ref_crc32(a, la - 4));
    assert_true(transact(&T, WIRE_CMD_COMMIT, 9, req, 6, rep) >= 1);
    assert_int_equal(rep[0], WIRE_ERR_OK);
    assert_int_equal(g_moving_flash_calls, 0);
}

/* A COMMIT deferred while moving, then a power cut at every byte of its programming once at
 * rest: after the reboot the old table or the new one, whole. */
static void deferred_commit_power_cut_leaves_old_or_new(void **st)
{
    (void)st;
    uint8_t a[200], b[200], rep[64];
    uint32_t la = table_a(a, 5), lb = table_b(b, 6);
    unsigned old_seen = 0, new_seen = 0;
    for (uint32_t cut = 0; cut <= lb + 1; cut++) {
        memset(&T, 0, sizeof T);
        memset(T.flash, 0xFF, sizeof T.flash);
        tdev_boot_stalling(&T);
        assert_true(stage_and_commit(&T, a, la, 2, rep) >= 1 && rep[0] == WIRE_ERR_OK);
        for (int k = 0; k < 25; k++) {
            tick_with(&T, 0);
        }
        for (int k = 0; k < 30; k++) {
            tick_with(&T, 7000);
        }
        assert_int_equal(stage_and_commit(&T, b, lb, 4, rep), -1);
        fw_native_flash_cut_after(&T.np, (int32_t)cut);
        int r = -1;
        for (int k = 0; k < 200 && r < 0; k++) {
            tick_with(&T, k < 20 ? 7000 : 0);
            r = poll_for(&T, WIRE_CMD_COMMIT, 4, rep);
        }
        assert_true(r >= 1);
        assert_true(rep[0] == WIRE_ERR_OK || rep[0] == WIRE_ERR_FLASH_ERROR);
        assert_int_equal(rep[0] == WIRE_ERR_OK, cut >= lb);
        assert_int_equal(g_moving_flash_calls, 0);
        fw_native_flash_cut_after(&T.np, -1);
        tdev_boot(&T);
        uint32_t seq = fw_device_active_sequence(&T.dev);
        if (cut < lb) {
            assert_int_equal(seq, 5);
            old_seen++;
        } else {
            assert_int_equal(seq, 6);
            new_seen++;
        }
    }
    assert_true(old_seen > 0 && new_seen > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(boot_defaults_on_erased_flash),
        cmocka_unit_test(boot_picks_newest_valid_slot),
        cmocka_unit_test(sequence_wraps_without_lockout),
        cmocka_unit_test(commit_goes_to_idle_slot_and_swaps_when_idle),
        cmocka_unit_test(commit_copies_only_the_table),
        cmocka_unit_test(power_cut_at_every_byte),
        cmocka_unit_test(commit_while_moving_waits_for_rest),
        cmocka_unit_test(commit_gives_up_after_the_idle_wait),
        cmocka_unit_test(deferred_commit_power_cut_leaves_old_or_new),
    };
    return cmocka_run_group_tests_name("store", tests, NULL, NULL);
}
