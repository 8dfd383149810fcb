/*
 * fw_protocol.c - the serial protocol of wire.json "serial": framing, commands,
 * the table staging buffer and COMMIT into the idle flash slot (queued, and run
 * by fw_device_poll only while the net is at rest where the port's flash work
 * stops the tick).
 *
 * fw_device_serial_byte (RX ISR) only stores the byte in a bounded RX ring
 * (an overflow loses the byte and counts in serial_dropped). fw_device_poll
 * (main loop) assembles frames with the same rules as host/wire.py
 * FrameParser: wait for SYNC; a LEN outside 2..max_len, or a bad CRC, drops
 * the frame (counted) and the search for SYNC restarts at the byte after the
 * SYNC that started it, so a truncated frame followed by a good one loses
 * only the truncated one. A frame is executed only when the reply queue has
 * room for the largest reply, so replies are never lost (the host waits).
 * Every reply has CMD | reply bit, the request's SEQ, and a status byte first;
 * a reply whose status is not OK carries only the status byte.
 *
 * Dispatch is a lookup in the command table generated from wire.json
 * (WIRE_COMMAND_TABLE: code, request size, has tail, handler): a request
 * whose payload size does not match is answered BAD_REQUEST before its
 * handler runs, an unknown code UNKNOWN_COMMAND. Every handler has the one
 * signature fw_cmd_handler_t; header bytes are reached through the
 * generated WIRE_FRAME_* offsets.
 */
#include <limits.h>
#include <string.h>

#include "fw_internal.h"

void fw_device_serial_byte(fw_device_t *dev, uint8_t byte)
{
    if (dev == NULL) {
        return;
    }
    uint32_t head = dev->rx_head;
    if (head - dev->rx_tail >= FW_RX_RING_BYTES) {
        dev->rx_overflow = dev->rx_overflow + 1u;
        return;
    }
    dev->rx_ring[head & (FW_RX_RING_BYTES - 1u)] = byte;
    dev->rx_head = head + 1u;
}

/*@ requires \valid(dev);
    assigns dev->last_error, dev->tx_reply[0 .. FW_TX_REPLY_BYTES - 1], dev->txr_head; */
static void reply_status(fw_device_t *dev, uint8_t cmd, uint8_t seq, int status)
{
    uint8_t s = (uint8_t)status;
    if (status != WIRE_ERR_OK) {
        dev->last_error = s;
    }
    (void)fw_tx_put_reply(dev, (uint8_t)(cmd | WIRE_SERIAL_REPLY_BIT), seq, &s, sizeof s);
}

/*@ requires \valid(dev) && \valid_read(p + (0 .. len - 1));
    assigns dev->tx_reply[0 .. FW_TX_REPLY_BYTES - 1], dev->txr_head; */
static void reply(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *p, uint32_t len)
{
    (void)fw_tx_put_reply(dev, (uint8_t)(cmd | WIRE_SERIAL_REPLY_BIT), seq, p, len);
}

/* A command handler: the request's SEQ and its payload (len bytes, already checked against the
 * command's request size). It queues exactly one reply. */
typedef void (*fw_cmd_handler_t)(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len);

static void cmd_info(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)req;
    (void)len;
    uint8_t p[WIRE_INFO_REP_SIZE];
    memset(p, 0, sizeof p);
    p[WIRE_INFO_REP_OFF_STATUS] = WIRE_ERR_OK;
    p[WIRE_INFO_REP_OFF_PROTOCOL_VERSION] = WIRE_PROTOCOL_VERSION;
    p[WIRE_INFO_REP_OFF_FW_MAJOR] = CRANE_FW_VERSION_MAJOR;
    p[WIRE_INFO_REP_OFF_FW_MINOR] = CRANE_FW_VERSION_MINOR;
    p[WIRE_INFO_REP_OFF_FW_PATCH] = CRANE_FW_VERSION_PATCH;
    p[WIRE_INFO_REP_OFF_BOARD] = dev->port.board;
    fw_st16(p + WIRE_INFO_REP_OFF_MAX_TAPS, (uint16_t)CRANE_MAX_TAPS);
    fw_st16(p + WIRE_INFO_REP_OFF_RING_TICKS, (uint16_t)CRANE_RING_TICKS);
    fw_st32(p + WIRE_INFO_REP_OFF_TICK_US, dev->tick_us);
    fw_st16(p + WIRE_INFO_REP_OFF_TABLE_MAX_BYTES, (uint16_t)FW_TABLE_MAX_BYTES);
    p[WIRE_INFO_REP_OFF_CHUNK_MAX_BYTES] = (uint8_t)FW_CHUNK_MAX_BYTES;
    p[WIRE_INFO_REP_OFF_RADIO_API_MODE] = dev->xbee.api_mode;
    p[WIRE_INFO_REP_OFF_MAX_TABLES] = (uint8_t)CRANE_MAX_TABLES;
    fw_st16(p + WIRE_INFO_REP_OFF_SET_MAX_TAPS, (uint16_t)CRANE_SET_MAX_TAPS);
    p[WIRE_INFO_REP_OFF_AXES] = (uint8_t)CRANE_AXES;
    reply(dev, WIRE_CMD_INFO, seq, p, sizeof p);
}

static void cmd_read_table(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)len;
    uint8_t which = req[WIRE_READ_TABLE_REQ_OFF_WHICH];
    uint32_t off = fw_ld16(req + WIRE_READ_TABLE_REQ_OFF_OFFSET);
    uint32_t want = req[WIRE_READ_TABLE_REQ_OFF_LENGTH];
    const uint8_t *src;
    uint32_t total;
    /* Eva keeps the two sources apart (joined, src + j would span every field between them) */
    //@ split which == 0u;
    if (which == 0u) {
        src = dev->image[dev->active_idx];
        total = dev->image_len[dev->active_idx];
    } else if (which == 1u) {
        src = dev->staging;
        total = dev->staged_len;
    } else {
        reply_status(dev, WIRE_CMD_READ_TABLE, seq, WIRE_ERR_BAD_REQUEST);
        return;
    }
    if (want > FW_READ_MAX_BYTES) {
        want = FW_READ_MAX_BYTES;
    }
    uint32_t avail = off < total ? total - off : 0u;
    uint32_t n = want < avail ? want : avail;
    uint8_t p[WIRE_READ_TABLE_REP_SIZE + FW_READ_MAX_BYTES] = {0}; /* every byte sent is set */
    p[WIRE_READ_TABLE_REP_OFF_STATUS] = WIRE_ERR_OK;
    fw_st16(p + WIRE_READ_TABLE_REP_OFF_OFFSET, (uint16_t)off);
    /* src[off .. off + n - 1]: off + n <= total <= FW_TABLE_MAX_BYTES. The copy also stops at the
     * buffer's end, the same bound stated on the index alone (Eva relates no two variables). */
    uint32_t i = 0u;
    for (uint32_t j = off; i < n && j < (uint32_t)FW_TABLE_MAX_BYTES; i++, j++) {
        p[WIRE_READ_TABLE_REP_OFF_DATA + i] = src[j];
    }
    reply(dev, WIRE_CMD_READ_TABLE, seq, p, WIRE_READ_TABLE_REP_SIZE + i); /* i == n */
}

static void cmd_write_table(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    uint32_t off = fw_ld16(req + WIRE_WRITE_TABLE_REQ_OFF_OFFSET);
    uint32_t n = len - WIRE_WRITE_TABLE_REQ_SIZE;
    if (off == 0u) {
        memset(dev->staging, 0, sizeof dev->staging);
        dev->staged_len = 0u;
    }
    const uint32_t end = off + n; /* one variable, so that Eva bounds the staged length by the test */
    if (off != dev->staged_len || end > FW_TABLE_MAX_BYTES) {
        reply_status(dev, WIRE_CMD_WRITE_TABLE, seq, WIRE_ERR_BAD_OFFSET);
        return;
    }
    /* staging[off .. off + n - 1] (off + n <= FW_TABLE_MAX_BYTES, checked) = req[2 .. len - 1]: the
     * loop's tests are i < n (as 2 + i < len: the dispatch gives len >= 2) and that bound, each on
     * the index alone, for Eva (see cmd_read_table) */
    for (uint32_t i = 0u, j = off; WIRE_WRITE_TABLE_REQ_OFF_DATA + i < len && j < (uint32_t)FW_TABLE_MAX_BYTES;
         i++, j++) {
        dev->staging[j] = req[WIRE_WRITE_TABLE_REQ_OFF_DATA + i];
    }
    dev->staged_len = (uint16_t)end;
    uint8_t p[WIRE_WRITE_TABLE_REP_SIZE];
    p[WIRE_WRITE_TABLE_REP_OFF_STATUS] = WIRE_ERR_OK;
    fw_st16(p + WIRE_WRITE_TABLE_REP_OFF_OFFSET, (uint16_t)off);
    p[WIRE_WRITE_TABLE_REP_OFF_LENGTH] = (uint8_t)n;
    reply(dev, WIRE_CMD_WRITE_TABLE, seq, p, sizeof p);
}

/* dst[0 .. len - 1] = src[0 .. len - 1] (memcpy, in a form WP reads without libc's casts). */
/*@ requires \valid(dst + (0 .. len - 1)) && \valid_read(src + (0 .. len - 1));
    requires \separated(dst + (0 .. len - 1), src + (0 .. len - 1));
    assigns dst[0 .. len - 1]; */
static void copy_bytes(uint8_t *dst, const uint8_t *src, uint32_t len)
{
    /*@ loop invariant 0 <= i <= len;
        loop assigns i, dst[0 .. len - 1];
        loop variant len - i; */
    for (uint32_t i = 0; i < len; i++) {
        dst[i] = src[i];
    }
}

/* Erase and program one table slot (0, 1) with img, read it back and validate it: OK, or
 * FLASH_ERROR. The A/B store's WP contract (docs/proofs.md): it may change that slot's bytes and
 * no other flash slot, and nothing in RAM. */
/*@ requires \valid(dev) && \valid_read(img + (0 .. len - 1));
    requires table_slot: slot <= 1u;
    requires len <= FW_TABLE_MAX_BYTES;
    requires port: fw_store_port(dev->port);
    assigns fw_flash_cell[slot];
    ensures \result == WIRE_ERR_OK || \result == WIRE_ERR_FLASH_ERROR; */
static int program_slot(fw_device_t *dev, unsigned slot, const uint8_t *img, uint32_t len)
{
    const fw_port_t *pt = &dev->port;
    if (pt->flash_erase == NULL || pt->flash_program == NULL || pt->flash_read == NULL) {
        return WIRE_ERR_OK; /* no flash on this port: the table lives in RAM only */
    }
    if (pt->slot_size < len) {
        return WIRE_ERR_FLASH_ERROR;
    }
    /*@ calls fw_spec_flash_erase; */
    if (pt->flash_erase(pt->ctx, slot) != 0) {
        return WIRE_ERR_FLASH_ERROR;
    }
    /* One program call for the whole image. A power cut part way leaves a
     * slot whose CRC (or magic, if the cut came first) fails, so at boot the
     * other slot, the old table, wins. */
    /*@ calls fw_spec_flash_program; */
    if (pt->flash_program(pt->ctx, slot, 0u, img, len) != 0) {
        return WIRE_ERR_FLASH_ERROR;
    }
    const uint8_t *back;
    /*@ calls fw_spec_flash_read; */
    back = pt->flash_read(pt->ctx, slot);
    if (back == NULL || !fw_same_bytes(back, img, len) || fw_table_validate(back, len, dev->tick_us) != WIRE_ERR_OK) {
        return WIRE_ERR_FLASH_ERROR;
    }
    return WIRE_ERR_OK;
}

/*@ requires \valid(dev) && \valid_read(req + (0 .. WIRE_COMMIT_REQ_SIZE - 1));
    requires dev->active_idx <= 1u && dev->staged_len <= FW_TABLE_MAX_BYTES;
    requires not_queued: dev->flash_queued == 0u;
    assigns dev->flash_slot, dev->flash_req_seq, dev->flash_since, dev->flash_queued,
            dev->last_error, dev->tx_reply[0 .. FW_TX_REPLY_BYTES - 1], dev->txr_head;
    ensures queued_elsewhere: dev->flash_queued == 1u ==>
        dev->pending == 0u && dev->flash_slot <= 1u && dev->flash_slot != dev->slot_of[dev->active_idx]; */
static void cmd_commit(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t req_len)
{
    (void)req_len;
    uint32_t len = fw_ld16(req + WIRE_COMMIT_REQ_OFF_LENGTH);
    uint32_t crc = fw_ld32(req + WIRE_COMMIT_REQ_OFF_CRC32);
    if (dev->pending) {
        reply_status(dev, WIRE_CMD_COMMIT, seq, WIRE_ERR_BUSY);
        return;
    }
    /* crc is the table's own CRC-32 (over the bytes before its CRC field): it names which
     * table the host means, where a CRC over every staged byte would be the same constant
     * residue for every valid table. The table's CRC field itself is checked by validate. */
    if (len != dev->staged_len || len < WIRE_TABLE_CRC_SIZE ||
        crc != fw_crc32(dev->staging, len - WIRE_TABLE_CRC_SIZE)) {
        reply_status(dev, WIRE_CMD_COMMIT, seq, WIRE_ERR_COMMIT_MISMATCH);
        return;
    }
    int err = fw_table_validate(dev->staging, len, dev->tick_us);
    if (err != WIRE_ERR_OK) {
        reply_status(dev, WIRE_CMD_COMMIT, seq, err);
        return;
    }
    unsigned act = dev->active_idx;
    uint32_t tseq = fw_ld32(dev->staging + WIRE_TABLE_HDR_OFF_SEQUENCE);
    uint8_t act_slot = dev->slot_of[act];
    /* Newer by serial-number arithmetic (1 .. 2^31 - 1 ahead, mod 2^32), the rule of the boot
     * choice too: a table of sequence 0xFFFFFFFF is followed by 0, 1, ..., never a lockout, and
     * the two slots never differ by 2^31 (where neither would be newer). */
    if (act_slot != FW_SLOT_NONE && !fw_newer32(tseq, dev->taps[act].sequence)) {
        reply_status(dev, WIRE_CMD_COMMIT, seq, WIRE_ERR_BAD_SEQUENCE);
        return;
    }
    /* Accepted: the flash work is queued; fw_device_poll runs it (flash_service) and replies. */
    dev->flash_slot = act_slot == 0u ? 1u : 0u;
    dev->flash_req_seq = seq;
    dev->flash_since = dev->tick;
    dev->flash_queued = 1u;
}

/* The flash work of an accepted COMMIT: program the staged table into the slot not in force,
 * make it the pending table (the tick swaps it in when idle) and reply. Main loop only. */
/*@ requires \valid(dev);
    requires dev->active_idx <= 1u && dev->flash_slot <= 1u;
    requires not_in_force: dev->flash_slot != dev->slot_of[dev->active_idx];
    requires idle: dev->pending == 0u;
    requires dev->staged_len <= FW_TABLE_MAX_BYTES;
    requires port: fw_store_port(dev->port);
    assigns fw_flash_cell[dev->flash_slot],
            dev->image[1u - dev->active_idx][0 .. FW_TABLE_MAX_BYTES - 1], dev->image_len[1u - dev->active_idx],
            dev->taps[1u - dev->active_idx], dev->slot_of[1u - dev->active_idx], dev->pending,
            dev->last_error, dev->tx_reply[0 .. FW_TX_REPLY_BYTES - 1], dev->txr_head;
    ensures in_force: dev->active_idx == \old(dev->active_idx);
    // what the assigns clause gives, named (the broken-copy test): the slot in force and the
    // pairing slots keep their bytes
    ensures in_force_flash: (dev->slot_of[dev->active_idx] <= 1u ==>
            fw_flash_cell[dev->slot_of[dev->active_idx]] == \old(fw_flash_cell[dev->slot_of[dev->active_idx]])) &&
        fw_flash_cell[2] == \old(fw_flash_cell[2]) && fw_flash_cell[3] == \old(fw_flash_cell[3]);
    ensures published: dev->pending == 1u ==> dev->slot_of[1u - dev->active_idx] == \old(dev->flash_slot);
    ensures failed_keeps: dev->pending == 0u ==>
        dev->slot_of[1u - dev->active_idx] == \old(dev->slot_of[1u - dev->active_idx]) &&
        dev->image_len[1u - dev->active_idx] == \old(dev->image_len[1u - dev->active_idx]); */
static void commit_run(fw_device_t *dev)
{
    const uint32_t len = dev->staged_len;
    const unsigned slot = dev->flash_slot;
    const unsigned other = dev->active_idx == 0u ? 1u : 0u;
    int err = program_slot(dev, slot, dev->staging, len);
    if (err != WIRE_ERR_OK) {
        reply_status(dev, WIRE_CMD_COMMIT, dev->flash_req_seq, err);
        return;
    }
    copy_bytes(dev->image[other], dev->staging, len);
    dev->image_len[other] = (uint16_t)len;
    fw_table_parse(&dev->taps[other], dev->image[other]);
    dev->slot_of[other] = (uint8_t)slot;
    dev->pending = 1u; /* published last: the tick swaps it in when idle */
    uint8_t p[WIRE_COMMIT_REP_SIZE];
    p[WIRE_COMMIT_REP_OFF_STATUS] = WIRE_ERR_OK;
    p[WIRE_COMMIT_REP_OFF_SLOT] = (uint8_t)slot;
    fw_st32(p + WIRE_COMMIT_REP_OFF_SEQUENCE, dev->taps[other].sequence);
    reply(dev, WIRE_CMD_COMMIT, dev->flash_req_seq, p, sizeof p);
}


/* The policy "flash work only at rest" for ports whose flash work stops the tick: run the
 * queued COMMIT now if allowed, answer FLASH_ERROR once it has waited more than
 * FW_FLASH_IDLE_WAIT_US of ticks. While the work still waits, flash_queued stays 1 (then no other
 * frame runs: staging must stay as committed, and the host waits for this reply anyway).
 * cmd_commit queues the work only for the slot not in force with no table pending
 * (queued_elsewhere), and nothing before it runs changes either (the tick swaps only a pending
 * table). The test below, which therefore never fails, states commit_run's preconditions (`idle`,
 * `not_in_force`) on the fields themselves: a queued work that would break the A/B rule is
 * answered FLASH_ERROR, never run. Main loop only. WP proves commit_run's preconditions here
 * from that test (Eva cannot: `not_in_force` relates two fields). */
/*@ requires \valid(dev);
    requires dev->staged_len <= FW_TABLE_MAX_BYTES && dev->tick_us != 0u;
    requires port: fw_store_port(dev->port);
    assigns dev->flash_queued, fw_flash_cell[dev->flash_slot],
            dev->image[1u - dev->active_idx][0 .. FW_TABLE_MAX_BYTES - 1], dev->image_len[1u - dev->active_idx],
            dev->taps[1u - dev->active_idx], dev->slot_of[1u - dev->active_idx], dev->pending,
            dev->last_error, dev->tx_reply[0 .. FW_TX_REPLY_BYTES - 1], dev->txr_head; */
static void flash_service(fw_device_t *dev)
{
    if (!dev->flash_queued) {
        return;
    }
    if (dev->port.flash_stalls_tick && !fw_net_at_rest(dev)) {
        if (dev->tick - dev->flash_since <= FW_FLASH_IDLE_WAIT_US / dev->tick_us) {
            return;
        }
        dev->flash_queued = 0u;
        reply_status(dev, WIRE_CMD_COMMIT, dev->flash_req_seq, WIRE_ERR_FLASH_ERROR);
        return;
    }
    dev->flash_queued = 0u;
    if (dev->pending != 0u || dev->active_idx > 1u || dev->flash_slot > 1u ||
        dev->flash_slot == dev->slot_of[dev->active_idx]) {
        reply_status(dev, WIRE_CMD_COMMIT, dev->flash_req_seq, WIRE_ERR_FLASH_ERROR);
        return;
    }
    commit_run(dev);
}

static void cmd_status(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)req;
    (void)len;
    uint8_t p[WIRE_STATUS_REP_SIZE];
    p[WIRE_STATUS_REP_OFF_STATUS] = WIRE_ERR_OK;
    p[WIRE_STATUS_REP_OFF_STATE] = fw_device_state(dev); /* the most active axis's */
    fw_st32(p + WIRE_STATUS_REP_OFF_TICK, dev->tick);
    fw_st32(p + WIRE_STATUS_REP_OFF_OVERRUNS, fw_device_counter(dev, FW_COUNTER_OVERRUNS));
    fw_st32(p + WIRE_STATUS_REP_OFF_LINK_LOSSES, fw_device_counter(dev, FW_COUNTER_LINK_LOSSES));
    fw_st32(p + WIRE_STATUS_REP_OFF_SERIAL_DROPPED, fw_device_counter(dev, FW_COUNTER_SERIAL_DROPPED));
    fw_st32(p + WIRE_STATUS_REP_OFF_RADIO_DROPPED, fw_device_counter(dev, FW_COUNTER_RADIO_DROPPED));
    fw_st32(p + WIRE_STATUS_REP_OFF_RADIO_SEQ_GAPS, fw_device_counter(dev, FW_COUNTER_RADIO_SEQ_GAPS));
    fw_st32(p + WIRE_STATUS_REP_OFF_SPURIOUS, fw_device_counter(dev, FW_COUNTER_SPURIOUS));
    p[WIRE_STATUS_REP_OFF_LAST_ERROR] = dev->last_error;
    /* One snapshot of the table in force: the tick may swap a pending table in between two
     * reads (it flips active_idx, then clears pending), so pending is read first and slot and
     * sequence through one index; never the old slot beside the new sequence. */
    const uint8_t pending = dev->pending;
    const unsigned act = dev->active_idx;
    p[WIRE_STATUS_REP_OFF_ACTIVE_SLOT] = dev->slot_of[act];
    fw_st32(p + WIRE_STATUS_REP_OFF_ACTIVE_SEQUENCE, dev->taps[act].sequence);
    p[WIRE_STATUS_REP_OFF_PENDING] = pending;
    fw_st16(p + WIRE_STATUS_REP_OFF_INPUT, (uint16_t)dev->axis[0].input);
    fw_st16(p + WIRE_STATUS_REP_OFF_OUTPUT, (uint16_t)dev->axis[0].output);
    fw_st32(p + WIRE_STATUS_REP_OFF_TELEMETRY_DROPPED, fw_device_counter(dev, FW_COUNTER_TELEMETRY_DROPPED));
    fw_st32(p + WIRE_STATUS_REP_OFF_RADIO_FOREIGN, fw_device_counter(dev, FW_COUNTER_RADIO_FOREIGN));
    fw_st32(p + WIRE_STATUS_REP_OFF_RADIO_BROADCAST, fw_device_counter(dev, FW_COUNTER_RADIO_BROADCAST));
    fw_st32(p + WIRE_STATUS_REP_OFF_RADIO_STALE, fw_device_counter(dev, FW_COUNTER_RADIO_STALE));
    fw_st32(p + WIRE_STATUS_REP_OFF_RADIO_SESSION_WAIT, fw_device_counter(dev, FW_COUNTER_RADIO_SESSION_WAIT));
    fw_st16(p + WIRE_STATUS_REP_OFF_ROPE_MM, dev->rope_mm);
    p[WIRE_STATUS_REP_OFF_TABLE_INDEX] = dev->tab_idx;
    p[WIRE_STATUS_REP_OFF_ROPE_FAULT] = dev->rope_fault;
    fw_st32(p + WIRE_STATUS_REP_OFF_ROPE_FAULTS, fw_device_counter(dev, FW_COUNTER_ROPE_FAULTS));
    p[WIRE_STATUS_REP_OFF_BOARD_FAULT] = dev->board_fault;
    fw_st32(p + WIRE_STATUS_REP_OFF_CLOCK_FAULTS, fw_device_counter(dev, FW_COUNTER_CLOCK_FAULTS));
    reply(dev, WIRE_CMD_STATUS, seq, p, sizeof p);
}

static void cmd_telemetry(fw_device_t *dev, uint8_t seq, const uint8_t *pl, uint32_t len)
{
    (void)len;
    if (pl[WIRE_TELEMETRY_REQ_OFF_ENABLE] > 1u) {
        reply_status(dev, WIRE_CMD_TELEMETRY, seq, WIRE_ERR_BAD_REQUEST);
        return;
    }
    dev->telem_decim = pl[WIRE_TELEMETRY_REQ_OFF_DECIMATION] ? pl[WIRE_TELEMETRY_REQ_OFF_DECIMATION] : 1u;
    dev->telem_on = pl[WIRE_TELEMETRY_REQ_OFF_ENABLE];
    reply_status(dev, WIRE_CMD_TELEMETRY, seq, WIRE_ERR_OK);
}

static void cmd_joystick(fw_device_t *dev, uint8_t seq, const uint8_t *pl, uint32_t len)
{
    /* value (axis 0), then one i16 per further axis: an even length, at most CRANE_AXES values */
    const uint32_t n = len / 2u;
    int16_t v[CRANE_AXES];
    if ((len & 1u) != 0u || n > CRANE_AXES) {
        reply_status(dev, WIRE_CMD_JOYSTICK, seq, WIRE_ERR_BAD_REQUEST);
        return;
    }
    for (uint32_t i = 0; i < n; i++) {
        v[i] = (int16_t)fw_ld16(pl + WIRE_JOYSTICK_REQ_OFF_VALUE + 2u * i);
        if (v[i] == INT16_MIN) {
            reply_status(dev, WIRE_CMD_JOYSTICK, seq, WIRE_ERR_BAD_REQUEST);
            return;
        }
    }
    if (dev->pair.paired) { /* the radio is the input of a paired board: no bench drive */
        reply_status(dev, WIRE_CMD_JOYSTICK, seq, WIRE_ERR_PAIRED);
        return;
    }
    fw_input_post_bench(dev, v, n);
    reply_status(dev, WIRE_CMD_JOYSTICK, seq, WIRE_ERR_OK);
}

static void cmd_reset_counters(fw_device_t *dev, uint8_t seq, const uint8_t *pl, uint32_t len)
{
    (void)pl;
    (void)len;
    for (unsigned i = 0; i < FW_COUNTER_COUNT; i++) {
        dev->counter_base[i] = dev->counters[i];
    }
    dev->rx_overflow_base = dev->rx_overflow;
    dev->last_error = WIRE_ERR_OK;
    reply_status(dev, WIRE_CMD_RESET_COUNTERS, seq, WIRE_ERR_OK);
}

static void cmd_rope_length(fw_device_t *dev, uint8_t seq, const uint8_t *pl, uint32_t len)
{
    (void)len;
    reply_status(dev, WIRE_CMD_ROPE_LENGTH, seq, fw_device_rope_length(dev, fw_ld16(pl + WIRE_ROPE_LENGTH_REQ_OFF_LENGTH_MM)));
}

/* The command table, generated from wire.json: one row per command. */
typedef struct fw_command {
    uint8_t code;
    uint8_t request_size; /* fixed part of the request payload */
    uint8_t has_tail;     /* 1: more bytes may follow (a variable last field); 0: exactly request_size */
    fw_cmd_handler_t handler;
} fw_command_t;

#define FW_COMMAND_ROW(handler, code, request_size, has_tail) {(code), (request_size), (has_tail), handler},
static const fw_command_t fw_commands[WIRE_COMMAND_COUNT] = {WIRE_COMMAND_TABLE(FW_COMMAND_ROW)};
#undef FW_COMMAND_ROW

static void execute(fw_device_t *dev, uint8_t cmd, uint8_t seq, const uint8_t *pl, uint32_t len)
{
    /* Eva takes the rows one by one, so each handler is analysed only with the length its own row
     * admits (merged, every handler would meet every row's lengths) */
    //@ loop unroll WIRE_COMMAND_COUNT;
    for (unsigned i = 0; i < WIRE_COMMAND_COUNT; i++) {
        const fw_command_t *c = &fw_commands[i];
        if (c->code != cmd) {
            continue;
        }
        if (len < c->request_size || (!c->has_tail && len != c->request_size)) {
            reply_status(dev, cmd, seq, WIRE_ERR_BAD_REQUEST);
            return;
        }
        c->handler(dev, seq, pl, len);
        return;
    }
    reply_status(dev, cmd, seq, WIRE_ERR_UNKNOWN_COMMAND);
}

/* Remove the first n bytes of the assembly buffer and anything up to the next SYNC after them. */
static void discard(fw_device_t *dev, uint32_t n)
{
    uint32_t i = n;
    while (i < dev->frame_len && dev->frame[i] != WIRE_SERIAL_SYNC) {
        i++;
    }
    /* frame[i .. frame_len - 1] to the start. k < sizeof frame is k < j <= frame_len, stated on
     * k alone (Eva relates no two variables). */
    uint32_t k = 0u;
    for (uint32_t j = i; j < dev->frame_len && k < sizeof dev->frame; j++, k++) {
        dev->frame[k] = dev->frame[j];
    }
    dev->frame_len = (uint16_t)k;
}

/* Drop the frame that starts at the buffer's start (counted): resynchronise on the next SYNC after
 * its SYNC byte. */
static void resync(fw_device_t *dev)
{
    discard(dev, WIRE_FRAME_HDR_OFF_SYNC + 1u);
    fw_count(dev, FW_COUNTER_SERIAL_DROPPED);
}

int fw_device_poll(fw_device_t *dev)
{
    int handled = 0;
    if (dev == NULL || dev->magic != FW_DEVICE_MAGIC) {
        return 0;
    }
    for (;;) {
        if (dev->frame_len > sizeof dev->frame) {
            /* Never so: the buffer grows only while it holds less than one whole frame. Stated
             * here, at the loop's head, so that Eva keeps the bound its widening loses. */
            dev->frame_len = 0u;
        }
        fw_pair_service(dev);
        flash_service(dev);
        if (dev->flash_queued) {
            break; /* a COMMIT waits for the net to come to rest; the frames behind it wait too */
        }
        if (dev->frame_len > 0u && dev->frame[WIRE_FRAME_HDR_OFF_SYNC] != WIRE_SERIAL_SYNC) {
            discard(dev, 0u); /* noise between frames, not counted */
            continue;
        }
        if (dev->frame_len > WIRE_FRAME_HDR_OFF_LEN) {
            uint32_t flen = dev->frame[WIRE_FRAME_HDR_OFF_LEN];
            if (flen < WIRE_SERIAL_MIN_LEN || flen > WIRE_SERIAL_MAX_LEN) {
                resync(dev);
                continue;
            }
            uint32_t total = flen + WIRE_SERIAL_OVERHEAD;
            if (dev->frame_len >= total) {
                uint16_t crc = fw_ld16(dev->frame + WIRE_FRAME_OFF_CRC(flen));
                if (crc != fw_crc16(dev->frame + WIRE_FRAME_CRC_FROM, WIRE_FRAME_CRC_SPAN(flen))) {
                    resync(dev);
                    continue;
                }
                if (fw_tx_reply_free(dev) < WIRE_SERIAL_MAX_FRAME) {
                    break; /* wait for the host to take the replies */
                }
                execute(dev, dev->frame[WIRE_FRAME_HDR_OFF_CMD], dev->frame[WIRE_FRAME_HDR_OFF_SEQ],
                        dev->frame + WIRE_FRAME_OFF_PAYLOAD, WIRE_FRAME_PAYLOAD_LEN(flen));
                discard(dev, total);
                if (handled < INT_MAX) { /* a count, not a wrap, for any number of frames */
                    handled++;
                }
                continue;
            }
        }
        /* Need another byte: only here does the buffer grow, and only while it holds less
         * than one whole frame (no LEN byte yet, or < total <= WIRE_SERIAL_MAX_FRAME). */
        uint32_t tail = dev->rx_tail;
        if (tail == dev->rx_head) {
            break;
        }
        uint8_t b = dev->rx_ring[tail & (FW_RX_RING_BYTES - 1u)];
        dev->rx_tail = tail + 1u;
        if (dev->frame_len == 0u && b != WIRE_SERIAL_SYNC) {
            continue; /* noise between frames */
        }
        dev->frame[dev->frame_len++] = b;
    }
    return handled;
}
