/*
 * qube_loop.c: running the generated controller in a 1 kHz loop.
 *
 * Build against a generated controller (double or float; the whole one or
 * --balance-only, which have the same functions and bits), for example:
 *   qubegen codegen --out generated
 *   cc -std=c99 -Wall -Wextra -O2 -Igenerated examples/qube_loop.c \
 *      generated/qube_controller.c -lm
 *
 * The functions marked PLATFORM are stubs: replace them with your board's
 * timer, encoder, motor-driver and amplifier code. Everything else is
 * ready. Before the first run, check the directions with the motor
 * unpowered (qube_controller.h, "Signs"). examples/firmware/ has the same
 * loop for a Cortex-M4F and an ATmega328P.
 */
#include <math.h>

#include "qube_controller.h"

/* The QUBE-Servo 2 encoders: 2048 counts per revolution (paper, Section 4). */
#define ENCODER_COUNTS_PER_REV 2048.0
/* The arm's reference, rad: 0 holds the arm where it was at power-up. */
#define ARM_REFERENCE 0.0

/* PLATFORM: block until the next sample tick, every QUBE_TS seconds (1 ms);
 * return 0 if this tick was missed (the last step overran). */
static int wait_for_sample_tick(void)
{
    return 1;
}

/* PLATFORM, ENCODER READ: arm encoder counts since power-up (not wrapped)
 * into *counts; return 0 if the read failed. Power up with the arm at the
 * centre of its travel. */
static int read_arm_counts(long *counts)
{
    *counts = 0L;
    return 1;
}

/* PLATFORM, ENCODER READ: pendulum encoder counts since power-up, which
 * must be with the pendulum hanging still (alpha = 0 hanging); not
 * wrapped; return 0 if the read failed. */
static int read_pendulum_counts(long *counts)
{
    *counts = 0L;
    return 1;
}

/* PLATFORM, MOTOR WRITE: apply the voltage (V) to the motor driver. */
static void write_motor_voltage(qube_real_t volts)
{
    (void)volts;
}

/* PLATFORM: switch the amplifier off, and tell the user why (an LED, a
 * serial line): the QUBE_FAULT_* bits of a latched fault, 0 for a missed
 * deadline. */
static void stop_motor(unsigned fault)
{
    (void)fault;
}

static qube_real_t counts_to_rad(long counts)
{
    return (qube_real_t)((double)counts * (6.283185307179586 / ENCODER_COUNTS_PER_REV));
}

int main(void)
{
    qube_ctrl_t controller;
    unsigned fault = 0u;

    qube_ctrl_init(&controller);
    for (;;) {
        long arm;
        long pendulum;
        qube_real_t theta;
        qube_real_t alpha;
        qube_real_t volts;
        unsigned status;

        if (!wait_for_sample_tick()) {
            break; /* the filters and counts assume exactly QUBE_TS per step */
        }

        /* ---- ENCODER READ: a failed read goes in as NaN, a bad sample ---- */
        theta = read_arm_counts(&arm) ? counts_to_rad(arm) : (qube_real_t)NAN;
        alpha = read_pendulum_counts(&pendulum) ? counts_to_rad(pendulum) : (qube_real_t)NAN;

        volts = qube_ctrl_step(&controller, theta, alpha, (qube_real_t)ARM_REFERENCE);
        status = qube_ctrl_status(&controller);

        /* ---- MOTOR WRITE ---- */
        write_motor_voltage(volts);

        if (status & QUBE_CTRL_FAULT) {
            /* The whole controller latched a fault (arm limit, stall or
             * sensor loss): 0 V on every step until qube_ctrl_init(). Stop
             * rather than re-initialise: the cause needs a person, and the
             * encoders count from power-up, so restart the board with the
             * arm centred and the pendulum hanging still. */
            fault = qube_ctrl_fault(&controller);
            break;
        }
        /* QUBE_CTRL_BAD_INPUT: 0 V on this sample; the whole controller
         * latches QUBE_FAULT_SENSOR after QUBE_SENSOR_SAMPLES in a row.
         * QUBE_CTRL_OUT_OF_WINDOW (balance-only controller): 0 V, the
         * pendulum is outside QUBE_WINDOW. Neither needs anything here. */
    }
    write_motor_voltage((qube_real_t)0);
    stop_motor(fault);
    return 1;
}
