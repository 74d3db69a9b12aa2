"""The closed loop of a spec: the plant to simulate and the reference controller run on it."""
import math
import numbers

import casadi as ca

from qubegen.errors import SimulationError
from qubegen.model.nonlinear import dynamics_function, linear_plant_function
from qubegen.controller.reference import ReferenceController
from qubegen.sim.simulate import simulate


def plant_for(params, variant, linear_model=None, arm_torque=0.0):
    """The plant ``f(x, u)`` to simulate: nonlinear, or ``linear_model`` if given.

    Parameters
    ----------
    params : qubegen.model.params.Parameters
    variant : str
    linear_model : qubegen.model.linear.LinearModel, optional
    arm_torque : float
        A constant disturbance torque on the arm in N m (positive towards
        positive theta; default 0, the plant as derived). The motor's torque
        on the arm is ``kt (V_m - km theta_dot) / Rm`` in every model, so the
        torque is exactly a voltage ``arm_torque Rm / kt`` added to the
        input: ``f(x, u + arm_torque Rm / kt)``. (The Coulomb friction of the
        arm is the parameter ``Cr``.)

    Raises
    ------
    SimulationError
        If ``arm_torque`` is not a finite number.
    """
    plant = (dynamics_function(params, variant) if linear_model is None
             else linear_plant_function(linear_model))
    if isinstance(arm_torque, bool) or not isinstance(arm_torque, numbers.Real) \
            or not math.isfinite(arm_torque):
        raise SimulationError(f"arm_torque: expected a finite torque in N m, got {arm_torque!r}")
    if arm_torque == 0.0:
        return plant  # the plant as derived, to the bit
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    offset = float(arm_torque) * params.Rm / params.kt
    return ca.Function(f"{plant.name()}_arm_torque", [x, u], [plant(x, u + offset)],
                       ["x", "u"], ["xdot"])


def closed_loop(plant, spec, options, controller=None):
    """Simulate ``plant`` with the reference controller of ``spec`` (or ``controller``)."""
    return simulate(plant, controller or ReferenceController(spec), options)
