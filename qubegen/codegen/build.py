"""Build the generated C controller with cffi (API mode, out of line) and wrap it.

:func:`build_controller` renders ``qube_controller.{h,c}`` for a spec into a
build folder (default ``build/`` in the repository; not committed), compiles
them together with a small cffi wrapper into an extension module and imports
it. :class:`CController` has the same ``reset()``, ``step()``, ``status`` and
``fault`` as :class:`qubegen.controller.reference.ReferenceController`, plus :meth:`~CController.step_many`,
which runs a whole input sequence in one C loop.

The module name carries a hash of everything compiled (which includes the
spec's SHA-256) and the real type, so builds of different specs, or of double
and float, coexist in one process. :func:`cached_cffi_module` (also used by
:mod:`qubegen.sim.sil_build`) leaves a stamp file beside a finished build, so a
later process imports it without rewriting the sources or compiling.
"""
import contextlib
import hashlib
import importlib.util
import io
import os
import shlex
import shutil
import sys
import sysconfig
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: builds are not locked against each other
    fcntl = None

import cffi
import numpy as np

from qubegen.codegen.render import render_texts
from qubegen.errors import CodegenError
from qubegen.fileio import write_text

#: Default build folder: ``build/`` next to the ``qubegen`` package.
DEFAULT_BUILD_DIR = Path(__file__).resolve().parents[2] / "build"
#: Flags for every file of the extension, generated controller included.
#: ``-ffp-contract=off`` forbids fused multiply-add, which would round
#: differently from the Python reference.
EXTRA_COMPILE_ARGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                      "-ffp-contract=off")

_CDEF = """
typedef {real} qube_real_t;
typedef struct {{ ...; }} qube_ctrl_t;
#define QUBE_CTRL_BALANCING ...
#define QUBE_CTRL_OUT_OF_WINDOW ...
#define QUBE_CTRL_BAD_INPUT ...
#define QUBE_CTRL_SATURATED ...
void qube_ctrl_init(qube_ctrl_t *c);
qube_real_t qube_ctrl_step(qube_ctrl_t *c, qube_real_t theta, qube_real_t alpha,
                           qube_real_t theta_ref);
unsigned qube_ctrl_status(const qube_ctrl_t *c);
unsigned qube_ctrl_fault(const qube_ctrl_t *c);
void qubegen_step_many(qube_ctrl_t *c, const qube_real_t *theta,
                       const qube_real_t *alpha, const qube_real_t *theta_ref,
                       size_t n, qube_real_t *u, unsigned *flags);
"""

# Test/batch helper compiled into the extension only, not into the
# generated controller: steps a whole sequence without crossing into Python.
_WRAPPER_SOURCE = """
#include <stddef.h>
#include "qube_controller.h"

static void qubegen_step_many(qube_ctrl_t *c, const qube_real_t *theta,
                              const qube_real_t *alpha, const qube_real_t *theta_ref,
                              size_t n, qube_real_t *u, unsigned *flags)
{
    size_t k;

    for (k = 0; k < n; ++k) {
        u[k] = qube_ctrl_step(c, theta[k], alpha[k], theta_ref[k]);
        flags[k] = qube_ctrl_status(c);
    }
}
"""

_NUMPY_TYPES = {"double": np.float64, "float": np.float32}


def build_controller(spec, real="double", build_dir=None):
    """Render, compile and import the C controller for ``spec``.

    Parameters
    ----------
    spec : ControllerSpec
    real : {"double", "float"}
        The C type ``qube_real_t``.
    build_dir : str or os.PathLike, optional
        Folder for the rendered sources, objects and the extension
        (default :data:`DEFAULT_BUILD_DIR`); each build gets a subfolder
        named after its module, and a finished build there is imported
        without compiling (:func:`cached_cffi_module`).

    Returns
    -------
    module
        The imported cffi extension, with attributes ``ffi`` and ``lib``.

    Raises
    ------
    CodegenError
        If generation fails, no C compiler is found, or compilation fails
        (the message carries the compiler's output).
    """
    files = dict(render_texts(spec, real))  # validates spec and real
    return cached_cffi_module(f"_qube_ctrl_{real}", files, _CDEF.format(real=real),
                              _WRAPPER_SOURCE, ["qube_controller.c"], build_dir)


def cached_cffi_module(prefix, files, cdef, csource, sources, build_dir=None, check=None,
                       key=(), libraries=("m",), build=True):
    """Import the extension built from ``files``, compiling only if no finished build exists.

    The module is named ``{prefix}_{hash}``, the hash (SHA-256, first 20 hex
    digits) covering every file's name and text, ``cdef``, ``csource``,
    :data:`EXTRA_COMPILE_ARGS` and ``key``. Its folder
    ``build_dir/{module name}`` holds the sources, the objects, the
    extension and, once the build has finished, a stamp file
    ``{module name}.done``: where stamp and extension exist, the extension
    is imported as it is (no source is rewritten, so setuptools never sees
    a newer source and no compiler is needed).

    Parameters
    ----------
    prefix : str
        Start of the module name (a Python identifier).
    files : dict of str to str
        File name -> text, written (atomically) into the build folder.
    cdef, csource : str
        As for :func:`compile_cffi_module`.
    sources : list of str
        Names in ``files`` compiled into the module.
    build_dir : str or os.PathLike, optional
        Default :data:`DEFAULT_BUILD_DIR`.
    check : callable, optional
        Called with the build folder after the files are written and before
        compiling (for example a stricter compile of each unit); raises to stop.
    key : tuple of str
        Further text the build depends on (for example ``check``'s flags).
    libraries : tuple of str
        Libraries to link (``-l``), default the math library.
    build : bool
        False: only import a finished build, return None where there is none.

    Returns
    -------
    module or None
        The imported extension (``.ffi``, ``.lib``), registered in ``sys.modules``.

    Raises
    ------
    CodegenError
        As :func:`compile_cffi_module`, or whatever ``check`` raises.
    """
    parts = [f"{name}\0{text}" for name, text in sorted(files.items())]
    parts += [cdef, csource, " ".join(EXTRA_COMPILE_ARGS), " ".join(libraries), *key]
    digest = hashlib.sha256("\0".join(parts).encode("utf-8")).hexdigest()
    module_name = f"{prefix}_{digest[:20]}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    root = Path(DEFAULT_BUILD_DIR if build_dir is None else build_dir).resolve()
    work = root / module_name
    library = work / (module_name + sysconfig.get_config_var("EXT_SUFFIX"))
    stamp = work / f"{module_name}.done"
    if stamp.is_file() and library.is_file():
        return _import_extension(module_name, library)
    if not build:
        return None
    try:
        root.mkdir(parents=True, exist_ok=True)
        with _build_lock(root / f"{module_name}.lock"):
            # another process may have finished the build while this one waited
            if stamp.is_file() and library.is_file():
                return _import_extension(module_name, library)
            work.mkdir(exist_ok=True)
            for name, text in files.items():
                write_text(work / name, text)
            if check is not None:
                check(work)
            module = compile_cffi_module(module_name, cdef, csource,
                                         [work / name for name in sources], [work], work,
                                         libraries)
            write_text(stamp, digest + "\n")
            return module
    except OSError as exc:
        raise CodegenError(f"build folder {root}: cannot build {module_name} there ({exc}); "
                           f"pass another build_dir") from None


def compile_cffi_module(module_name, cdef, csource, sources, include_dirs, build_dir,
                        libraries=("m",)):
    """Compile an out-of-line API-mode cffi extension and import it.

    Parameters
    ----------
    module_name : str
        Name of the extension module (a Python identifier).
    cdef : str
        The declarations cffi exposes (``ffi.cdef``).
    csource : str
        C code of the wrapper itself (``ffi.set_source``).
    sources : list of path
        Further C files compiled into the module.
    include_dirs : list of path
    build_dir : path
        Where cffi writes the wrapper source, objects and the extension.
    libraries : tuple of str
        Libraries to link (``-l``).

    Returns
    -------
    module
        The imported extension (``.ffi`` and ``.lib``), registered in
        ``sys.modules`` under ``module_name``.

    Raises
    ------
    CodegenError
        If no C compiler is found or compilation fails; the message carries
        the compiler's output.
    """
    compiler = _compiler_program()
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    # absolute paths: cffi changes the working directory to build_dir while compiling
    ffi.set_source(module_name, csource,
                   sources=[str(Path(path).resolve()) for path in sources],
                   include_dirs=[str(Path(path).resolve()) for path in include_dirs],
                   extra_compile_args=list(EXTRA_COMPILE_ARGS),
                   libraries=list(libraries))
    build_dir = Path(build_dir).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    log_path = build_dir / f"{module_name}.log"
    commands = io.StringIO()  # setuptools' own messages (the command lines)
    try:
        with _output_redirected_to(log_path), contextlib.redirect_stdout(commands), \
                contextlib.redirect_stderr(commands):
            library = ffi.compile(tmpdir=str(build_dir), verbose=True)
    except cffi.VerificationError as exc:
        raise CodegenError(
            f"C build of {module_name} with {compiler!r} failed: {exc}\n"
            f"{commands.getvalue()}{log_path.read_text(errors='replace')}") from exc
    return _import_extension(module_name, library)


def _import_extension(module_name, library):
    """Import the extension file ``library`` as ``module_name`` (into ``sys.modules``)."""
    module_spec = importlib.util.spec_from_file_location(module_name, library)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    sys.modules[module_name] = module
    return module


class CController:
    """The generated C controller, driven from Python like the reference controller.

    Parameters
    ----------
    spec : ControllerSpec
    real : {"double", "float"}
        ``qube_real_t`` of the build. In the float build the inputs are
        rounded to float by the C conversion (IEEE: out of range -> +-Inf).
    build_dir : str or os.PathLike, optional
        As for :func:`build_controller`.

    Attributes
    ----------
    spec : ControllerSpec
    real : str
    """

    def __init__(self, spec, real="double", build_dir=None):
        module = build_controller(spec, real, build_dir)
        self.spec = spec
        self.real = real
        self._ffi = module.ffi
        self._lib = module.lib
        self._state = self._ffi.new("qube_ctrl_t *")
        self.reset()

    def reset(self):
        """``qube_ctrl_init``: the next accepted sample starts the filters at rest."""
        self._lib.qube_ctrl_init(self._state)

    @property
    def status(self):
        """int: ``qube_ctrl_status``, bit flags of the last step (``FLAG_*``)."""
        return int(self._lib.qube_ctrl_status(self._state))

    @property
    def fault(self):
        """int: ``qube_ctrl_fault``, the latched ``FAULT_*`` bit (always 0 balance-only)."""
        return int(self._lib.qube_ctrl_fault(self._state))

    def step(self, theta, alpha, theta_ref):
        """``qube_ctrl_step``: one sample (rad, rad, rad) -> motor voltage (V)."""
        return self._lib.qube_ctrl_step(self._state, theta, alpha, theta_ref)

    def step_many(self, theta, alpha, theta_ref):
        """Step a whole sequence in one C loop, continuing from the current state.

        Parameters
        ----------
        theta, alpha, theta_ref : array_like, shape (N,)
            Measured angles and reference in rad, one entry per sample;
            converted to ``qube_real_t`` (float: out of range -> +-Inf).

        Returns
        -------
        u : numpy.ndarray, shape (N,)
            Motor voltage in V (float64 or float32, as ``qube_real_t``).
        flags : numpy.ndarray of uintc, shape (N,)
            Status after each step.

        Raises
        ------
        CodegenError
            If the inputs are not three 1-D arrays of one length.
        """
        dtype = _NUMPY_TYPES[self.real]
        with np.errstate(over="ignore"):  # float build: huge -> Inf, by design
            arrays = [np.ascontiguousarray(values, dtype=dtype)
                      for values in (theta, alpha, theta_ref)]
        shapes = {array.shape for array in arrays}
        if len(shapes) != 1 or arrays[0].ndim != 1:
            raise CodegenError(
                "theta, alpha, theta_ref: expected three 1-D arrays of one length, "
                f"got shapes {[array.shape for array in arrays]}")
        n = arrays[0].shape[0]
        u = np.empty(n, dtype=dtype)
        flags = np.empty(n, dtype=np.uintc)
        ffi = self._ffi
        self._lib.qubegen_step_many(
            self._state,
            *(ffi.from_buffer("qube_real_t[]", array) for array in arrays),
            n, ffi.from_buffer("qube_real_t[]", u),
            ffi.from_buffer("unsigned[]", flags))
        return u, flags


@contextlib.contextmanager
def _build_lock(path):
    """Hold an exclusive lock on ``path`` (POSIX ``flock``), so that processes
    building the same module take turns instead of writing its files at once."""
    with open(path, "a") as handle:
        if fcntl is not None:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            if fcntl is not None:
                fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _compiler_program():
    """The C compiler setuptools will run (``$CC`` or Python's build ``CC``), checked to exist."""
    return _compiler_command()[0]


def _compiler_command():
    """``$CC`` or Python's build ``CC`` as words (``ccache gcc`` is two), checked to exist."""
    source = "CC" if os.environ.get("CC") else "sysconfig CC"
    command = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    words = shlex.split(command)
    program = words[0] if words else ""
    if not program or shutil.which(program) is None:
        raise CodegenError(
            f"C compiler not found ({source} is {command!r}); install gcc or set CC")
    return words


@contextlib.contextmanager
def _output_redirected_to(path):
    """Send file descriptors 1 and 2 (the compiler's output) to ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(path, "wb") as log:
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            try:
                yield
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
    finally:
        for fd in saved:
            os.close(fd)
