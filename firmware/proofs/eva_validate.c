/*
 * eva_validate.c - Eva harness of table and table-set validation (docs/proofs.md "Eva"): an
 * image of any bytes and any length up to the largest of this build, any device tick, through
 * fw_table_claimed_len (what boot reads of a slot) and fw_table_validate (COMMIT and boot).
 * Not part of any build: only tools/prove.py reads it.
 */
#include <string.h>

#include "__fc_builtin.h"
#include "fw_internal.h"

static uint8_t img[FW_TABLE_MAX_BYTES];

int main(void)
{
    Frama_C_make_unknown((char *)img, sizeof img);
    const uint32_t len = Frama_C_unsigned_int_interval(0u, sizeof img);
    const uint32_t tick_us = Frama_C_unsigned_int_interval(0u, UINT32_MAX);
    (void)fw_table_claimed_len(img, len);
    return fw_table_validate(img, len, tick_us);
}
