/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xffff, no reflection, no xorout):
 * the frame check of the host protocol.  Check value of "123456789": 0x29b1. */
#ifndef FACEDOME_CRC16_H
#define FACEDOME_CRC16_H

#include <stddef.h>
#include <stdint.h>

#define CRC16_INIT 0xffffu

uint16_t crc16_update(uint16_t crc, const uint8_t *data, size_t n);
uint16_t crc16_ccitt(const uint8_t *data, size_t n);

#endif
