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

from qubegen.controller.spec import FLAG_BALANCING, FLAG_FAULT
from qubegen.sim.closed_loop import closed_loop, plant_for
from qubegen.sim.sil_whole import BALANCED_DEG
from qubegen.sim.simulate import HANGING, SimOptions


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
    success : bool
    """

    catch_time: float
    final_deviation_deg: float
    fault_time: float
    max_voltage: float
    max_abs_theta: float
    success: bool

    def to_dict(self):
        """JSON-ready: ``nan`` becomes ``None``."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def _first_time(result, flag):
    hits = np.nonzero(result.flags & flag)[0]
    return float(result.t[hits[0]]) if hits.size else math.nan


def catch_metrics(result, arm_limit):
    """:class:`CatchMetrics` of a :class:`qubegen.sim.simulate.SimResult` from hanging.

    Parameters
    ----------
    result : qubegen.sim.simulate.SimResult
    arm_limit : float
        The supervisor's arm limit, rad.
    """
    n = result.samples_run
    final = abs(math.remainder(float(result.x[n, 1]) - math.pi, 2.0 * math.pi))
    catch, fault = _first_time(result, FLAG_BALANCING), _first_time(result, FLAG_FAULT)
    max_theta = float(np.max(np.abs(result.x[:n + 1, 0])))
    final_deg = math.degrees(final) if math.isfinite(final) else math.inf
    success = (math.isfinite(catch) and final_deg <= BALANCED_DEG and math.isnan(fault)
               and max_theta <= arm_limit)
    return CatchMetrics(catch_time=catch, final_deviation_deg=final_deg, fault_time=fault,
                        max_voltage=float(np.max(np.abs(result.u[:n]))) if n else 0.0,
                        max_abs_theta=max_theta, success=bool(success))


def nominal_swingup(params, variant, spec, seed=0):
    """:class:`CatchMetrics` of the nominal pendulum swung up by ``spec``'s whole controller.

    The run of ``qubegen simulate --start hanging`` with its defaults: 10 s
    from hanging at rest, noise and quantization on (noise ``seed``), the
    Python reference controller on the ``variant`` plant of ``params``. A
    check for a generated controller, not a robustness claim: a real unit's
    parameters differ (``qubegen montecarlo --start hanging`` draws them).
    """
    options = SimOptions(x0=HANGING, step_size=0.0, seed=seed)
    result = closed_loop(plant_for(params, variant), spec, options)
    return catch_metrics(result, spec.supervisor.arm_limit)
