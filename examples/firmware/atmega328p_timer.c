/*
 * atmega328p_timer.c: the generated controller driven by the Timer1
 * compare-match interrupt at 1 kHz on an ATmega328P at 16 MHz: the
 * interrupt takes one sample (qube_platform.h: ENCODER READ, step, MOTOR
 * WRITE); main() sleeps (idle mode) between ticks. The interrupt runs with
 * interrupts off, so keep other handlers short. On a latched fault or a
 * missed deadline the handler stops the motor and the timer for good.
 * Use the balance-only float controller (see atmega328p_loop.c).
 *
 * Build: as atmega328p_loop.c (see Makefile).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "qube_controller.h"
#include "qube_platform.h"

#if !defined(F_CPU)
#define F_CPU 16000000ul
#endif

static qube_ctrl_t controller;

/* The compare interrupt disabled and its flag cleared: no tick runs the
 * handler again. */
static void stop_ticks(void)
{
    TIMSK1 = 0u;
    TIFR1 = (uint8_t)(1u << OCF1A);
}

ISR(TIMER1_COMPA_vect)
{
    if (qube_sample(&controller)) {
        stop_ticks(); /* a latched fault: qube_sample has stopped the motor */
    } else if (TIFR1 & (1u << OCF1A)) {
        stop_ticks(); /* the next tick came during the step */
        qube_stop(0u);
    }
}

int main(void)
{
    qube_ctrl_init(&controller);
    TCCR1A = 0u;
    TCCR1B = (uint8_t)((1u << WGM12) | (1u << CS11) | (1u << CS10)); /* CTC, F_CPU/64 */
    OCR1A = (uint16_t)(F_CPU / 64ul / 1000ul - 1ul); /* 249: QUBE_TS = 1 ms */
    TIMSK1 = (uint8_t)(1u << OCIE1A);
    set_sleep_mode(SLEEP_MODE_IDLE); /* the timer keeps running */
    sei();
    for (;;) {
        sleep_mode();
    }
}
