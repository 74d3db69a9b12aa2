/*
 * qube_board_scripted.h: a board for the Cortex-M4F firmware examples on
 * QEMU's mps2-an386 (tests/test_pil.py builds them with
 * -DQUBE_BOARD_HEADER='"qube_board_scripted.h"'). The encoders are
 * scripted, and every motor write, the amplifier's switch-off and the stop
 * are reported over semihosting, with a line for any sample or nonzero
 * voltage after the stop. SCENARIO 1: the read of sample 5 spins until
 * SysTick has wrapped (a missed deadline); SCENARIO 2: the arm reads 3.07
 * rad from sample 5 on (the arm-limit fault).
 */
#include <stdint.h>
#define SYST_CVR_T (*(volatile uint32_t *)0xE000E018u)
static void sh_write0(const char *s)
{
    register int r0 __asm__("r0") = 4;
    register const char *r1 __asm__("r1") = s;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}
static volatile unsigned long test_samples;
static volatile int test_stopped;
static inline int platform_read_arm_counts(long *counts)
{
    unsigned long k = test_samples++;
    if (test_stopped) {
        sh_write0("SAMPLE-AFTER-STOP\n");
    }
    *counts = (SCENARIO == 2 && k >= 5u) ? 1000L : 0L; /* 3.07 rad */
    if (SCENARIO == 1 && k == 5u) { /* spin until SysTick has wrapped: the tick comes mid-step */
        uint32_t start = SYST_CVR_T;
        while (SYST_CVR_T <= start) {
        }
    }
    return 1;
}
static inline int platform_read_pendulum_counts(long *counts) { *counts = 0L; return 1; }
static inline void platform_write_motor_voltage(qube_real_t volts)
{
    if (test_stopped && volts != (qube_real_t)0) {
        sh_write0("NONZERO-AFTER-STOP\n");
    }
    sh_write0(volts == (qube_real_t)0 ? "V0\n" : "V\n");
}
static inline void platform_disable_amplifier(void) { sh_write0("OFF\n"); test_stopped = 1; }
static inline void platform_report_stop(unsigned fault)
{
    sh_write0(fault == 0u ? "STOP overrun\n" : fault == 1u ? "STOP arm_limit\n" : "STOP other\n");
}
