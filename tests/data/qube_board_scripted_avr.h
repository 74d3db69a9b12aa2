/*
 * qube_board_scripted_avr.h: a board for the ATmega328P firmware examples on
 * simavr (tests/test_pil.py runs them with qubegen.pil's simavr runner and
 * -DQUBE_BOARD_HEADER='"qube_board_scripted_avr.h"'). The encoders are
 * scripted (hanging at rest; SCENARIO 1: the read of sample 5 spins until
 * the next compare match, a missed deadline), and every motor write, the
 * amplifier's switch-off and the stop go out on USART0, with a line for any
 * sample or nonzero voltage after the stop. Timer2 ends the run about 0.1 s
 * after power-up (interrupts off, sleep: the runner's end).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

static volatile unsigned long test_samples;
static volatile unsigned char test_stopped;
static volatile unsigned char test_overflows;

/* Before main: USART0 at 2 Mbaud, and Timer2 overflowing every 16.4 ms. */
__attribute__((naked, used, section(".init8"))) static void test_board_init(void)
{
    UBRR0 = 0u;
    UCSR0A = (uint8_t)(1u << U2X0);
    UCSR0B = (uint8_t)(1u << TXEN0);
    UCSR0C = (uint8_t)(3u << UCSZ00);
    TCCR2A = 0u;
    TCCR2B = (uint8_t)((1u << CS22) | (1u << CS21) | (1u << CS20)); /* F_CPU / 1024 */
    TIMSK2 = (uint8_t)(1u << TOIE2);
    sei();
}

ISR(TIMER2_OVF_vect)
{
    if (++test_overflows == 6u) { /* ~0.1 s: the end of the run */
        cli();
        sleep_enable();
        sleep_cpu();
    }
}

static void test_puts(const char *s)
{
    while (*s) {
        while (!(UCSR0A & (1u << UDRE0))) {
        }
        UDR0 = (uint8_t)*s++;
    }
}

static inline int platform_read_arm_counts(long *counts)
{
    unsigned long k = test_samples++;
    if (test_stopped) {
        test_puts("SAMPLE-AFTER-STOP\n");
    }
    *counts = 0L;
    if (SCENARIO == 1 && k == 5u) {
        while (!(TIFR1 & (1u << OCF1A))) {
        }
    }
    return 1;
}

static inline int platform_read_pendulum_counts(long *counts)
{
    *counts = 0L;
    return 1;
}

static inline void platform_write_motor_voltage(qube_real_t volts)
{
    if (test_stopped && volts != (qube_real_t)0) {
        test_puts("NONZERO-AFTER-STOP\n");
    }
    test_puts(volts == (qube_real_t)0 ? "V0\n" : "V\n");
}

static inline void platform_disable_amplifier(void)
{
    test_puts("OFF\n");
    test_stopped = 1u;
}

static inline void platform_report_stop(unsigned fault)
{
    test_puts(fault == 0u ? "STOP overrun\n" : "STOP fault\n");
}
