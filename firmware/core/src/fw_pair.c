/*
 * fw_pair.c - the pairing record and its commands (main loop only).
 *
 * The board holds the 64-bit address of its one paired remote and the last
 * remote session allowed to drive (wire.json radio.pairing_record), in two
 * flash records (port slots 2 and 3, fw_port_t.pair_slots) written
 * alternately: a record is erased and programmed whole into the slot not in
 * force, read back and checked, and only then is the RAM copy changed. At
 * boot the valid record (magic, layout, known flags, CRC-32) with the newer
 * sequence (serial-number arithmetic) wins, so a power cut at any byte of a
 * write leaves the old record or the new one, never a mix; no valid record:
 * unpaired. A port without pairing slots keeps the pairing in RAM only (a
 * reset unpairs: safe, no radio input drives).
 *
 * Writes happen at three places: PAIR_SET / PAIR_CLEAR (at rest only, before
 * the reply), a teach-in capture (PAIR_TEACH armed at rest, written when the
 * radio ISR captured a sample), and a new remote session the radio ISR saw
 * (written before that session drives; where the port's flash stops the
 * tick, only at rest). docs/firmware.md "Pairing and replay".
 */
#include <string.h>

#include "fw_internal.h"

#define PAIR_SLOT0 2u

/*@ requires \valid(out + (0 .. 7));
    assigns out[0 .. 7]; */
static void addr_to_be(uint8_t out[8], uint64_t v)
{
    /*@ loop invariant 0 <= i <= 8;
        loop assigns i, out[0 .. 7];
        loop variant 8 - i; */
    for (unsigned i = 0; i < 8u; i++) {
        out[i] = (uint8_t)(v >> (56u - 8u * i));
    }
}

static uint64_t addr_from_be(const uint8_t in[8])
{
    uint64_t v = 0u;
    for (unsigned i = 0; i < 8u; i++) {
        v = (v << 8) | in[i];
    }
    return v;
}

static uint64_t ld64(const uint8_t *p) { return (uint64_t)fw_ld32(p) | ((uint64_t)fw_ld32(p + 4) << 32); }
/*@ requires \valid(p + (0 .. 7));
    assigns p[0 .. 7]; */
static void st64(uint8_t *p, uint64_t v)
{
    fw_st32(p, (uint32_t)v);
    fw_st32(p + 4, (uint32_t)(v >> 32));
}

/*@ requires \valid_read(dev);
    assigns \nothing;
    ensures \result != 0 ==> dev->port.flash_erase != \null && dev->port.flash_program != \null &&
                             dev->port.flash_read != \null; */
static int have_flash(const fw_device_t *dev)
{
    const fw_port_t *pt = &dev->port;
    return pt->pair_slots >= 2u && pt->flash_erase != NULL && pt->flash_program != NULL && pt->flash_read != NULL;
}

/* A record image that can be in force: magic, layout, known flags, reserved 0, CRC. */
static int record_valid(const uint8_t *r)
{
    return fw_ld32(r + WIRE_PAIR_OFF_MAGIC) == WIRE_PAIR_MAGIC &&
           fw_ld16(r + WIRE_PAIR_OFF_LAYOUT_VERSION) == WIRE_PAIR_LAYOUT_VERSION &&
           (fw_ld16(r + WIRE_PAIR_OFF_FLAGS) & ~(uint32_t)WIRE_PAIR_FLAGS_KNOWN) == 0u &&
           fw_ld16(r + WIRE_PAIR_OFF_RESERVED) == 0u &&
           fw_ld32(r + WIRE_PAIR_OFF_CRC32) == fw_crc32(r, WIRE_PAIR_OFF_CRC32);
}

/* Put a record's content in force in RAM. paired goes to 0 first and to its value last, so the
 * radio ISR, which may run in between, sees either no pairing or the whole new one. */
/*@ requires \valid(dev);
    assigns dev->pair.paired, dev->pair.addr64[0 .. 7], dev->pair.session, dev->pair.session_known,
            dev->pair.sequence, dev->pair.slot;
    ensures dev->pair.slot == slot && dev->pair.sequence == sequence; */
static void use_record(fw_device_t *dev, uint16_t flags, uint64_t addr64, uint16_t session, uint32_t sequence,
                       uint8_t slot)
{
    fw_pair_t *pr = &dev->pair;
    pr->paired = 0u;
    addr_to_be(pr->addr64, addr64);
    pr->session = session;
    pr->session_known = (flags & WIRE_PAIR_FLAG_SESSION_KNOWN) != 0u;
    pr->sequence = sequence;
    pr->slot = slot;
    pr->paired = (flags & WIRE_PAIR_FLAG_PAIRED) != 0u;
}

void fw_pair_init(fw_device_t *dev)
{
    fw_pair_t *pr = &dev->pair;
    memset(pr, 0, sizeof *pr);
    pr->slot = FW_SLOT_NONE;
    if (!have_flash(dev)) {
        return;
    }
    const uint8_t *best = NULL;
    unsigned best_slot = 0u;
    for (unsigned s = PAIR_SLOT0; s < PAIR_SLOT0 + 2u; s++) {
        const uint8_t *r = dev->port.flash_read(dev->port.ctx, s);
        if (r == NULL || !record_valid(r)) {
            continue;
        }
        if (best == NULL ||
            fw_newer32(fw_ld32(r + WIRE_PAIR_OFF_SEQUENCE), fw_ld32(best + WIRE_PAIR_OFF_SEQUENCE))) {
            best = r;
            best_slot = s;
        }
    }
    if (best != NULL) {
        use_record(dev, fw_ld16(best + WIRE_PAIR_OFF_FLAGS), ld64(best + WIRE_PAIR_OFF_ADDR64),
                   fw_ld16(best + WIRE_PAIR_OFF_SESSION), fw_ld32(best + WIRE_PAIR_OFF_SEQUENCE), (uint8_t)best_slot);
    }
}

/* Write a new record (the slot not in force, one more sequence) and put it in force. On a flash
 * failure the record in force stays and FLASH_ERROR is returned. Its WP contract (docs/proofs.md
 * "The A/B store"): of the flash, only the pairing slot not in force may change (never a table
 * slot, never the record in force), and a failed write leaves the record in force as it was. */
/*@ requires \valid(dev);
    requires port: fw_store_port(dev->port);
    assigns fw_flash_cell[dev->pair.slot == PAIR_SLOT0 ? PAIR_SLOT0 + 1u : PAIR_SLOT0],
            dev->pair.paired, dev->pair.addr64[0 .. 7], dev->pair.session, dev->pair.session_known,
            dev->pair.sequence, dev->pair.slot;
    ensures pair_codes: \result == WIRE_ERR_OK || \result == WIRE_ERR_FLASH_ERROR;
    // what the assigns clause gives, named (the broken-copy test): the table slots and the
    // pairing slot in force keep their bytes
    ensures pair_flash: fw_flash_cell[0] == \old(fw_flash_cell[0]) && fw_flash_cell[1] == \old(fw_flash_cell[1]) &&
        ((\old(dev->pair.slot) == PAIR_SLOT0 || \old(dev->pair.slot) == PAIR_SLOT0 + 1u) ==>
            fw_flash_cell[\old(dev->pair.slot)] == \old(fw_flash_cell[\old(dev->pair.slot)]));
    // pair_kept: a failed write leaves the record in force as it was, field by field
    ensures pair_kept: \result != WIRE_ERR_OK ==> dev->pair.slot == \old(dev->pair.slot);
    ensures pair_kept: \result != WIRE_ERR_OK ==> dev->pair.sequence == \old(dev->pair.sequence);
    ensures pair_kept: \result != WIRE_ERR_OK ==> dev->pair.paired == \old(dev->pair.paired);
    ensures pair_kept: \result != WIRE_ERR_OK ==> dev->pair.session == \old(dev->pair.session);
    ensures pair_kept: \result != WIRE_ERR_OK ==> dev->pair.session_known == \old(dev->pair.session_known);
    ensures pair_kept: \result != WIRE_ERR_OK ==>
        \forall integer i; 0 <= i < 8 ==> dev->pair.addr64[i] == \old(dev->pair.addr64[i]);
    ensures pair_moved: \result == WIRE_ERR_OK ==> dev->pair.sequence == (uint32_t)(\old(dev->pair.sequence) + 1); */
static int pair_write(fw_device_t *dev, uint16_t flags, uint64_t addr64, uint16_t session)
{
    fw_pair_t *pr = &dev->pair;
    uint8_t rec[WIRE_PAIR_SIZE] = {0};
    const uint32_t sequence = pr->sequence + 1u;
    fw_st32(rec + WIRE_PAIR_OFF_MAGIC, WIRE_PAIR_MAGIC);
    fw_st16(rec + WIRE_PAIR_OFF_LAYOUT_VERSION, WIRE_PAIR_LAYOUT_VERSION);
    fw_st16(rec + WIRE_PAIR_OFF_FLAGS, flags);
    st64(rec + WIRE_PAIR_OFF_ADDR64, addr64);
    fw_st16(rec + WIRE_PAIR_OFF_SESSION, session);
    fw_st32(rec + WIRE_PAIR_OFF_SEQUENCE, sequence);
    fw_st32(rec + WIRE_PAIR_OFF_CRC32, fw_crc32(rec, WIRE_PAIR_OFF_CRC32));
    uint8_t slot = FW_SLOT_NONE;
    if (have_flash(dev)) {
        /* have_flash's ensures, which WP proves: stated here, Eva uses it (it does not tie a
         * result to the fields it was computed from) */
        /*@ assert flash_present: dev->port.flash_erase != \null && dev->port.flash_program != \null &&
                                  dev->port.flash_read != \null; */
        const fw_port_t *pt = &dev->port;
        slot = (uint8_t)(pr->slot == PAIR_SLOT0 ? PAIR_SLOT0 + 1u : PAIR_SLOT0);
        /*@ calls fw_spec_flash_erase; */
        if (pt->flash_erase(pt->ctx, slot) != 0) {
            return WIRE_ERR_FLASH_ERROR;
        }
        /*@ calls fw_spec_flash_program; */
        if (pt->flash_program(pt->ctx, slot, 0u, rec, sizeof rec) != 0) {
            return WIRE_ERR_FLASH_ERROR;
        }
        const uint8_t *back;
        /*@ calls fw_spec_flash_read; */
        back = pt->flash_read(pt->ctx, slot);
        if (back == NULL || !fw_same_bytes(back, rec, sizeof rec)) {
            return WIRE_ERR_FLASH_ERROR;
        }
    }
    use_record(dev, flags, addr64, session, sequence, slot);
    return WIRE_ERR_OK;
}

int fw_net_at_rest(const fw_device_t *dev)
{
    /*@ loop invariant 0 <= i <= CRANE_AXES;
        loop assigns i;
        loop variant CRANE_AXES - i; */
    for (unsigned i = 0; i < CRANE_AXES; i++) {
        const fw_axis_t *ax = &dev->axis[i];
        if (ax->state != WIRE_STATE_QUALIFY || ax->input != 0 || ax->output != 0) {
            return 0;
        }
    }
    return 1;
}

/* Flash work may run now: at rest, or any time on a port whose flash does not stop the tick. */
static int flash_allowed(const fw_device_t *dev) { return !dev->port.flash_stalls_tick || fw_net_at_rest(dev); }

/* A new pairing: the session written by it drives in this boot, the ISR's tracking restarts. */
static void new_pairing(fw_pair_t *pr, uint8_t live)
{
    pr->live = live;
    pr->gen = (uint8_t)(pr->gen + 1u);
}

void fw_pair_service(fw_device_t *dev)
{
    fw_pair_t *pr = &dev->pair;
    if (pr->teach) {
        const uint8_t n = pr->taught_count;
        if (n != pr->taught_seen && flash_allowed(dev)) {
            pr->taught_seen = n;
            uint64_t addr = addr_from_be(pr->teach_addr64);
            uint16_t flags = WIRE_PAIR_FLAG_PAIRED;
            if (pr->teach_has_session) {
                flags = (uint16_t)(flags | WIRE_PAIR_FLAG_SESSION_KNOWN);
            }
            if (pair_write(dev, flags, addr, pr->teach_session) == WIRE_ERR_OK) {
                new_pairing(pr, 1u);
                pr->want_seen = pr->want_count; /* requests before the teach-in are void */
            } else {
                dev->last_error = WIRE_ERR_FLASH_ERROR;
            }
            pr->teach = 0u;
        } else if ((int32_t)(dev->tick - pr->teach_until) >= 0) {
            pr->teach = 0u; /* timed out: the pairing in force stays */
            pr->taught_seen = pr->taught_count;
        }
        return;
    }
    const uint8_t w = pr->want_count;
    if (w != pr->want_seen && pr->paired && flash_allowed(dev)) {
        const uint16_t s = pr->want_session;
        pr->want_seen = w;
        if (pr->session_known && !fw_newer16(s, pr->session)) {
            return; /* the record's session (already written) or an older one: never written back */
        }
        pr->live = 0u;
        if (pair_write(dev, (uint16_t)(WIRE_PAIR_FLAG_PAIRED | WIRE_PAIR_FLAG_SESSION_KNOWN),
                       addr_from_be(pr->addr64), s) == WIRE_ERR_OK) {
            pr->live = 1u;
        } else {
            dev->last_error = WIRE_ERR_FLASH_ERROR;
        }
    }
}

/* ---------------- commands (fw_protocol.c dispatches, through wire.json's table) ---------------- */

static void reply_status(fw_device_t *dev, uint8_t cmd, uint8_t seq, int status)
{
    uint8_t s = (uint8_t)status;
    if (status != WIRE_ERR_OK) {
        dev->last_error = s;
    }
    (void)fw_tx_put_reply(dev, (uint8_t)(cmd | WIRE_SERIAL_REPLY_BIT), seq, &s, sizeof s);
}

void cmd_pair_get(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)req;
    (void)len;
    const fw_pair_t *pr = &dev->pair;
    uint8_t p[WIRE_PAIR_GET_REP_SIZE];
    p[WIRE_PAIR_GET_REP_OFF_STATUS] = WIRE_ERR_OK;
    p[WIRE_PAIR_GET_REP_OFF_PAIRED] = pr->paired;
    st64(p + WIRE_PAIR_GET_REP_OFF_ADDR64, pr->paired ? addr_from_be(pr->addr64) : 0u);
    p[WIRE_PAIR_GET_REP_OFF_SESSION_KNOWN] = pr->session_known;
    fw_st16(p + WIRE_PAIR_GET_REP_OFF_SESSION, pr->session);
    p[WIRE_PAIR_GET_REP_OFF_TEACH] = pr->teach;
    p[WIRE_PAIR_GET_REP_OFF_RECORD_SLOT] = pr->slot;
    fw_st32(p + WIRE_PAIR_GET_REP_OFF_RECORD_SEQUENCE, pr->sequence);
    (void)fw_tx_put_reply(dev, (uint8_t)(WIRE_CMD_PAIR_GET | WIRE_SERIAL_REPLY_BIT), seq, p, sizeof p);
}

void cmd_pair_set(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)len;
    const uint64_t addr = ld64(req + WIRE_PAIR_SET_REQ_OFF_ADDR64);
    if (addr == 0u || addr == 0xFFFFu || addr == UINT64_MAX) {
        reply_status(dev, WIRE_CMD_PAIR_SET, seq, WIRE_ERR_BAD_REQUEST);
        return;
    }
    if (!fw_net_at_rest(dev)) {
        reply_status(dev, WIRE_CMD_PAIR_SET, seq, WIRE_ERR_NOT_AT_REST);
        return;
    }
    dev->pair.teach = 0u;
    int err = pair_write(dev, WIRE_PAIR_FLAG_PAIRED, addr, 0u);
    if (err == WIRE_ERR_OK) {
        new_pairing(&dev->pair, 0u);
    }
    reply_status(dev, WIRE_CMD_PAIR_SET, seq, err);
}

void cmd_pair_clear(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)req;
    (void)len;
    if (!fw_net_at_rest(dev)) {
        reply_status(dev, WIRE_CMD_PAIR_CLEAR, seq, WIRE_ERR_NOT_AT_REST);
        return;
    }
    dev->pair.teach = 0u;
    /* No new_pairing: an unpaired board's samples never reach the tracking, and every way back
     * to paired (PAIR_SET, a teach-in) starts a new pairing itself. */
    reply_status(dev, WIRE_CMD_PAIR_CLEAR, seq, pair_write(dev, 0u, 0u, 0u));
}

void cmd_pair_teach(fw_device_t *dev, uint8_t seq, const uint8_t *req, uint32_t len)
{
    (void)len;
    fw_pair_t *pr = &dev->pair;
    const uint32_t s = req[WIRE_PAIR_TEACH_REQ_OFF_TIMEOUT_S];
    if (s == 0u) {
        pr->teach = 0u;
        reply_status(dev, WIRE_CMD_PAIR_TEACH, seq, WIRE_ERR_OK);
        return;
    }
    if (s > WIRE_PAIR_TEACH_MAX_S) {
        reply_status(dev, WIRE_CMD_PAIR_TEACH, seq, WIRE_ERR_BAD_REQUEST);
        return;
    }
    if (!fw_net_at_rest(dev)) {
        reply_status(dev, WIRE_CMD_PAIR_TEACH, seq, WIRE_ERR_NOT_AT_REST);
        return;
    }
    /* floor(s x 10^6 / tick_us) ticks: s <= 60 keeps s x 10^6 <= 6 x 10^7 < 2^32. */
    pr->teach_until = dev->tick + s * 1000000u / dev->tick_us;
    pr->taught_seen = pr->taught_count;
    pr->teach = 1u; /* published last: the ISR captures from now on */
    reply_status(dev, WIRE_CMD_PAIR_TEACH, seq, WIRE_ERR_OK);
}
