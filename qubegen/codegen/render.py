"""Render the C controller from the Jinja2 templates in ``templates/``.

A spec with a supervisor renders the whole controller (swing-up, catch,
balance, faults); without one the balance-only controller, whose header
also defines the whole controller's status and fault bits (never set) and
whose ``qube_ctrl_fault`` returns 0, so that one firmware builds against
either.

One template per output file (``qube_controller.h.j2`` -> ``qube_controller.h``,
``qube_controller.c.j2`` -> ``qube_controller.c``) and one context builder per
template (:func:`header_context`, :func:`source_context`). The contexts hold
only numbers already formatted by :func:`qubegen.codegen.cformat.c_literal`, fixed
identifiers and checked comment text, so the templates never compute or
format anything. The output carries no timestamps or paths, so regenerating
gives identical bytes.
"""
import dataclasses
import re
from pathlib import Path

import jinja2

from qubegen.codegen.cformat import REAL_TYPES, c_literal
from qubegen.controller.modes import LAW_FIELD_DOCS, LAW_NAME
from qubegen.controller.reference import (ANGLE_LIMIT, PI, TWO_PI, filter_coefficients,
                                          filter_max_gap, integral_limit)
from qubegen.errors import CodegenError
from qubegen.fileio import write_text
from qubegen.controller.spec import (FAULT_ARM_LIMIT, FAULT_SENSOR, FAULT_STALL, FLAG_BAD_INPUT,
                                     FLAG_BALANCING, FLAG_FAULT, FLAG_OUT_OF_WINDOW,
                                     FLAG_SATURATED, FLAG_SWINGING, ControllerSpec,
                                     catch_voltage, sample_count, spec_sha256, swingup_cap)

#: Folder of the Jinja2 templates (the repository's ``templates/``).
TEMPLATE_DIR = Path(__file__).resolve().parents[2] / "templates"
#: Output file name -> template name, in the order they are written.
OUTPUTS = (("qube_controller.h", "qube_controller.h.j2"),
           ("qube_controller.c", "qube_controller.c.j2"))

# Text placed inside a C block comment: printable ASCII that cannot end the
# comment or open a nested one (gcc -Wcomment).
_COMMENT_TEXT = re.compile(r"[ -~]*")
_FILTER_FORMULAS = {
    "tustin": "A = (2 - omega_f Ts)/(2 + omega_f Ts), B = 2 omega_f/(2 + omega_f Ts).",
    "backward_euler": "A = 1/(1 + omega_f Ts), B = omega_f/(1 + omega_f Ts).",
}
_MATH_FUNCTIONS = {"double": ("fabs", "fmod", "cos", "sin", "copysign"),
                   "float": ("fabsf", "fmodf", "cosf", "sinf", "copysignf")}
#: Numbers of the supervisor, as SupervisorSpec names them (the macros' values).
_SUPERVISOR_NUMBERS = ("swingup_v_max", "catch_overdrive", "margin_cut", "margin_floor",
                       "fall_window", "arm_limit", "catch_rate", "stall_voltage",
                       "stall_speed", "stall_time", "sensor_timeout")


def template_environment():
    """The strict Jinja2 environment for C templates.

    Returns
    -------
    jinja2.Environment
        Loading from :data:`TEMPLATE_DIR`, with ``StrictUndefined`` (a
        missing context key is an error), ``trim_blocks``, ``lstrip_blocks``,
        ``keep_trailing_newline`` and no HTML autoescaping.
    """
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
        autoescape=False)


def header_context(spec, real="double"):
    """Context of ``qube_controller.h.j2``.

    Parameters
    ----------
    spec : ControllerSpec
    real : {"double", "float"}
        The C type ``qube_real_t``.

    Returns
    -------
    dict
        ``real`` (the C type), ``sha256`` (of the spec, :func:`spec_sha256`),
        ``provenance`` (checked (key, value) comment text), ``discretization``,
        ``design`` (the spec's numbers as double literals, for the comment:
        ``K`` list, ``Ts``, ``omega_f``, ``V_max``, ``window``), ``macros``
        (the same numbers as literals of type ``real``), ``angle_limit``
        (:data:`~qubegen.controller.reference.ANGLE_LIMIT` as a literal of
        type ``real``), ``max_gap`` (the int of
        :func:`~qubegen.controller.reference.filter_max_gap`) and ``flags``
        (``BALANCING``, ``OUT_OF_WINDOW``, ``BAD_INPUT``, ``SATURATED``,
        ``SWINGING``, ``FAULT`` bit values), ``faults`` (``ARM_LIMIT``,
        ``STALL``, ``SENSOR``), ``supervisor``: None for a balance-only
        spec, else :func:`supervisor_context`; and ``integral``: None
        without ``spec.K_i``, else ``design`` and ``macros`` (``K_i``,
        ``feed``, ``z_max`` as double literals and as literals of type
        ``real``).

    Raises
    ------
    CodegenError
        If ``spec`` is not a ControllerSpec, ``real`` is unknown, a number
        does not fit ``real``, or provenance text is unfit for a C comment.
    """
    _check_inputs(spec, real)
    return {
        "real": real,
        "sha256": spec_sha256(spec),
        "provenance": _provenance_lines(spec.provenance),
        "discretization": spec.discretization,
        "design": _spec_numbers(spec, "double"),
        "macros": _spec_numbers(spec, real),
        "angle_limit": c_literal(ANGLE_LIMIT, real, "angle limit"),
        "max_gap": filter_max_gap(spec),
        "flags": {"BALANCING": FLAG_BALANCING, "OUT_OF_WINDOW": FLAG_OUT_OF_WINDOW,
                  "BAD_INPUT": FLAG_BAD_INPUT, "SATURATED": FLAG_SATURATED,
                  "SWINGING": FLAG_SWINGING, "FAULT": FLAG_FAULT},
        "faults": {"ARM_LIMIT": FAULT_ARM_LIMIT, "STALL": FAULT_STALL, "SENSOR": FAULT_SENSOR},
        "supervisor": None if spec.supervisor is None else supervisor_context(spec, real),
        "integral": _integral_context(spec, real),
    }


def _integral_context(spec, real):
    """The ``integral`` entry of :func:`header_context` (None without ``K_i``)."""
    if spec.K_i is None:
        return None
    numbers = {"K_i": spec.K_i, "feed": spec.integral_feed, "z_max": integral_limit(spec)}
    return {"design": {name: c_literal(v, "double", name) for name, v in numbers.items()},
            "macros": {name: c_literal(v, real, name) for name, v in numbers.items()}}


def supervisor_context(spec, real="double"):
    """The ``supervisor`` entry of :func:`header_context` for a whole-controller spec.

    Returns
    -------
    dict
        ``law_name``; ``design`` and ``macros`` (the supervisor's numbers as
        double literals and as literals of type ``real``, plus ``catch_step``
        = ``catch_rate Ts``, ``catch_window`` and ``catch_voltage``);
        ``stall_samples`` and ``sensor_samples`` (ints); ``law``: ``(NAME, literal of type real, comment)`` for every
        constant of the swing-up law, in its field order.
    """
    sup = spec.supervisor
    numbers = {name: getattr(sup, name) for name in _SUPERVISOR_NUMBERS}
    numbers["swingup_v_max"] = swingup_cap(spec)  # never above V_max
    numbers["soft_arm_limit"] = sup.swingup.theta_soft  # the law's own
    numbers["catch_step"] = sup.catch_rate * spec.Ts  # the product the reference uses
    numbers["catch_window"] = sup.catch_window  # a catch from swing-up, inside QUBE_WINDOW
    numbers["catch_voltage"] = catch_voltage(spec)  # the product the reference uses
    law = [(item.name.upper(), c_literal(getattr(sup.swingup, item.name), real,
                                         f"swingup.{item.name}"),
            _comment_text(LAW_FIELD_DOCS[item.name]))
           for item in dataclasses.fields(sup.swingup)]
    return {
        "law_name": _comment_text(LAW_NAME),
        "design": {name: c_literal(v, "double", name) for name, v in numbers.items()},
        "macros": {name: c_literal(v, real, name) for name, v in numbers.items()},
        "stall_samples": sample_count(sup.stall_time, spec.Ts),
        "sensor_samples": sample_count(sup.sensor_timeout, spec.Ts),
        "law": law,
    }


def source_context(spec, real="double"):
    """Context of ``qube_controller.c.j2``.

    Parameters
    ----------
    spec : ControllerSpec
    real : {"double", "float"}

    Returns
    -------
    dict
        ``real``, ``sha256``, ``discretization``, ``filter_formula`` (comment
        text), literals of type ``real``: ``filter_a``, ``filter_b`` (from
        :func:`qubegen.controller.reference.filter_coefficients`), ``pi``, ``two_pi``,
        ``zero``, ``one``, ``half``, ``two``; the ``<math.h>`` function names
        ``fabs``, ``fmod``, ``cos``, ``sin``, ``copysign`` for ``real`` (their
        ``f`` versions for float) with the list ``math_functions`` of those
        the source calls (the last three only in the whole controller);
        ``supervisor`` (bool) and ``integral`` (bool: ``spec.K_i`` is set).

    Raises
    ------
    CodegenError
        As :func:`header_context`.
    """
    _check_inputs(spec, real)
    a, b = filter_coefficients(spec)
    fabs, fmod, cos, sin, copysign = _MATH_FUNCTIONS[real]
    whole = spec.supervisor is not None
    return {
        "real": real,
        "sha256": spec_sha256(spec),
        "discretization": spec.discretization,
        "filter_formula": _FILTER_FORMULAS[spec.discretization],
        "filter_a": c_literal(a, real, "filter coefficient a"),
        "filter_b": c_literal(b, real, "filter coefficient b"),
        "pi": c_literal(PI, real, "pi"),
        "two_pi": c_literal(TWO_PI, real, "2 pi"),
        "zero": c_literal(0.0, real, "zero"),
        "one": c_literal(1.0, real, "one"),
        "half": c_literal(0.5, real, "one half"),
        "fabs": fabs,
        "fmod": fmod,
        "cos": cos,
        "sin": sin,
        "copysign": copysign,
        "two": c_literal(2.0, real, "two"),
        "math_functions": [fabs, fmod, cos, sin, copysign] if whole else [fabs, fmod],
        "supervisor": whole,
        "integral": spec.K_i is not None,
    }


def render_controller(spec, out_dir, real="double"):
    """Write ``qube_controller.h`` and ``qube_controller.c`` for ``spec`` into ``out_dir``.

    Each file is written to a temporary file in ``out_dir`` and moved into
    place with ``os.replace``, so a reader never sees half a file.

    Parameters
    ----------
    spec : ControllerSpec
    out_dir : str or os.PathLike
        Created if missing.
    real : {"double", "float"}
        The C type of ``qube_real_t``.

    Returns
    -------
    tuple of pathlib.Path
        The written header and source, in that order.

    Raises
    ------
    CodegenError
        As :func:`header_context`, or if ``out_dir`` cannot be written.
    """
    texts = render_texts(spec, real)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CodegenError(f"out_dir: expected a writable folder, got {str(out)!r} ({exc})") from exc
    return tuple(write_text(out / filename, text, encoding="ascii") for filename, text in texts)


def render_texts(spec, real="double"):
    """Render the controller files in memory.

    Parameters
    ----------
    spec : ControllerSpec
    real : {"double", "float"}

    Returns
    -------
    tuple of (str, str)
        ``(file name, text)`` for the header and the source, in that order.

    Raises
    ------
    CodegenError
        As :func:`header_context`.
    """
    contexts = {"qube_controller.h": header_context(spec, real),
                "qube_controller.c": source_context(spec, real)}
    env = template_environment()
    return tuple((filename, env.get_template(template).render(**contexts[filename]))
                 for filename, template in OUTPUTS)


def _check_inputs(spec, real):
    if not isinstance(spec, ControllerSpec):
        raise CodegenError(f"spec: expected a ControllerSpec, got {type(spec).__name__}")
    if real not in REAL_TYPES:
        raise CodegenError(f"real: expected one of {REAL_TYPES}, got {real!r}")


def _spec_numbers(spec, real):
    return {
        "K": [c_literal(k, real, f"K[{i}]") for i, k in enumerate(spec.K)],
        "Ts": c_literal(spec.Ts, real, "Ts"),
        "omega_f": c_literal(spec.omega_f, real, "omega_f"),
        "V_max": c_literal(spec.V_max, real, "V_max"),
        "window": c_literal(spec.window, real, "window"),
    }


def _comment_text(text):
    """``text`` if it fits a C block comment (printable ASCII, no ``/*`` or ``*/``)."""
    if not _COMMENT_TEXT.fullmatch(text) or "*/" in text or "/*" in text:
        raise CodegenError(f"comment text: expected printable ASCII without '/*' or '*/', "
                           f"got {text!r}")
    return text


def _provenance_lines(provenance):
    for i, pair in enumerate(provenance):
        for part, text in zip(("key", "value"), pair):
            if (not _COMMENT_TEXT.fullmatch(text) or "*/" in text or "/*" in text):
                raise CodegenError(
                    f"provenance[{i}] {part}: expected printable ASCII without "
                    f"'/*' or '*/' (it goes into a C comment), got {text!r}")
    return list(provenance)
