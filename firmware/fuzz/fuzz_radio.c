/*
 * fuzz_radio.c - libFuzzer harness of the XBee API parser and the joystick payload:
 * bytes into fw_device_radio_byte (API mode 1 or 2), with fw_device_tick between them.
 * Whatever frame types the parser accepts (data frames RX16/RX64, I/O sample frames) go
 * through the same public entry point, so this harness needs no change when types are added.
 *
 * Input: byte 0 configures the run, the rest is the radio UART stream.
 *   byte 0 bit 0     API mode 2 (escaped) when set, else mode 1
 *   byte 0 bits 1-3  tick after every 1 << k stream bytes
 *   byte 0 bit 4     slot A preloaded with fuzz_make_table (else erased: the NO_DRIVE default)
 * After the stream, 64 more ticks (past the link timeout and the table's last delay).
 *
 * Checks: the tick invariants of fuzz_common.h; counters never decrease (no RESET_COUNTERS on
 * this path); one byte completes at most one frame (radio_samples + radio_dropped grow by at most
 * 1 per byte); no motion without a valid sample (the input stays 0 until radio_samples grows);
 * with the erased-flash default the output stays 0; with the known table the held-input promises
 * (fuzz_check_held); nothing is ever sent on the protocol UART without telemetry enabled.
 */
#include "fuzz_common.h"

static fuzz_board_t board;

static void tick_once(fuzz_track_t *t, int preload)
{
    int16_t y = fw_device_tick(&board.dev);
    fuzz_check_tick(t, &board.dev, y);
    fuzz_check_counters(t, &board.dev, 0);
    if (t->counters[FW_COUNTER_RADIO_SAMPLES] == 0u) {
        FUZZ_CHECK(fw_device_input(&board.dev) == 0 && y == 0, "input %d output %d without a valid sample",
                   fw_device_input(&board.dev), y);
    }
    if (preload) {
        fuzz_check_held(t, y, FUZZ_TABLE_QUALIFY, FUZZ_TABLE_MAX_DELAY, 0u);
    } else {
        fuzz_check_held(t, y, 0u, 0u, WIRE_TABLE_FLAG_NO_DRIVE);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1u) {
        return 0;
    }
    uint8_t cfg = data[0];
    uint8_t api_mode = (cfg & 1u) ? 2u : 1u;
    uint32_t tick_n = 1u << ((cfg >> 1) & 7u);
    int preload = (cfg & 0x10u) != 0;
    uint8_t table[FW_TABLE_MAX_BYTES];
    uint32_t table_len = fuzz_make_table(table, WIRE_TICK_DEFAULT_PERIOD_US);
    fuzz_board_init(&board, preload ? table : NULL, table_len, 0u, 1, 0u);
    FUZZ_CHECK(!preload || board.init_rc == WIRE_ERR_OK, "preloaded table refused: %d", board.init_rc);
    fw_device_set_api_mode(&board.dev, api_mode);

    fuzz_track_t t;
    fuzz_track_init(&t, &board.dev);
    for (size_t i = 1; i < size; i++) {
        uint32_t frames_before = fw_device_counter(&board.dev, FW_COUNTER_RADIO_SAMPLES) +
                                 fw_device_counter(&board.dev, FW_COUNTER_RADIO_DROPPED);
        fw_device_radio_byte(&board.dev, data[i]);
        uint32_t frames_after = fw_device_counter(&board.dev, FW_COUNTER_RADIO_SAMPLES) +
                                fw_device_counter(&board.dev, FW_COUNTER_RADIO_DROPPED);
        FUZZ_CHECK(frames_after - frames_before <= 1u, "one byte ended %u frames", frames_after - frames_before);
        if (i % tick_n == 0u) {
            tick_once(&t, preload);
        }
    }
    for (unsigned r = 0; r < 64u; r++) {
        tick_once(&t, preload);
    }
    /* 64 ticks of silence: past the link timeout and the last delay, the crane is at rest. */
    FUZZ_CHECK(fw_device_output(&board.dev) == 0 && fw_device_state(&board.dev) == WIRE_STATE_QUALIFY,
               "after 64 silent ticks output %d state %u", fw_device_output(&board.dev),
               fw_device_state(&board.dev));
    uint8_t buf[16];
    FUZZ_CHECK(fw_device_tx_take(&board.dev, buf, sizeof buf) == 0u, "protocol output without a request");
    return 0;
}
