"""What a run from hanging did: when it was caught, how it ended, whether it faulted.

The step metrics of :mod:`qubegen.sim.metrics` describe a balanced pendulum
following a reference; a run from hanging is judged as the batch of
:func:`qubegen.sim.sil_whole.swingup_statistics` judges each of its rows: it
**succeeds** when the controller caught the pendulum (a sample with
``FLAG_BALANCING``), the run ends within :data:`BALANCED_DEG` of upright, no
fault latched (no sample with ``FLAG_FAULT``) and the arm stayed within the
supervisor's arm limit.
"""
from dataclasses import asdict, dataclass
import math

import numpy as np

from qubegen.controller.reference import ReferenceController
from qubegen.controller.request import with_swingup_cap
from qubegen.controller.spec import FAULT_NAMES, FLAG_BALANCING, FLAG_FAULT, swingup_cap
from qubegen.controller.swingup import SWINGUP_V_MAX
from qubegen.sim.closed_loop import closed_loop, plant_for
from qubegen.sim.sil_whole import BALANCED_DEG
from qubegen.sim.simulate import HANGING, SimOptions

#: Swing-up caps (V) tried, in order, when a spec's cap does not swing the nominal pendulum up:
#: the default (for a spec capped lower), then higher ones up to the QUBE's 15 V.
ADVICE_CAPS = (10.0, 11.0, 12.0, 13.0, 14.0, 15.0)


@dataclass(frozen=True)
class CatchMetrics:
    """The outcome of one run from hanging (see the module docstring).

    Attributes
    ----------
    catch_time : float
        Seconds to the first balancing sample (``nan``: never caught).
    final_deviation_deg : float
        ``|wrap(alpha - pi)|`` at the end of the run, degrees.
    fault_time : float
        Seconds to the first sample with a latched fault (``nan``: none).
    max_voltage : float
        Largest ``|V_m|``, V.
    max_abs_theta : float
        Largest ``|theta|``, rad.
    faults : tuple of str
        The latched fault's names (:data:`qubegen.controller.spec.FAULT_NAMES`),
        empty if none latched or none was given.
    arm_limit : float
        The supervisor's arm limit the run was judged by, rad.
    diverged_at : float or None
        When the simulated state left double precision's range, s (None: it did not).
    """

    catch_time: float
    final_deviation_deg: float
    fault_time: float
    max_voltage: float
    max_abs_theta: float
    faults: tuple
    arm_limit: float
    diverged_at: float = None

    def failures(self):
        """Why the run did not succeed, one phrase per criterion missed (empty on success)."""
        if self.diverged_at is not None:  # the angles after it mean nothing
            return [f"the simulation diverged at t = {self.diverged_at:.4g} s (check the "
                    "parameters' units)"]
        why = []
        if self.catch_time != self.catch_time:  # nan
            why.append("never caught")
        if not self.final_deviation_deg <= BALANCED_DEG:
            why.append(f"ended {self.final_deviation_deg:.3g} deg from upright "
                       f"(more than {BALANCED_DEG:g})")
        if self.fault_time == self.fault_time:
            kind = " and ".join(self.faults) + " " if self.faults else ""
            why.append(f"{kind}fault latched at {self.fault_time:.4g} s")
        if not self.max_abs_theta <= self.arm_limit:
            why.append(f"arm reached {self.max_abs_theta:.3g} rad (limit {self.arm_limit:g})")
        return why

    @property
    def success(self):
        """bool: caught, within :data:`BALANCED_DEG` at the end, no fault, arm within its limit
        (no :meth:`failures`)."""
        return not self.failures()

    def to_dict(self):
        """JSON-ready, with ``success``: ``nan`` becomes ``None``."""
        data = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}
        return {**data, "success": self.success}


def _first_time(result, flag):
    hits = np.nonzero(result.flags & flag)[0]
    return float(result.t[hits[0]]) if hits.size else math.nan


def catch_metrics(result, arm_limit, fault_bits=0):
    """:class:`CatchMetrics` of a :class:`qubegen.sim.simulate.SimResult` from hanging.

    Parameters
    ----------
    result : qubegen.sim.simulate.SimResult
    arm_limit : float
        The supervisor's arm limit, rad.
    fault_bits : int
        The controller's latched ``FAULT_*`` bits at the end (named in ``faults``).
    """
    n = result.samples_run
    final = abs(math.remainder(float(result.x[n, 1]) - math.pi, 2.0 * math.pi))
    catch, fault = _first_time(result, FLAG_BALANCING), _first_time(result, FLAG_FAULT)
    max_theta = float(np.max(np.abs(result.x[:n + 1, 0])))
    final_deg = math.degrees(final) if math.isfinite(final) else math.inf
    return CatchMetrics(catch_time=catch, final_deviation_deg=final_deg, fault_time=fault,
                        max_voltage=float(np.max(np.abs(result.u[:n]))) if n else 0.0,
                        max_abs_theta=max_theta,
                        faults=tuple(name for name, bit in FAULT_NAMES if fault_bits & bit),
                        arm_limit=float(arm_limit), diverged_at=result.diverged_at)


def run_from_hanging(plant, spec, seed=0):
    """``(SimResult, CatchMetrics)`` of ``spec``'s whole controller on ``plant`` from hanging.

    The run of ``qubegen simulate --start hanging`` with its defaults: 10 s
    from hanging at rest, noise and quantization on (noise ``seed``), the
    Python reference controller; the latched fault is named in the metrics.
    """
    controller = ReferenceController(spec)
    result = closed_loop(plant, spec, SimOptions(x0=HANGING, step_size=0.0, seed=seed),
                         controller)
    return result, catch_metrics(result, spec.supervisor.arm_limit, controller.fault)


def nominal_swingup(params, variant, spec, seed=0):
    """:class:`CatchMetrics` of the nominal pendulum swung up by ``spec``'s whole controller.

    :func:`run_from_hanging` on the ``variant`` plant of ``params``. A check
    for a generated controller, not a robustness claim: a real unit's
    parameters differ (``qubegen montecarlo --start hanging`` draws them).
    """
    return run_from_hanging(plant_for(params, variant), spec, seed)[1]


def cap_advice(params, variant, spec, caps=ADVICE_CAPS):
    """The lowest cap of ``caps`` above ``spec``'s that swings the nominal pendulum up.

    Each cap is simulated (:func:`nominal_swingup` on ``spec`` with its law
    derived for that cap) before it is named. Returns ``(cap, CatchMetrics,
    tried)``, or ``(None, None, tried)`` if none succeeds; ``tried`` are the
    caps simulated (those above ``spec``'s, up to ``spec.V_max``).
    """
    current = swingup_cap(spec)
    tried = []
    for cap in caps:
        if current < cap <= spec.V_max:
            tried.append(cap)
            catch = nominal_swingup(params, variant, with_swingup_cap(spec, params, cap))
            if catch.success:
                return cap, catch, tuple(tried)
    return None, None, tuple(tried)


def cap_advice_text(advice, spec):
    """One sentence on :func:`cap_advice`'s answer, for the report and the command line."""
    cap, catch, tried = advice
    if cap is None:
        if not tried:
            return "no higher swing-up cap to try (this one is the QUBE's V_max)"
        return (f"none of the swing-up caps {', '.join(f'{c:g}' for c in tried)} V brings the "
                "nominal pendulum up (simulated)")
    text = (f"--swingup-v-max {cap:g} brings the nominal pendulum up (simulated: caught at "
            f"{catch.catch_time:.3g} s, peak |theta| {catch.max_abs_theta:.3g} rad)")
    if cap <= SWINGUP_V_MAX:
        return text
    return (text + "; a cap above the default 10 V costs arm travel after a fault, so check it "
            f"with qubegen montecarlo --start hanging --swingup-v-max {cap:g} before flashing")
