/* fw_crc.c - the two checksums of the wire: CRC-32 (IEEE, = zlib.crc32) for tables and
 * CRC-16/CCITT-FALSE for serial frames. Bitwise (no lookup tables: the image must stay small,
 * and neither runs in the tick except CRC-16 over a 17-byte telemetry frame). */
#include "fw_internal.h"

uint32_t fw_crc32(const uint8_t *data, uint32_t len)
{
    uint32_t crc = 0xFFFFFFFFu;
    if (data == NULL) {
        return 0u;
    }
    /*@ loop invariant 0 <= i <= len;
        loop assigns i, crc;
        loop variant len - i; */
    for (uint32_t i = 0; i < len; i++) {
        crc ^= data[i];
        /*@ loop invariant 0 <= b <= 8;
            loop assigns b, crc;
            loop variant 8 - b; */
        for (unsigned b = 0; b < 8u; b++) {
            uint32_t mask = 0u - (crc & 1u);
            crc = (crc >> 1) ^ (0xEDB88320u & mask);
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

uint16_t fw_crc16(const uint8_t *data, uint32_t len) { return fw_crc16_update(0xFFFFu, data, len); }

uint16_t fw_crc16_update(uint16_t crc, const uint8_t *data, uint32_t len)
{
    if (data == NULL) {
        return crc;
    }
    /*@ loop invariant 0 <= i <= len;
        loop assigns i, crc;
        loop variant len - i; */
    for (uint32_t i = 0; i < len; i++) {
        crc = (uint16_t)(crc ^ (uint16_t)(data[i] << 8));
        /*@ loop invariant 0 <= b <= 8;
            loop assigns b, crc;
            loop variant 8 - b; */
        for (unsigned b = 0; b < 8u; b++) {
            if (crc & 0x8000u) {
                crc = (uint16_t)((crc << 1) ^ 0x1021u);
            } else {
                crc = (uint16_t)(crc << 1);
            }
        }
    }
    return crc;
}
