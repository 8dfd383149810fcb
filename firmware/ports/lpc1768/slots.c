/*
 * slots.c - the two taps-table slots of the LPC1768, each one whole 4 KB flash sector, erased
 * (0xFF) in the image: sector 4 (0x4000) = slot A, sector 5 (0x5000) = slot B; and the two
 * pairing-record slots (port slots 2 and 3, docs/firmware.md "Pairing and replay"): sector 6
 * (0x6000) and sector 7 (0x7000), erased in the image too (an erased board is unpaired).
 *
 * They are ordinary const objects in named sections (.taps_slot_a, .taps_slot_b, placed by
 * lpc1768.ld), so the ELF and the .bin carry them as file bytes the host can patch offline: a
 * valid table written at crane_taps_slot_a boots as slot A. At run time only the IAP ROM changes
 * them; the code reads them through the pointers of flash_read (this file is a translation unit of
 * its own and the build uses no LTO, so the compiler never assumes their 0xFF contents).
 */
#include <stdint.h>

#include "board.h"
#include "../common/erased_fill.h"

_Static_assert(LPC1768_SLOT_SIZE == 4096u, "slot initialisers below are 4096 bytes");

__attribute__((section(".taps_slot_a"), used, aligned(256)))
const uint8_t crane_taps_slot_a[LPC1768_SLOT_SIZE] = {ERASED_FILL_4096};

__attribute__((section(".taps_slot_b"), used, aligned(256)))
const uint8_t crane_taps_slot_b[LPC1768_SLOT_SIZE] = {ERASED_FILL_4096};

__attribute__((section(".pair_slot_a"), used, aligned(256)))
const uint8_t crane_pair_slot_a[LPC1768_SLOT_SIZE] = {ERASED_FILL_4096};

__attribute__((section(".pair_slot_b"), used, aligned(256)))
const uint8_t crane_pair_slot_b[LPC1768_SLOT_SIZE] = {ERASED_FILL_4096};
