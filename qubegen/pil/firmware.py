"""Cross-compile the generated controller with the PIL harness, and build the simavr runner.

:func:`build_firmware` renders ``qube_controller.{h,c}`` for a spec
(:func:`qubegen.codegen.render.render_controller`) and the harness
(``templates/pil_harness.c.j2``; on the Cortex-M4F also the linker script
``templates/pil_mps2_an386.ld.j2``) into a build folder and links two
firmwares: the harness with the controller, and the *baseline*, the same
harness with a controller that computes nothing (``-DPIL_BASELINE``); their
size difference is what the controller costs in flash and RAM. The
controller's object is compiled with ``-fstack-usage`` for the static stack
bound. :func:`build_runner` builds ``templates/pil_simavr_runner.c.j2``
for the host against libsimavr.

A build lives in ``build_dir/pil_<target>_<real>_<hash>``, the hash over
every rendered text, every flag and the compiler's version; a finished
folder is reused, and a build happens in a temporary folder renamed into
place, so concurrent builds never see half a folder.
"""
from dataclasses import dataclass
import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import tempfile

from qubegen.codegen.build import DEFAULT_BUILD_DIR
from qubegen.codegen.render import render_texts, template_environment
from qubegen.fileio import write_text
from qubegen.pil.targets import (AVR_FREQUENCY_HZ, AVR_MCU, COMMON_CFLAGS, ICOUNT_SHIFT, PilError,
                                 check_build, host_compiler, pkg_config, require_tools,
                                 tool_version)

#: Nops in the harness's counter calibration (it also times twice as many;
#: 2 x 500 Thumb nops stay within reach of the function's literal pool).
CALIBRATION_NOPS = 500
#: RAM the Cortex-M4F linker script gives the firmware, KiB (the stack at its top).
ARM_RAM_KIB = 64
#: Emulated cycles after which the simavr runner gives up (10 minutes at 16 MHz).
RUNNER_MAX_CYCLES = 16_000_000 * 600

_ELF = "pil.elf"
_BASELINE_ELF = "pil_baseline.elf"


@dataclass(frozen=True)
class Firmware:
    """A built PIL firmware and what the cost analysis reads from it.

    Attributes
    ----------
    target : qubegen.pil.targets.Target
    real : str
        ``qube_real_t`` of the controller, ``"float"`` or ``"double"``.
    folder : pathlib.Path
        The build folder: sources, objects, ``.su`` files, map files.
    elf : pathlib.Path
        Harness and controller.
    baseline_elf : pathlib.Path
        Harness and the do-nothing controller.
    controller_object : pathlib.Path
        ``qube_controller.o``, compiled with the firmware's flags.
    stack_usage : pathlib.Path
        Its ``-fstack-usage`` file ``qube_controller.su``.
    cflags : tuple of str
        The compile flags of the controller.
    """

    target: object
    real: str
    folder: Path
    elf: Path
    baseline_elf: Path
    controller_object: Path
    stack_usage: Path
    cflags: tuple


def target_cflags(target):
    """All flags the controller is compiled with on ``target`` (common ones first)."""
    return COMMON_CFLAGS + tuple(target.cflags)


def harness_text(target, real):
    """The harness C for ``target`` and ``real``, rendered from ``templates/pil_harness.c.j2``."""
    target = check_build(target, real)
    env = template_environment()
    return env.get_template("pil_harness.c.j2").render(
        target=target.name, real=real, real_bytes=8 if real == "double" else 4,
        hex_digits=16 if real == "double" else 8, paint_bytes=target.paint_bytes,
        calibration_nops=CALIBRATION_NOPS, icount_shift=ICOUNT_SHIFT, line_bytes=64,
        fmod="fmod" if real == "double" else "fmodf",
        sin="sin" if real == "double" else "sinf", cos="cos" if real == "double" else "cosf")


def linker_script_text():
    """The Cortex-M4F linker script, rendered from ``templates/pil_mps2_an386.ld.j2``."""
    return template_environment().get_template("pil_mps2_an386.ld.j2").render(
        ram_kib=ARM_RAM_KIB)


def build_firmware(spec, target, real, build_dir=None):
    """Render and cross-compile the PIL firmware of ``spec`` for ``target``.

    Parameters
    ----------
    spec : qubegen.controller.spec.ControllerSpec
    target : str or Target
        ``"cortex-m4f"`` or ``"atmega328p"``.
    real : {"float", "double"}
        ``qube_real_t``; ``"double"`` only where the target has it.
    build_dir : str or os.PathLike, optional
        Default :data:`qubegen.codegen.build.DEFAULT_BUILD_DIR`.

    Returns
    -------
    Firmware

    Raises
    ------
    PilError
        If the target or build is unknown, its tools are missing (the
        message has the install command) or a compile or link fails (the
        message has the compiler's output).
    CodegenError
        If the controller cannot be generated for ``spec``.
    """
    target = require_tools(check_build(target, real))
    files = dict(render_texts(spec, real))
    files["pil_harness.c"] = harness_text(target, real)
    if target.name == "cortex-m4f":
        files["pil.ld"] = linker_script_text()
    cflags = target_cflags(target)
    key = _cache_key(target, real, cflags)
    folder = _cached_folder(build_dir, f"pil_{target.name.replace('-', '_')}_{real}", files,
                            key, lambda work: _compile_firmware(target, work))
    return Firmware(target=target, real=real, folder=folder, elf=folder / _ELF,
                    baseline_elf=folder / _BASELINE_ELF,
                    controller_object=folder / "qube_controller.o",
                    stack_usage=folder / "qube_controller.su", cflags=cflags)


def build_ops_firmware(spec, target, real, build_dir=None):
    """The operation probe: the harness with ``-DPIL_OPS`` and no controller.

    It answers ``O a b`` with the target's ``a + b``, ``a - b``, ``a * b``,
    ``fmod(a, b)``, ``sin(a)``, ``cos(a)`` (``fmodf``, ``sinf``, ``cosf`` in
    float) and comparisons, so that the arithmetic the controller uses can
    be held against IEEE 754 and the host's libm operation by operation
    (:func:`qubegen.pil.verify.probe_operations`). ``spec``
    only supplies the header (``qube_real_t``).

    Returns
    -------
    Firmware
        Its ``elf`` is the probe; there is no baseline or controller object.

    Raises
    ------
    PilError
        As :func:`build_firmware`.
    """
    target = require_tools(check_build(target, real))
    files = {"qube_controller.h": dict(render_texts(spec, real))["qube_controller.h"],
             "pil_harness.c": harness_text(target, real)}
    if target.name == "cortex-m4f":
        files["pil.ld"] = linker_script_text()
    cflags = target_cflags(target)
    key = _cache_key(target, real, cflags)

    def compile_probe(work):
        compile_object(target, "pil_harness.c", "pil_ops.o", ("-DPIL_OPS", "-DPIL_BASELINE"),
                       work)
        link_firmware(target, ["pil_ops.o"], _ELF,
                      "pil.ld" if target.name == "cortex-m4f" else None, work)

    folder = _cached_folder(build_dir, f"pil_ops_{target.name.replace('-', '_')}_{real}",
                            files, key, compile_probe)
    return Firmware(target=target, real=real, folder=folder, elf=folder / _ELF,
                    baseline_elf=None, controller_object=None, stack_usage=None, cflags=cflags)


def build_runner(build_dir=None):
    """Build the simavr runner (``templates/pil_simavr_runner.c.j2``) for the host.

    Returns
    -------
    pathlib.Path
        The runner program.

    Raises
    ------
    PilError
        If libsimavr's development files or a host compiler are missing,
        or the build fails.
    """
    require_tools("atmega328p")
    text = template_environment().get_template("pil_simavr_runner.c.j2").render(
        mcu=AVR_MCU, frequency_hz=AVR_FREQUENCY_HZ, max_cycles=RUNNER_MAX_CYCLES)
    cc = host_compiler()
    flags = pkg_config("--cflags", "simavr")
    libs = pkg_config("--libs", "simavr")

    def compile_runner(work):
        _run([cc, "-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror", *flags,
              "pil_simavr_runner.c", "-o", "pil_simavr_runner", *libs], work)

    folder = _cached_folder(build_dir, "pil_simavr_runner", {"pil_simavr_runner.c": text},
                            [tool_version(cc), " ".join(flags + libs)], compile_runner)
    return folder / "pil_simavr_runner"


def compile_object(target, source, output, flags=(), cwd=None):
    """Compile one C file for ``target`` with :func:`target_cflags` and ``flags``.

    Used by the firmware build and by the tests that build the examples.

    Raises
    ------
    PilError
        If the compiler fails (its output is in the message).
    """
    target = require_tools(target)
    _run([target.tool("gcc"), *target_cflags(target), *flags, "-c", str(source), "-o",
          str(output)], cwd)
    return Path(output)


def link_firmware(target, objects, output, linker_script=None, cwd=None):
    """Link ``objects`` into a firmware ELF for ``target`` (with a map file beside it).

    Raises
    ------
    PilError
        If the link fails.
    """
    target = require_tools(target)
    script = ["-T", str(linker_script)] if linker_script is not None else []
    _run([target.tool("gcc"), *target.cflags, *target.ldflags, *script,
          f"-Wl,-Map={Path(output).with_suffix('.map')}", *map(str, objects), *target.libs,
          "-o", str(output)], cwd)
    return Path(output)


def _compile_firmware(target, work):
    """Compile and link the firmware and its baseline in ``work``."""
    compile_object(target, "qube_controller.c", "qube_controller.o", ("-fstack-usage",), work)
    compile_object(target, "pil_harness.c", "pil_harness.o", (), work)
    compile_object(target, "pil_harness.c", "pil_baseline.o", ("-DPIL_BASELINE",), work)
    script = "pil.ld" if target.name == "cortex-m4f" else None
    link_firmware(target, ["pil_harness.o", "qube_controller.o"], _ELF, script, work)
    link_firmware(target, ["pil_baseline.o"], _BASELINE_ELF, script, work)


def _cache_key(target, real, cflags):
    """What a build depends on besides its files: target, build, compiler version, flags."""
    return [target.name, real, tool_version(target.tool("gcc")), " ".join(cflags),
            " ".join(target.ldflags), " ".join(target.libs)]


def _cached_folder(build_dir, prefix, files, key, build):
    """The folder ``build_dir/{prefix}_{hash}`` holding ``files`` after ``build(folder)``.

    A finished folder (its ``.done`` stamp exists) is returned as it is.
    Otherwise the files are written into a fresh temporary folder beside
    it, ``build`` runs there and the folder is renamed into place; if
    another process got there first, its folder is kept and ours removed.
    """
    parts = [f"{name}\0{text}" for name, text in sorted(files.items())] + list(key)
    digest = hashlib.sha256("\0".join(parts).encode("utf-8")).hexdigest()[:16]
    root = Path(DEFAULT_BUILD_DIR if build_dir is None else build_dir).resolve()
    folder = root / f"{prefix}_{digest}"
    if (folder / ".done").is_file():
        return folder
    try:
        root.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f".{prefix}_", dir=root))
    except OSError as exc:
        raise PilError(f"build folder {root}: cannot write there ({exc}); "
                       f"pass another build_dir") from None
    try:
        for name, text in files.items():
            write_text(work / name, text)
        build(work)
        write_text(work / ".done", digest + "\n")
        try:
            os.rename(work, folder)
        except OSError:
            if not (folder / ".done").is_file():
                raise
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return folder


def _run(command, cwd):
    """Run a build command; a failure is a :class:`PilError` with its output."""
    try:
        out = subprocess.run([str(c) for c in command], cwd=cwd, capture_output=True,
                             text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise PilError(f"{command[0]}: cannot run it ({exc})") from None
    if out.returncode != 0:
        raise PilError(f"{' '.join(map(str, command))} failed (exit {out.returncode}):\n"
                       f"{out.stdout}{out.stderr}")
    return out
