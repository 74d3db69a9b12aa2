/*
 * atmega328p_loop.c: the generated controller in a 1 kHz polling loop on
 * an ATmega328P at 16 MHz (Arduino Uno class). Timer1 in CTC mode counts
 * F_CPU / 64 and matches every 250 counts, 1 ms; the loop waits for the
 * compare flag, clears it, takes one sample (qube_platform.h: ENCODER
 * READ, step, MOTOR WRITE) and checks that the flag has not come again
 * meanwhile. It stops (0 V, amplifier off) on a latched fault and on a
 * missed deadline: the controller's filters and counts assume exactly
 * QUBE_TS per step.
 *
 * Use the balance-only float controller here (qubegen codegen --float
 * --balance-only; avr-gcc's double is a float too): `make pil` measures its
 * worst step at a quarter of the 16,000 cycles of a millisecond. The whole
 * controller's swing-up steps take 1.6 ms on this chip, so with it this
 * loop stops at once (on simavr, after its second sample).
 */
#include <avr/io.h>

#include "qube_controller.h"
#include "qube_platform.h"

#if !defined(F_CPU)
#define F_CPU 16000000ul
#endif

int main(void)
{
    static qube_ctrl_t controller;

    qube_ctrl_init(&controller);
    TCCR1A = 0u;
    TCCR1B = (uint8_t)((1u << WGM12) | (1u << CS11) | (1u << CS10)); /* CTC, F_CPU/64 */
    OCR1A = (uint16_t)(F_CPU / 64ul / 1000ul - 1ul); /* 249: QUBE_TS = 1 ms */
    for (;;) {
        while (!(TIFR1 & (1u << OCF1A))) {
        }
        TIFR1 = (uint8_t)(1u << OCF1A); /* cleared by writing 1 */
        if (qube_sample(&controller)) {
            break; /* a latched fault: stopped */
        }
        if (TIFR1 & (1u << OCF1A)) {
            qube_stop(0u); /* the next tick came during the step */
            break;
        }
    }
    TCCR1B = 0u; /* stopped until reset */
    for (;;) {
    }
}
