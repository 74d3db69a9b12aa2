"""qubegen: a rotary inverted pendulum from the Lagrangian to a verified C99 controller.

The map, lowest layer first. A module may import its own subpackage, any
subpackage listed before its own, and the base modules
``qubegen.errors`` (the exception hierarchy), ``qubegen.fileio`` (safe
output writes) and ``qubegen.png`` (figures as deterministic PNG); ``pipeline.py`` (``qubegen all``) and ``cli.py`` sit on top,
``cli.py`` over the ``commands*.py`` handlers and ``cli_values.py`` (each
flag's value range, checked by argparse where it is typed).
``tests/test_layout.py`` reads this list and enforces it.

``qubegen.data``        shipped data: parameter sets (TOML) and the paper's printed numbers; imports nothing
``qubegen.model``       parameters, the generated equations, linear and CasADi models, python-control export
``qubegen.analysis``    controllability, observability, G(s), Smith-McMillan form, zeros
``qubegen.design``      the gain: Ackermann, LQR, discrete LQR and LQI (integral action) through CasADi, their checks and dK/dQ
``qubegen.controller``  ControllerSpec (what the C is) and the Python reference controller
``qubegen.codegen``     number formatting, Jinja2 rendering of the C, cffi builds and their cache
``qubegen.sim``         the 1 kHz sampled-data loop, the compiled plant, the whole loop in C (SIL), metrics
``qubegen.robust``      margins of the sampled-data loop, K's sensitivity, Monte Carlo on every core or Dask
``qubegen.tune``        Q and R tuned against time-domain requirements of the sampled-data loop
``qubegen.identify``    experiments, logs and the grey-box fit of a user's own pendulum
``qubegen.pil``         the generated C on emulated microcontrollers (QEMU, simavr): bit-exactness, cost
``qubegen.paper``       the paper's printed numbers recomputed, Section 5.1 reproduced, the tables
``qubegen.report``      report.md, the summary table and the figures of ``qubegen all``

The public API is what this module re-exports (:data:`__all__`); every
name is imported on first use, so ``import qubegen`` stays cheap.

Sign convention everywhere: ``u = -K (x - x_r)``, upright state
``x = [theta, alpha - pi, theta_dot, alpha_dot]`` (rad, rad/s), ``u = V_m`` (V).
"""
import importlib

__version__ = "0.1.0"

#: Public name -> the module that defines it (or the module and its own name there).
_EXPORTS = {
    # model
    "Parameters": "qubegen.model.params",
    "load_parameters": "qubegen.model.params",
    "shipped_sets": "qubegen.model.params",
    "LinearModel": "qubegen.model.linear",
    "linear_model": "qubegen.model.linear",
    "dynamics_function": "qubegen.model.nonlinear",
    "NonlinearModel": "qubegen.model.interop",
    "to_control": "qubegen.model.interop",
    # analysis
    "analysis_report": "qubegen.analysis.structure",
    # design
    "Design": "qubegen.design.gain",
    # ``qubegen.design`` is the subpackage, so the design call is ``design_gain``
    "design_gain": ("qubegen.design.gain", "design"),
    "PAPER_Q_DIAGONAL": "qubegen.design.gain",
    "PAPER_R": "qubegen.design.gain",
    "PAPER_POLES": "qubegen.design.gain",
    # controller
    "ControllerSpec": "qubegen.controller.spec",
    "spec_from_design": "qubegen.controller.from_design",
    "ReferenceController": "qubegen.controller.reference",
    "FLAG_BALANCING": "qubegen.controller.spec",
    "FLAG_OUT_OF_WINDOW": "qubegen.controller.spec",
    "FLAG_BAD_INPUT": "qubegen.controller.spec",
    "FLAG_SATURATED": "qubegen.controller.spec",
    "FLAG_SWINGING": "qubegen.controller.spec",
    "FLAG_FAULT": "qubegen.controller.spec",
    "FAULT_ARM_LIMIT": "qubegen.controller.spec",
    "FAULT_STALL": "qubegen.controller.spec",
    "FAULT_SENSOR": "qubegen.controller.spec",
    "balance_only": "qubegen.controller.from_design",
    "catch_metrics": "qubegen.sim.catch",
    # codegen
    "render_controller": "qubegen.codegen.render",
    "build_controller": "qubegen.codegen.build",
    "CController": "qubegen.codegen.build",
    # sim
    "SimOptions": "qubegen.sim.simulate",
    "SimResult": "qubegen.sim.simulate",
    "simulate": "qubegen.sim.simulate",
    "plant_for": "qubegen.sim.closed_loop",
    "closed_loop": "qubegen.sim.closed_loop",
    "step_metrics": "qubegen.sim.metrics",
    "check_requirements": "qubegen.sim.metrics",
    "simulate_batch": "qubegen.sim.sil",
    "perturbed_parameter_sets": "qubegen.sim.batch",
    # robustness
    "robustness_report": "qubegen.robust.robustness",
    "monte_carlo": "qubegen.robust.montecarlo",
    "tune": "qubegen.tune.tuning",
    "load_requirements": "qubegen.tune.requirements",
    # identification
    "experiment": "qubegen.identify.experiments",
    "identify": "qubegen.identify.run",
    # paper and the whole pipeline
    "paper_report": "qubegen.paper.reproduction",
    "run_all": "qubegen.pipeline",
    # errors
    "QubegenError": "qubegen.errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    """Import a public name on first use (PEP 562)."""
    where = _EXPORTS.get(name)
    if where is None:
        raise AttributeError(f"module 'qubegen' has no attribute {name!r}")
    module, attribute = where if isinstance(where, tuple) else (where, name)
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__():
    """The public names, for ``dir(qubegen)`` and tab completion."""
    return __all__
