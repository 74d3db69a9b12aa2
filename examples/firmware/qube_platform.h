/*
 * qube_platform.h: the places every port of the controller fills in,
 * shared by the firmware examples. Each is a stub marked PLATFORM: replace
 * its body with your board's code (quadrature decoder or SPI to the
 * QUBE-Servo 2, PWM and direction to the amplifier, its enable line).
 *
 * Works with either generated controller: the whole one (swing-up, catch,
 * balance, latched faults; the default of qubegen codegen) and the
 * balance-only one (--balance-only), which have the same functions and bits.
 *
 * Angles are computed in qube_real_t only (no double constant at run
 * time): on a Cortex-M4F a stray double costs a software call per
 * operation; on the AVR double and float are the same 4 bytes.
 *
 * Before the first run, check the directions with the motor unpowered
 * (qube_controller.h, "Signs"): the gains assume them, and a wrong sign
 * turns the balance loop into positive feedback at up to QUBE_V_MAX.
 */
#ifndef QUBE_PLATFORM_H
#define QUBE_PLATFORM_H

#include <math.h>

#include "qube_controller.h"

/* The QUBE-Servo 2 encoders: 2048 counts per revolution. The constant is
 * folded at compile time into a qube_real_t. A float holds every count
 * exactly up to 2^24 counts (8,192 turns). */
#define QUBE_RAD_PER_COUNT ((qube_real_t)(6.283185307179586 / 2048.0))
/* The arm's reference, rad: 0 holds the arm where it was at power-up. */
#define QUBE_ARM_REFERENCE ((qube_real_t)0)

/* Your board's five functions: fill in the stubs below, or keep them in a
 * header of your own and build with -DQUBE_BOARD_HEADER='"my_board.h"' (the
 * tests build the examples so, with scripted encoders). */
#ifdef QUBE_BOARD_HEADER
#include QUBE_BOARD_HEADER
#else
/* PLATFORM, ENCODER READ: the arm encoder's counts since power-up (not
 * wrapped) into *counts; return 0 if the read failed (a bus error, a
 * decoder fault). Power up with the arm at the centre of its travel. */
static inline int platform_read_arm_counts(long *counts)
{
    *counts = 0L;
    return 1;
}

/* PLATFORM, ENCODER READ: the pendulum encoder's counts since power-up,
 * which must be with the pendulum hanging still (alpha = 0 hanging), not
 * wrapped; return 0 if the read failed. */
static inline int platform_read_pendulum_counts(long *counts)
{
    *counts = 0L;
    return 1;
}

/* PLATFORM, MOTOR WRITE: apply the voltage (V, |volts| <= QUBE_V_MAX) to
 * the motor driver, e.g. PWM duty volts / supply and the direction pin. */
static inline void platform_write_motor_voltage(qube_real_t volts)
{
    (void)volts;
}

/* PLATFORM: switch the amplifier off (its enable line), so that a stopped
 * controller cannot drive the motor whatever the PWM pins do. */
static inline void platform_disable_amplifier(void)
{
}

/* PLATFORM: tell the user why the loop stopped (an LED, a serial line):
 * the QUBE_FAULT_* bits of a latched fault, or 0 for a missed deadline. */
static inline void platform_report_stop(unsigned fault)
{
    (void)fault;
}
#endif /* QUBE_BOARD_HEADER */

/* Stop for good: 0 V, the amplifier off, the reason reported. The
 * controller stays stopped until the board is reset: power it up again with
 * the arm centred and the pendulum hanging still (the encoders count from
 * power-up; qube_ctrl_init() alone would not re-centre them). */
static inline void qube_stop(unsigned fault)
{
    platform_write_motor_voltage((qube_real_t)0);
    platform_disable_amplifier();
    platform_report_stop(fault);
}

/* One sample: read, step, write. Returns 1 once the controller has
 * latched a fault (qube_stop has then been called), else 0. */
static inline int qube_sample(qube_ctrl_t *controller)
{
    long arm;
    long pendulum;
    qube_real_t theta;
    qube_real_t alpha;
    qube_real_t volts;

    /* ---- ENCODER READ: a failed read goes in as NaN, a bad sample: 0 V
     * on it, and in the whole controller QUBE_SENSOR_SAMPLES of them in a
     * row latch QUBE_FAULT_SENSOR ---- */
    theta = platform_read_arm_counts(&arm) ? (qube_real_t)arm * QUBE_RAD_PER_COUNT
                                            : (qube_real_t)NAN;
    alpha = platform_read_pendulum_counts(&pendulum)
                ? (qube_real_t)pendulum * QUBE_RAD_PER_COUNT : (qube_real_t)NAN;

    volts = qube_ctrl_step(controller, theta, alpha, QUBE_ARM_REFERENCE);

    /* ---- MOTOR WRITE ---- */
    platform_write_motor_voltage(volts);
    /* QUBE_CTRL_FAULT: the whole controller latched a fault (arm limit,
     * stall or sensor loss); it outputs 0 V until qube_ctrl_init(). Stop
     * here rather than re-initialise: the cause needs a person. The other
     * statuses need nothing (the balance-only controller also gives 0 V
     * with QUBE_CTRL_OUT_OF_WINDOW, outside its window). */
    if (qube_ctrl_status(controller) & QUBE_CTRL_FAULT) {
        qube_stop(qube_ctrl_fault(controller));
        return 1;
    }
    return 0;
}

#endif /* QUBE_PLATFORM_H */
