"""The whole hardware controller: swing-up, catch, balance and the latched faults.

:class:`Supervisor` is the state machine :class:`~qubegen.controller.reference.ReferenceController`
runs when its spec has a :class:`~qubegen.controller.spec.SupervisorSpec`;
``templates/qube_controller.c.j2`` does the same arithmetic in the same
order, so the double C build equals it to the bit. Its balance law, filters
and bad-input rule are those of :mod:`qubegen.controller.reference`.

Modes. ``NONE`` after init/reset (no sample yet), ``SWINGING`` (the swing-up
law, :mod:`qubegen.controller.swingup` through :mod:`qubegen.controller.modes`, drives the motor, status
``FLAG_SWINGING``), ``BALANCING`` (the LQR, status ``FLAG_BALANCING``) and
``FAULT`` (latched, 0 V, status exactly ``FLAG_FAULT``, until reset). One
step per sample:

1. **Latched.** A latched fault returns 0 V; nothing else runs.
2. **Bad input** (as the balance-only controller: beyond ``ANGLE_LIMIT`` or
   not finite): 0 V, status exactly ``FLAG_BAD_INPUT``, the filters
   untouched; the count of consecutive bad samples grows and at
   ``round(sensor_timeout / Ts)`` latches ``FAULT_SENSOR``.
3. **Arm limit.** A good sample with ``|theta| > arm_limit`` latches
   ``FAULT_ARM_LIMIT`` (``theta`` as measured, from the encoder's zero: the
   cable's centre).
4. **Mode.** From ``SWINGING``, ``|wrap(alpha - pi)| <= catch_window`` (the
   law's 17 degrees) is ``BALANCING``; from ``NONE``, ``|wrap(alpha - pi)| <=
   window`` (the paper's 20 degrees); otherwise ``SWINGING``. The catch lies
   inside the balance window because the LQR at the window's edge already
   asks for ``K_alpha 20 deg = 15 V``: a pendulum arriving fast, caught
   there, can be thrown over the top with the arm beyond its limit (the
   benchmark's 1,000 runs, seeds 0, 1, 2: 0, 7, 4 arm-limit faults with a
   20 degree catch, none with 17; the default set from hanging, 50 noise
   seeds: 44 and 50 caught and balanced).
   A catch is refused (the sample stays ``SWINGING``) when the LQR's first
   command, step 5's ``u`` with the arm error 0, exceeds ``catch_overdrive
   V_max`` (``QUBE_CATCH_V``, 20 V): such a pendulum arrives so fast that
   the LQR saturates until the arm runs out (a fall or the arm limit),
   while the swing-up law, finding more than ``E_up``, takes the excess
   away and brings it round again. Measured in the C batch (1,000 runs
   per seed, ``benchmarks/bench_swingup.py``; success without the gate ->
   with it): Quanser's damping +-10 % (``--damping quanser``), seeds 0-5,
   98.3-99.3 % -> 99.9-100.0 % (each failure had been caught at 0.40-0.75 s
   and thrown); the issue's damping range, seeds 0-5, 97.1-98.1 % ->
   97.0-98.1 % (the same to +-0.1 %); the QUBE-Servo 3 set +-10 %, seeds
   0-2, 72.3-73.4 % with 266-277 arm-limit faults -> 92.7-93.2 % with 9-12.
   Its price: the nominal QUBE-Servo 3, whose first arrival asks 36 V and
   is held, is refused and caught later (median catch 0.72 s -> 3.56 s, 50
   of 50 balanced either way; with the margin's cut below, 3.0 s, and with
   the pump slowed too, 2.4 s). 15 V refuses too much (the QUBE-Servo 2's
   range 94.8-96.6 %), 25 V too little for the QUBE-Servo 3 (88.8-90.8 %).
   A pendulum that arrives too fast keeps doing so when its law's energy
   margin is too large for it (the QUBE-Servo 3's 63 never-caught failures
   of seed 0 were refused 13 to 18 times each), so each refused arrival
   (the first refused sample of a run of them) also multiplies the margin
   by ``margin_cut`` (0.7, ``QUBE_MARGIN_CUT``), never below
   ``margin_floor`` (0.05, at most 8 cuts), and a catch restores it, so
   knock-downs cannot pile cuts up until the law is too weak for the
   pendulum (kept for good, four cuts left the default set uncaught). The
   QUBE-Servo 3 set +-10 % then succeeds in 98.6-99.4 % (1-6 faults), the
   QUBE-Servo 2's range in 97.2-98.1 % and Quanser's damping in 100.0 %
   (seeds 0-5). A cut of 0.5 costs Quanser's damping up to 0.5 % and brings
   faults, 0.85 costs the QUBE-Servo 3 1-1.5 %; a floor of 0.1 costs it
   0.7 %.
   The same scale slows the pump, ``W (W_keep + (1 - W_keep) scale)``
   (``W_keep`` = 0.3): of those failures most were never caught, refused 9
   to 13 times, arriving with the arm running with the pendulum at 8-9
   rad/s (the LQR's ``K[2]`` and ``K[3]`` then add up), which a smaller
   margin alone does not change. The QUBE-Servo 3 set +-10 % then succeeds
   in 99.6-100.0 % (seeds 0-3, 0-3 faults, median catch 2.0 s -> 1.6 s),
   every other distribution the same to +-0.2 %; ``W_keep`` 0.2 to 0.4
   alike, 0 costs the QUBE-Servo 3 2 %, 0.75 keeps the old figures.
   From ``BALANCING``, only ``|wrap(alpha - pi)| > fall_window``
   goes back to ``SWINGING`` (hysteresis). A catch from ``SWINGING`` sets the
   arm offset to ``theta - theta_ref``, so the arm reference starts where
   the arm is (the arm error is exactly 0 on the first balance sample) and
   moves to ``theta_ref`` at ``catch_rate``; a start inside the window (from
   ``NONE``) keeps the offset 0, which makes the whole controller from an
   upright start the balance-only controller to the bit. Leaving balance
   sets the offset to 0.
5. **Filters and balance command**, as the balance-only controller, with the
   arm error ``(theta - theta_ref) - offset`` (then the catch gate of 4).
   The velocity filters run in every mode, so the first balance sample
   after a catch uses settled estimates: no kick. A sample even a restart
   cannot make finite is bad
   input (2) and changes no mode.
6. **Output.** ``BALANCING``: ``u`` clipped to ``+-V_max`` (``FLAG_SATURATED``),
   then the offset moves ``catch_rate Ts`` towards 0, and the law's
   swing-up count ``n`` is 0. ``SWINGING``: the law's voltage after ``n``
   swing-up samples (its own soft arm limit ``theta_soft`` steers the arm
   back; ``n`` then grows by one, saturating), limited to
   ``+-min(swingup_v_max, V_max)`` (``FLAG_SATURATED`` when at the cap; a
   non-finite value, impossible with sane constants, is 0 V).
7. **Stall.** ``|u| >= stall_voltage`` with ``|theta_dot| <= stall_speed``
   (the estimate) counts a sample up, any other good sample counts it down
   to 0 (so the brief dips of ``|u|`` of a swing-up against a blocked arm
   do not hide the stall, while the moments of a working arm's reversals
   never add up); a bad sample resets it (0 V is no stall). At
   ``round(stall_time / Ts)`` ``FAULT_STALL`` latches and that sample's
   output is 0 V: a stall from the first sample latches after exactly
   ``stall_time``.

After a step the status is exactly one of ``FLAG_BAD_INPUT``, ``FLAG_FAULT``,
``FLAG_SWINGING`` (``| FLAG_SATURATED``), ``FLAG_BALANCING`` (``|
FLAG_SATURATED``); ``FLAG_OUT_OF_WINDOW`` is never set (outside the window
the whole controller swings up). Only one fault latches (the first).

Defaults (:class:`~qubegen.controller.spec.SupervisorSpec`) and why:

* ``catch_window`` the law's ``catch_enter`` (17 degrees, see step 4).
* ``fall_window`` 30 degrees: 10 degrees of hysteresis, so that the noise
  at the catch edge and the overshoot of the first balance samples after a
  fast arrival do not bounce the mode; the default LQR recovers from just
  under 30 degrees at rest, the arm swinging out to 1.9 rad, inside the
  arm limit (``tests/test_swingup_closed_loop.py``).
* ``arm_limit`` 2.0 rad (115 degrees), the law's proposal
  (:data:`qubegen.controller.swingup.ARM_LIMIT`): the QUBE-Servo 2's arm is
  stopped by the pendulum module's cable at about +-2.3 rad, and 2.0 rad
  keeps 0.3 rad for the latch to stop an arm at 10 rad/s; it is above the
  paper's pi/2 reference steps with their overshoot. The law's soft limit
  (``theta_soft``, 1.5 rad, where its braking curve stops the arm) lies
  inside it, which the spec checks.
* ``catch_rate`` 0.5 rad/s: the arm returns from a catch at 1 rad in 2 s,
  slowly against the LQR's bandwidth.
* ``stall_voltage`` 5 V, ``stall_time`` 3 s: the QUBE-Servo 3 amplifier
  flags a stall above 5 V and disables itself after about 3 s; this latch
  protects the motor before that. ``stall_speed`` 0.5 rad/s is a thirtieth
  of the arm's free speed at 5 V (about 15 rad/s) and above what noise and
  one encoder count make of a still arm (0.15 to 0.25 rad/s).
* ``sensor_timeout`` 0.1 s: five times the filters' gap ``QUBE_MAX_GAP`` (a
  glitch of a few samples rides through as bad input); a longer outage
  latches, since an encoder that stopped may have lost counts and the arm
  angle the arm limit watches is then no longer trusted: re-zero and init.
"""
from qubegen.controller.modes import next_swing_count, swingup_voltage
from qubegen.controller.reference import PI, _in_bound, wrap_angle
from qubegen.controller.spec import (FAULT_ARM_LIMIT, FAULT_SENSOR, FAULT_STALL,
                                     FLAG_BALANCING, FLAG_FAULT, FLAG_SATURATED,
                                     FLAG_SWINGING, catch_voltage, sample_count,
                                     swingup_cap)

#: Modes (the C ``mode`` field): no sample since init, swinging up, balancing.
MODE_NONE, MODE_SWINGING, MODE_BALANCING = 0, 1, 2


class Supervisor:
    """The mode, the faults and the swing-up of the whole controller (see the module docstring).

    Parameters
    ----------
    spec : ControllerSpec
        With ``spec.supervisor`` set.

    Attributes
    ----------
    mode : int
        ``MODE_NONE``, ``MODE_SWINGING`` or ``MODE_BALANCING``.
    fault : int
        The latched ``FAULT_*`` bit, 0 if none.
    """

    def __init__(self, spec):
        sup = spec.supervisor
        self.spec = spec
        self._sup = sup
        self._stall_samples = sample_count(sup.stall_time, spec.Ts)
        self._sensor_samples = sample_count(sup.sensor_timeout, spec.Ts)
        self._catch_step = sup.catch_rate * spec.Ts
        self._catch_v = catch_voltage(spec)
        self._cap = swingup_cap(spec)
        self.reset()

    def reset(self):
        """Init: no mode, no fault, the counts and the arm offset 0."""
        self.mode = MODE_NONE
        self.fault = 0
        self._stall = 0
        self._bad = 0
        self._offset = 0.0
        self._n = 0.0  # the law's swing-up sample count
        self._margin_scale = 1.0  # the law's energy margin, cut by refused catches
        self._refusing = False  # the last good sample was a refused catch

    def step(self, ctrl, theta, alpha, theta_ref):
        """One sample of ``ctrl`` (the ReferenceController whose filters this uses); volts."""
        if self.fault:
            ctrl._status = FLAG_FAULT
            return 0.0
        if not (_in_bound(theta) and _in_bound(alpha) and _in_bound(theta_ref)):
            return self._bad_sample(ctrl)
        if abs(theta) > self._sup.arm_limit:
            return self._latch(ctrl, FAULT_ARM_LIMIT)
        e_alpha = wrap_angle(alpha - PI)
        d_theta = theta - theta_ref
        mode, offset = self._next_mode(abs(e_alpha), d_theta)
        u = ctrl._accept(theta, alpha, d_theta - offset, e_alpha)
        if u is None:
            return self._bad_sample(ctrl)
        mode, offset = self._gate_catch(mode, offset, u)
        self._bad = 0
        self.mode = mode
        self._offset = offset
        if mode == MODE_BALANCING:
            self._n = 0.0  # entering swing-up starts the law's count at 0
            u = self._balance(ctrl, ctrl._integral_action(u, d_theta - offset, theta_ref + offset))
        else:
            ctrl._reset_integral()  # integral action (K_i) starts from 0 on entering balance
            u = self._swing(ctrl, theta, alpha)
        sup = self._sup
        if abs(u) >= sup.stall_voltage and abs(ctrl._theta_dot) <= sup.stall_speed:
            self._stall += 1
        elif self._stall > 0:
            self._stall -= 1
        if self._stall >= self._stall_samples:
            return self._latch(ctrl, FAULT_STALL)
        return u

    def _next_mode(self, abs_e_alpha, d_theta):
        """The mode of this sample and its arm offset (step 4)."""
        if self.mode == MODE_BALANCING:
            if abs_e_alpha > self._sup.fall_window:
                return MODE_SWINGING, 0.0
            return MODE_BALANCING, self._offset
        if self.mode == MODE_SWINGING:
            if abs_e_alpha <= self._sup.catch_window:
                return MODE_BALANCING, d_theta  # caught: the arm error starts at 0
        elif abs_e_alpha <= self.spec.window:
            return MODE_BALANCING, self._offset  # an upright start: the balance-only controller
        return MODE_SWINGING, 0.0

    def _gate_catch(self, mode, offset, u):
        """The catch gate of step 4 on this sample's (mode, offset), the margin's cut with it."""
        catch_now = self.mode == MODE_SWINGING and mode == MODE_BALANCING
        refused = catch_now and abs(u) > self._catch_v
        if refused:
            mode, offset = MODE_SWINGING, 0.0  # too fast to catch: swing-up takes the excess
            if not self._refusing and self._margin_scale * self._sup.margin_cut >= \
                    self._sup.margin_floor:
                self._margin_scale *= self._sup.margin_cut  # once per arrival, to the floor
        elif catch_now:
            self._margin_scale = 1.0  # caught: the next swing-up starts afresh
        self._refusing = refused
        return mode, offset

    def _balance(self, ctrl, u):
        """Saturation of the balance command, then the arm offset's ramp to 0."""
        v_max = self.spec.V_max
        ctrl._status = FLAG_BALANCING
        if u > v_max:
            ctrl._status |= FLAG_SATURATED
            u = v_max
        elif u < -v_max:
            ctrl._status |= FLAG_SATURATED
            u = -v_max
        step = self._catch_step
        if self._offset > step:
            self._offset -= step
        elif self._offset < -step:
            self._offset += step
        else:
            self._offset = 0.0
        return u

    def _swing(self, ctrl, theta, alpha):
        """The swing-up law (with its soft arm limit), the swing-up cap, the law's count."""
        law = self._sup.swingup
        u = swingup_voltage(law, theta, alpha, ctrl._theta_dot, ctrl._alpha_dot, self._n,
                            self._margin_scale)
        self._n = next_swing_count(law, self._n)
        ctrl._status = FLAG_SWINGING
        v_max = self._cap
        if u >= v_max:
            ctrl._status |= FLAG_SATURATED
            return v_max
        if u <= -v_max:
            ctrl._status |= FLAG_SATURATED
            return -v_max
        if u != u:  # NaN: not with sane constants, but the output stays finite
            return 0.0
        return u

    def _bad_sample(self, ctrl):
        """Bad input: 0 V and FLAG_BAD_INPUT, or the sensor fault after the timeout."""
        ctrl._reject()
        self._stall = 0
        if self._bad < self._sensor_samples:
            self._bad += 1
        if self._bad >= self._sensor_samples:
            return self._latch(ctrl, FAULT_SENSOR)
        return 0.0

    def _latch(self, ctrl, bit):
        """Latch the fault ``bit``: 0 V and exactly FLAG_FAULT until reset."""
        self.fault = bit
        ctrl._status = FLAG_FAULT
        return 0.0
