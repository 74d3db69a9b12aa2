/*
 * cortex_m4f_loop.c: the generated controller in a 1 kHz polling loop on a
 * Cortex-M4F. SysTick counts the core clock down from CPU_HZ / 1000 and
 * sets its COUNTFLAG every millisecond; the loop waits for the flag, takes
 * one sample (qube_platform.h: ENCODER READ, step, MOTOR WRITE) and checks
 * that the flag has not come again meanwhile. It stops (0 V, amplifier
 * off) on a latched fault and on a missed deadline: the controller's
 * filters and counts assume exactly QUBE_TS per step.
 *
 * Build (see Makefile): arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb
 *   -mfpu=fpv4-sp-d16 -mfloat-abi=hard -std=c99 -O2 -ffp-contract=off with
 *   the float controller (qubegen codegen --float): measured by
 *   `make pil`, the whole controller's worst step is under a thousand
 *   instructions.
 */
#include <stdint.h>

#include "qube_controller.h"
#include "qube_platform.h"

#ifndef CPU_HZ
#define CPU_HZ 168000000u /* STM32F407 at full speed; set yours */
#endif

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_CSR_ENABLE 1u
#define SYST_CSR_CLKSOURCE 4u /* the core clock */
#define SYST_CSR_COUNTFLAG (1u << 16) /* set at each wrap, cleared by reading */

int main(void)
{
    static qube_ctrl_t controller;

    qube_ctrl_init(&controller);
    SYST_RVR = CPU_HZ / 1000u - 1u; /* QUBE_TS = 1 ms */
    SYST_CVR = 0u;
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_CLKSOURCE; /* no interrupt: polled */
    for (;;) {
        while (!(SYST_CSR & SYST_CSR_COUNTFLAG)) {
        }
        if (qube_sample(&controller)) {
            break; /* a latched fault: stopped */
        }
        if (SYST_CSR & SYST_CSR_COUNTFLAG) {
            qube_stop(0u); /* the next tick came during the step */
            break;
        }
    }
    for (;;) {
        __asm__ volatile("wfi"); /* stopped until reset */
    }
}
