/*
 * fw_device_def.h - the full definition of struct fw_device, so that a port can
 * place the device statically (`static fw_device_t g_dev;`). Only the core
 * reads or writes its fields; ports and Python use the functions of
 * crane_fw.h. All buffers are fixed-size; their sizes are derived from the
 * build limits (CRANE_MAX_TAPS, CRANE_RING_TICKS) and wire.json.
 *
 * Concurrency on a microcontroller (single core): each field is written by
 * one context only.
 *   - tick ISR:        the axes (F rings, gates and net states), held input, tick-owned counters,
 *                      telemetry queue head, active table index (swap), rope state and
 *                      the selected table (tab_idx, tab_want, rope_*).
 *   - radio RX ISR:    xbee parser, radio mailbox (its writer side), radio counters.
 *   - protocol RX ISR: rx ring head, rx overflow count.
 *   - main loop (fw_device_poll, fw_device_joystick, fw_device_tx_take):
 *                      frame assembly, staging, queued flash work, pending
 *                      table, reply queue, counter bases (RESET_COUNTERS),
 *                      queue tails, the rope mailbox (ROPE_LENGTH).
 * Single-producer single-consumer rings publish with one aligned 32-bit store; a joystick
 * sample of several axes is published through a sequence-counted mailbox (fw_mail_t).
 */
#ifndef FW_DEVICE_DEF_H
#define FW_DEVICE_DEF_H

#include "crane_fw.h"

#if (CRANE_RING_TICKS & (CRANE_RING_TICKS - 1)) != 0 || CRANE_RING_TICKS < 2 || CRANE_RING_TICKS > 32768
#error "CRANE_RING_TICKS must be a power of two in 2..32768"
#endif
#if CRANE_MAX_TAPS < 1 || CRANE_MAX_TAPS > 255
#error "CRANE_MAX_TAPS must be in 1..255"
#endif

#if CRANE_AXES < 1 || CRANE_AXES > WIRE_JOY_MAX_AXES
#error "CRANE_AXES must be in 1..radio.joystick_max_axes (wire.json)"
#endif
#if CRANE_MAX_TABLES < 1 || CRANE_MAX_TABLES > 255
#error "CRANE_MAX_TABLES must be in 1..255"
#endif
#if CRANE_SET_MAX_TAPS < CRANE_MAX_TABLES
#error "CRANE_SET_MAX_TAPS must be at least CRANE_MAX_TABLES (one tap per table)"
#endif

/* Taps of a parsed set: a single table of CRANE_MAX_TAPS or a set of CRANE_SET_MAX_TAPS. */
#define FW_POOL_TAPS (CRANE_SET_MAX_TAPS > CRANE_MAX_TAPS ? CRANE_SET_MAX_TAPS : CRANE_MAX_TAPS)
/* Largest image of this build: a single table (header + taps + CRC-32) or a table set. */
#define FW_SINGLE_MAX_BYTES WIRE_TABLE_BYTES(CRANE_MAX_TAPS)
#define FW_SET_MAX_BYTES WIRE_SET_BYTES(CRANE_MAX_TABLES, CRANE_SET_MAX_TAPS)
#define FW_TABLE_MAX_BYTES (FW_SET_MAX_BYTES > FW_SINGLE_MAX_BYTES ? FW_SET_MAX_BYTES : FW_SINGLE_MAX_BYTES)
#if FW_TABLE_MAX_BYTES > 65535
#error "a table image must fit the u16 offsets and lengths of the protocol"
#endif
/* Bytes of a TELEMETRY_SAMPLE payload of this build: axis 0's fields, then the other axes'. */
#define FW_TELEM_SAMPLE_BYTES (WIRE_TELEMETRY_SAMPLE_SIZE + WIRE_TELEM_AXIS_SIZE * (CRANE_AXES - 1u))
/* Largest WRITE_TABLE chunk and READ_TABLE read that fit one frame. */
#define FW_CHUNK_MAX_BYTES (WIRE_SERIAL_MAX_PAYLOAD - WIRE_WRITE_TABLE_REQ_SIZE)
#define FW_READ_MAX_BYTES (WIRE_SERIAL_MAX_PAYLOAD - WIRE_READ_TABLE_REP_SIZE)
/* Queue sizes (powers of two). */
#ifndef FW_RX_RING_BYTES
#define FW_RX_RING_BYTES 512u
#endif
#ifndef FW_TX_REPLY_BYTES
#define FW_TX_REPLY_BYTES 512u
#endif
#ifndef FW_TX_TELEM_BYTES
#define FW_TX_TELEM_BYTES 256u
#endif
/* Largest XBee frame data (type byte .. RF data) kept; RF data is at most 100 bytes. */
#define FW_XBEE_MAX_DATA 112u
/* The built-in default table's link timeout (wire.json link.default_timeout_us). */
#define FW_DEFAULT_LINK_TIMEOUT_US WIRE_LINK_DEFAULT_TIMEOUT_US
/* How long a COMMIT waits for the net to come to rest on a port whose flash work stops the
 * tick (fw_port_t.flash_stalls_tick), counted in ticks of the device (never CPU cycles, which stop
 * while the CPU sleeps): wire.json serial.commit_rest_wait_us, then FLASH_ERROR. */
#define FW_FLASH_IDLE_WAIT_US WIRE_COMMIT_REST_WAIT_US

/* Sentinels. */
#define FW_SLOT_NONE 0xFFu              /* slot_of: a table in no flash slot (the built-in default) */
#define FW_TICKS_SATURATED 0xFFFFFFFFu  /* sample_age: longer ago than a uint32_t counts */
/* tx_src: the queue whose frame fw_device_tx_take is sending. */
enum { FW_TX_SRC_NONE = 0, FW_TX_SRC_REPLY = 1, FW_TX_SRC_TELEM = 2 };

/* One table of a set: its taps are delay[first .. first + num_taps - 1] of the set. */
typedef struct fw_tab {
    uint16_t first;
    uint16_t num_taps;
    uint16_t max_delay;          /* delay of its last tap (its duration in ticks) */
} fw_tab_t;

/* The output stage's compensation of one axis (wire.json table_set.actuator, docs/firmware.md
 * "Actuator compensation"): all Q15 of full scale (32767) but the scales (Q15, 32768 = 1.0). */
typedef struct fw_act {
    uint16_t deadband[2];        /* the jump past the dead band once engaged: [0] positive, [1] negative side */
    uint16_t scale[2];           /* gain on |y|, per side as deadband */
    uint16_t engage;             /* |y| >= engage engages the jump in the sign of y (1 .. engage_max) */
    uint16_t release;            /* engaged stays engaged while |y| > release, same sign (< engage) */
    uint16_t rate;               /* most change of the output per tick; 0: no limit */
} fw_act_t;

/* A table set in its parsed form, as the tick reads it (a single 'TAPS' table: a set of one
 * table, rope source NONE). */
typedef struct fw_taps {
    uint16_t qualify_ticks;
    uint16_t deadband_q15;
    uint16_t link_timeout_ticks;
    uint16_t flags;              /* wire.json table.flags */
    uint32_t sequence;
    uint16_t adc_centre_lsb;     /* XBee I/O-sample joystick calibration (wire.json radio.io_sample) */
    uint16_t adc_span_lsb;       /* 0: I/O-sample frames do not drive */
    uint8_t num_tables;          /* 1 .. CRANE_MAX_TABLES */
    uint8_t rope_source;         /* WIRE_ROPE_SRC_* */
    uint8_t robust_index;        /* the table of a rope fault */
    uint8_t unshaped_axes;       /* bit i: axis i passes its accepted input straight through (0 for a 'TAPS' table) */
    uint16_t hysteresis_mm;
    uint16_t rope_stale_ticks;   /* COMMAND: a value this old is a fault */
    /* ADC: a count below adc_lo_lsb or above adc_hi_lsb is a NAMUR fault (computed at parse);
     * else L = len_4ma_mm + (count - adc_4ma_lsb) * (len_20ma_mm - len_4ma_mm) / (adc_span_lsb + 1),
     * adc_span_lsb + 1 the counts from 4 to 20 mA (adc_20ma_lsb - adc_4ma_lsb: stored less one,
     * so that a zeroed set divides by 1). All four are set at parse for a usable calibration
     * (0 < span, 20 mA <= 4095: always in a valid set) and 0 otherwise. */
    uint16_t rope_adc_lo_lsb, rope_adc_hi_lsb;
    uint16_t rope_adc_4ma_lsb, rope_adc_span_lsb;
    uint16_t rope_4ma_mm, rope_20ma_mm;
    uint8_t act_axes;            /* bit i: axis i has compensation act[i] (ACTUATOR sets; 0 otherwise) */
    fw_act_t act[CRANE_AXES];
    uint16_t lower_mm[CRANE_MAX_TABLES]; /* table i is for rope lengths from lower_mm[i] (lower_mm[0] = 0) */
    fw_tab_t tab[CRANE_MAX_TABLES];
    uint16_t delay[FW_POOL_TAPS];
    uint16_t gain[FW_POOL_TAPS];
} fw_taps_t;

/* One shaped axis (tick): its gate, the future-output ring and its output, docs/firmware.md
 * "The net". The table set and the input's flags are the device's, shared by every axis. */
typedef struct fw_axis {
    int64_t y_acc;                  /* Y: sum of the parts delivered so far (Q30); y = round(Y / 2^15) */
    /* run_len, accepted, drain_left, discard_left: adjacent, the tick reads them at once to tell
     * an axis at rest (fw_device.c axis_at_rest) */
    uint16_t run_len;               /* length of the current nonzero input run (saturating) */
    int16_t accepted;               /* accepted input a of the last tick (the gate's output) */
    uint16_t drain_left;            /* ticks after this one whose F slot may still hold a part */
    uint16_t discard_left;          /* ticks whose F slot is dropped unread (an immediate stop) */
    int16_t input;                  /* input of the last tick (after watchdog, deadband, STOP, enable) */
    int16_t output;                 /* shaped command of the last tick */
    int32_t *fut;                   /* F (CRANE_RING_TICKS slots): parts g_k * dx (Q30) scattered to
                                     * the tick they are due; the device's ring[i] or the port's */
    int16_t command;                /* the shaped command y of the last tick, before the output stage */
    int8_t act_dir;                 /* the compensation's engaged side: +1, -1, or 0 (not engaged) */
    uint8_t run_accepted;           /* the current run reached qualify_ticks and was accepted */
    uint8_t state;                  /* wire.json states */
} fw_axis_t;

/* A joystick sample mailbox of all axes (one writer context, the tick reads): the writer makes
 * seq odd, writes the values and flags, then makes it even again (one aligned 32-bit store each);
 * the tick takes a sample only when seq is even, new, and unchanged after it copied the values,
 * else it takes it at a later tick. So a tick never sees half a sample, whichever context
 * interrupts which (docs/firmware.md "Axes"). */
typedef struct fw_mail {
    volatile uint32_t seq;
    volatile int16_t value[CRANE_AXES];  /* Q15, -32767..32767; axes a sample did not carry: 0 */
    volatile uint8_t flags;              /* wire.json radio.joystick_flags */
} fw_mail_t;

/* XBee API frame parser state (radio RX ISR). */
typedef struct fw_xbee {
    uint8_t api_mode;   /* 1 or 2 */
    uint8_t phase;      /* FW_XB_* in fw_radio.c */
    uint8_t escaped;    /* mode 2: the previous byte was 0x7D */
    uint8_t sum;        /* running sum of frame data */
    uint8_t len_hi;     /* the length's high byte, until its low byte comes */
    uint16_t len;       /* frame data length from the header, once accepted (1 .. FW_XBEE_MAX_DATA) */
    uint16_t pos;       /* frame data bytes received */
    uint8_t data[FW_XBEE_MAX_DATA];
} fw_xbee_t;

/* Pairing (docs/firmware.md "Pairing and replay"). The record's RAM copy is written by the main
 * loop (fw_pair.c) and read by the radio ISR; the ISR's tracking of the remote's session and
 * sequence, its save requests and teach-in captures are written by the radio ISR only (handed
 * over through post counts, as the mailboxes are). */
typedef struct fw_pair {
    /* main loop */
    volatile uint8_t paired;        /* 1: addr64 is the paired remote */
    volatile uint8_t session_known; /* 1: session is the last session allowed to drive */
    volatile uint8_t live;          /* 1: session was written in this boot: its samples drive */
    volatile uint8_t teach;         /* 1: a teach-in is armed */
    volatile uint8_t gen;           /* changes with every new pairing: the ISR restarts its tracking */
    uint8_t slot;                   /* port slot of the record in force (2, 3), FW_SLOT_NONE */
    volatile uint16_t session;
    uint8_t addr64[8];              /* big endian, as in the RX64 frame */
    uint32_t sequence;              /* of the record in force */
    uint32_t teach_until;           /* tick count at which the teach-in ends */
    uint8_t want_seen, taught_seen; /* post counts the main loop has handled */
    /* radio ISR */
    uint8_t cur_valid;              /* cur_session / last_seq track the paired remote */
    uint8_t cur_gen;                /* gen when the tracking started */
    uint16_t cur_session;
    uint16_t last_seq;              /* newest seq of cur_session seen from the paired remote */
    volatile uint16_t want_session; /* a new session to be written before it drives */
    volatile uint8_t want_count;
    volatile uint8_t taught_count;  /* teach-in captures */
    uint8_t teach_addr64[8];
    volatile uint16_t teach_session;
    volatile uint8_t teach_has_session;
} fw_pair_t;

struct fw_device {
    uint32_t magic;                 /* FW_DEVICE_MAGIC once initialised */
    fw_port_t port;                 /* copy of the port services */
    uint32_t tick_us;

    /* Tables: two parsed tables and their images; active_idx selects the
     * one in force, the other is free for a pending commit. */
    fw_taps_t taps[2];
    uint8_t image[2][FW_TABLE_MAX_BYTES];
    uint16_t image_len[2];
    volatile uint8_t active_idx;
    volatile uint8_t pending;       /* 1: taps[!active_idx] comes into force at the next tick */
    uint8_t slot_of[2];             /* flash slot (0, 1) of each table, FW_SLOT_NONE = built-in */

    /* The shaped axes: their gates and future-output rings (tick); build.axis_names in order. */
    fw_axis_t axis[CRANE_AXES];
    uint32_t tick;                  /* ticks run so far; the index of the next tick */

    /* Input: radio and bench mailboxes (fw_mail_t), the seq of the sample each last gave. */
    fw_mail_t radio_mail;
    fw_mail_t bench_mail;
    uint32_t radio_seen;
    uint32_t bench_seen;
    int16_t held[CRANE_AXES];       /* last valid sample, per axis */
    uint8_t held_flags;             /* its flags (a bench sample: ENABLE) */
    uint32_t sample_age;            /* ticks since the last valid sample (saturating at FW_TICKS_SATURATED) */
    uint8_t link_up;

    /* Counters: each written by one context; RESET_COUNTERS moves the base. */
    volatile uint32_t counters[FW_COUNTER_COUNT];
    uint32_t counter_base[FW_COUNTER_COUNT];
    volatile uint32_t rx_overflow;  /* protocol RX ring overflows (RX ISR), part of serial_dropped */
    uint32_t rx_overflow_base;

    /* Overrun detection. */
    uint32_t last_start;
    uint32_t late_after;            /* a start this long after last_start is late: timer_per_tick * 9/8
                                     * (UINT32_MAX until the first tick has a start) */
    uint8_t timed;                  /* the port has a timer (timer_counter or timer_now) and timer_per_tick */

    /* Telemetry. */
    volatile uint8_t telem_on;
    volatile uint8_t telem_decim;
    uint8_t telem_count;

    /* Protocol: RX ring (RX ISR -> poll), frame assembly, staging. */
    uint8_t rx_ring[FW_RX_RING_BYTES];
    volatile uint32_t rx_head, rx_tail;
    uint8_t frame[WIRE_SERIAL_MAX_FRAME];
    uint16_t frame_len;
    uint8_t staging[FW_TABLE_MAX_BYTES];
    uint16_t staged_len;
    uint8_t last_error;

    /* TX: replies (poll -> tx_take) and telemetry (tick -> tx_take). */
    uint8_t tx_reply[FW_TX_REPLY_BYTES];
    volatile uint32_t txr_head, txr_tail;
    uint8_t tx_telem[FW_TX_TELEM_BYTES];
    volatile uint32_t txt_head, txt_tail;
    uint8_t tx_src;                 /* FW_TX_SRC_*: the queue of the frame being sent */
    uint16_t tx_left;               /* bytes of that frame still to send */

    /* Radio. */
    fw_xbee_t xbee;

    /* Flash work of an accepted COMMIT, waiting until the port allows it (fw_device_poll).
     * Last in the struct, so the offsets of the fields the tick reads stay as they were. */
    uint8_t flash_queued;           /* 1: staging waits to be programmed into flash_slot */
    uint8_t flash_slot;             /* the slot not in force */
    uint8_t flash_req_seq;          /* SEQ of the COMMIT request, for its reply */
    uint32_t flash_since;           /* tick count when the work was queued */

    /* Pairing (after the flash work, for the same reason). */
    fw_pair_t pair;

    /* Rope length and table selection (tick; rope_mail: main loop -> tick, value in bits 0..15,
     * a post count in bits 24..31). docs/firmware.md "Table sets". */
    volatile uint32_t rope_mail;
    volatile uint32_t rope_radio_mail; /* the same from version 3 joystick payloads (radio RX ISR) */
    uint8_t rope_seen;
    uint8_t rope_radio_seen;
    uint8_t rope_fault;             /* 0 ok, 1 faulty or stale, 2 cleared: waiting for the input to read 0 */
    volatile uint8_t tab_idx;       /* the table of the set in force for new increments */
    uint8_t tab_want;               /* the table the rope length selects (with hysteresis) */
    uint16_t rope_mm;               /* last valid rope length */
    uint32_t rope_age;              /* ticks since the last ROPE_LENGTH (saturating) */
    uint8_t tab_fresh;              /* 1: select without hysteresis at the next tick (after init) */
    volatile uint8_t board_fault;   /* WIRE_BOARD_FAULT_* bits the port reported: never drive (last of
                                     * the fields: adding it moved no other field's offset) */

#ifndef CRANE_RINGS_EXTERNAL
    /* The axes' future-output rings, unless the port places them (fw_port_t.rings: the LPC1768
     * spreads them over its two RAM regions). Last, as the largest part. */
    int32_t ring[CRANE_AXES][CRANE_RING_TICKS];
#endif
};

#define FW_DEVICE_MAGIC 0x43524E45u /* "ENRC" */

#endif /* FW_DEVICE_DEF_H */
