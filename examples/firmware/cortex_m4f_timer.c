/*
 * cortex_m4f_timer.c: the generated controller driven by the SysTick
 * interrupt at 1 kHz on a Cortex-M4F: the handler takes one sample
 * (qube_platform.h: ENCODER READ, step, MOTOR WRITE); main() sleeps in WFI
 * between ticks. The core stacks the FPU registers for the handler itself
 * (lazy stacking, on by default), so the float step may run in it. On a
 * latched fault or a missed deadline the handler stops the motor and
 * SysTick for good.
 *
 * Build: as cortex_m4f_loop.c (see Makefile).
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
#define SYST_CSR_TICKINT 2u
#define SYST_CSR_CLKSOURCE 4u
#define ICSR (*(volatile uint32_t *)0xE000ED04u)
#define ICSR_PENDSTSET (1u << 26) /* SysTick pending again: an overrun */
#define ICSR_PENDSTCLR (1u << 25) /* writing 1 clears a pending SysTick */

static qube_ctrl_t controller;
static volatile unsigned char stopped; /* 1: no sample is ever taken again */

void SysTick_Handler(void);

/* SysTick off and its pending request cleared (turning the counter off
 * leaves a tick that is already pending, which would run this handler once
 * more); the flag covers any tick that slips through. */
static void stop_ticks(void)
{
    stopped = 1u;
    SYST_CSR = 0u;
    ICSR = ICSR_PENDSTCLR;
}

void SysTick_Handler(void)
{
    if (stopped) {
        return;
    }
    if (qube_sample(&controller)) {
        stop_ticks(); /* a latched fault: qube_sample has stopped the motor */
    } else if (ICSR & ICSR_PENDSTSET) {
        stop_ticks(); /* the next tick came during the step */
        qube_stop(0u);
    }
}

int main(void)
{
    qube_ctrl_init(&controller);
    SYST_RVR = CPU_HZ / 1000u - 1u; /* QUBE_TS = 1 ms */
    SYST_CVR = 0u;
    SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_TICKINT | SYST_CSR_CLKSOURCE;
    for (;;) {
        __asm__ volatile("wfi");
    }
}
