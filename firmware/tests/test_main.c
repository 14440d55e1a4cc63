/* Host unit tests of firmware/core, built with -fsanitize=address,undefined. Prints one line
 * "N passed, N failed" (and the failing checks above it); exits nonzero on any failure.
 * Usage: test_core [golden-file ...] */
#include <stdio.h>
#include <stdlib.h>

#include "check.h"
#include "golden.h"

check_ctx_t g_check;

void check_one(int ok, const char *what, const char *file, int line)
{
    if (ok) {
        g_check.passed++;
        return;
    }
    g_check.failed++;
    printf("FAIL %s: %s (%s:%d)\n", g_check.test ? g_check.test : "?", what, file, line);
}

void check_eq(long a, long b, const char *what, const char *file, int line)
{
    if (a != b)
        printf("     %ld != %ld\n", a, b);
    check_one(a == b, what, file, line);
}

#define TEST(fn)                                                                                   \
    do {                                                                                           \
        void fn(void);                                                                             \
        g_check.test = #fn;                                                                        \
        fn();                                                                                      \
    } while (0)

int main(int argc, char **argv)
{
    int k;
    TEST(test_crc_vectors);
    TEST(test_crc_table_matches_bitwise);
    TEST(test_parser_simple);
    TEST(test_parser_stuffing);
    TEST(test_parser_resync_and_garbage);
    TEST(test_parser_byte_timeout);
    TEST(test_parser_bad_length_and_overflow);
    TEST(test_parser_random_stream);
    TEST(test_table_read_layout);
    TEST(test_table_write_rules);
    TEST(test_table_eeprom_lock);
    TEST(test_table_limits_in_same_write);
    TEST(test_table_id_rules);
    TEST(test_table_prepared_write_matches_general);
    TEST(test_nv_valid);
    TEST(test_servo_pulse_map);
    TEST(test_servo_profile_velocity);
    TEST(test_servo_profile_trapezoid);
    TEST(test_servo_time_based);
    TEST(test_servo_slew_and_moving);
    TEST(test_servo_homing_offset);
    TEST(test_servo_clamp_property);
    TEST(test_servo_power_up);
    TEST(test_watchdog);
    TEST(test_voltage_and_temperature);
    TEST(test_dev_ping_and_broadcast);
    TEST(test_dev_return_delay);
    TEST(test_dev_sync_read_back_to_back);
    TEST(test_dev_sync_read_foreign_peer);
    TEST(test_dev_fast_sync_read_foreign);
    TEST(test_dev_bulk);
    TEST(test_dev_reg_write_action);
    TEST(test_dev_reboot_factory_reset);
    TEST(test_dev_status_return_level);
    TEST(test_dev_bad_input);
    TEST(test_dev_id_and_baud_change);
    TEST(test_dev_mid_packet_host_stop);
    TEST(test_dev_random_bytes_never_wedge);
    TEST(test_dev_indirect_address);
    TEST(test_dev_indirect_write_all_or_nothing);
    g_check.test = "golden";
    for (k = 1; k < argc; k++)
        golden_run(argv[k]);
    printf("%d passed, %d failed\n", g_check.passed, g_check.failed);
    return g_check.failed ? 1 : 0;
}
