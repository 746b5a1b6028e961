/* CRC-16/CCITT-FALSE against the catalogue check value and vectors. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "crc16.h"

static void check_value(void **state)
{
    (void)state;
    /* The catalogue's check value (reveng CRC-16/IBM-3740, a.k.a. CCITT-FALSE). */
    assert_int_equal(crc16_ccitt((const uint8_t *)"123456789", 9), 0x29b1);
}

static void empty_is_init(void **state)
{
    (void)state;
    assert_int_equal(crc16_ccitt(NULL, 0), 0xffff);
}

static void known_vectors(void **state)
{
    (void)state;
    const uint8_t a[] = {'A'};
    assert_int_equal(crc16_ccitt(a, 1), 0xb915);
    const uint8_t zeros[4] = {0};
    assert_int_equal(crc16_ccitt(zeros, 4), 0x84c0);
}

static void incremental_matches_whole(void **state)
{
    (void)state;
    const uint8_t *s = (const uint8_t *)"123456789";
    uint16_t c = crc16_update(CRC16_INIT, s, 4);
    c = crc16_update(c, s + 4, 5);
    assert_int_equal(c, 0x29b1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(check_value),
        cmocka_unit_test(empty_is_init),
        cmocka_unit_test(known_vectors),
        cmocka_unit_test(incremental_matches_whole),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
