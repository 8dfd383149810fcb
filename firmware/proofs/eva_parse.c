/*
 * eva_parse.c - Eva harness of the table parse (docs/proofs.md "Eva"): fw_table_parse over a
 * buffer of any bytes (an image the validator refused among them), then what the tick indexes
 * with the result: the table set select of any rope length and the robust table. Its writes
 * outside its locals must be the parsed table only (tools/prove.py checks Eva's outputs): the
 * A/B store's WP proof takes fw_table_parse's `assigns *taps` from here.
 * Not part of any build: only tools/prove.py reads it.
 */
#include "__fc_builtin.h"
#include "fw_internal.h"

static uint8_t img[FW_TABLE_MAX_BYTES];
static fw_taps_t taps;

int main(void)
{
    Frama_C_make_unknown((char *)img, sizeof img);
    fw_table_parse(&taps, img);
    const uint8_t cur = (uint8_t)Frama_C_interval(0, 255);
    const uint8_t sel = fw_set_select(&taps, cur, (uint16_t)Frama_C_interval(0, 65535), Frama_C_nondet(0, 1));
    const fw_tab_t *robust = &taps.tab[taps.robust_index];
    return taps.tab[sel].num_taps + robust->num_taps;
}
