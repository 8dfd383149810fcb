/*
 * slots.c - the two taps-table slots of the mps2-an385 build, in the reserved top 8 KB of the
 * 4 MB code memory (mps2.ld): slot A at 0x003FE000, slot B at 0x003FF000, erased (0xFF) in the
 * ELF. Same section and symbol names as on the LPC1768, so the host patches either image the
 * same way. Written at run time by the board's flash driver (board.c).
 */
#include <stdint.h>

#include "board.h"
#include "../common/erased_fill.h"

_Static_assert(MPS2_SLOT_SIZE == 4096u, "slot initialisers below are 4096 bytes");

__attribute__((section(".taps_slot_a"), used, aligned(256)))
uint8_t crane_taps_slot_a[MPS2_SLOT_SIZE] = {ERASED_FILL_4096};

__attribute__((section(".taps_slot_b"), used, aligned(256)))
uint8_t crane_taps_slot_b[MPS2_SLOT_SIZE] = {ERASED_FILL_4096};

/* The pairing records (port slots 2 and 3), erased: the board boots unpaired. */
__attribute__((section(".pair_slot_a"), used, aligned(256)))
uint8_t crane_pair_slot_a[MPS2_SLOT_SIZE] = {ERASED_FILL_4096};

__attribute__((section(".pair_slot_b"), used, aligned(256)))
uint8_t crane_pair_slot_b[MPS2_SLOT_SIZE] = {ERASED_FILL_4096};
