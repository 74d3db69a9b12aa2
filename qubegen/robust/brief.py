"""The robustness section of ``qubegen all``: margins, K's sensitivity, figures, a short Monte Carlo.

What the report shows of the requested design: the margins of the
sampled-data loop (:func:`qubegen.robust.margins.loop_margins`), the
sensitivity of K (:func:`qubegen.robust.k_sensitivity.k_sensitivity`), the
Nyquist/loop-gain and disk-margin figures
(:func:`qubegen.robust.figures.plot_robustness`), and a Monte Carlo of
:data:`RUNS` perturbed pendulums at +-:data:`SPREAD` (10 s each, noise and
quantization, in the C batch on every core,
:func:`qubegen.robust.montecarlo.monte_carlo`) with its histograms.

Computing it takes some 3 s, most of it matplotlib; a warm run takes some
30 ms, because the whole section is cached on disk (``build/robust/``)
under a SHA-256 of everything it depends on: the parameter values, the
variant, the controller spec, the Monte Carlo's settings, the source of
every module of ``qubegen`` and of ``templates/``, and the versions of
NumPy, SciPy, CasADi and matplotlib. Any change of any of them computes it
again; an entry is written atomically, one that cannot be read is computed
again, and the cache keeps the :data:`CACHE_ENTRIES` newest.
"""
from dataclasses import dataclass
import hashlib
from importlib import metadata
from pathlib import Path
import pickle
import tempfile

from qubegen.codegen.build import DEFAULT_BUILD_DIR
from qubegen.codegen.render import TEMPLATE_DIR
from qubegen.errors import QubegenError
from qubegen.fileio import atomic_writer
from qubegen.png import DPI
from qubegen.robust.k_sensitivity import k_sensitivity
from qubegen.robust.loop import loop_for
from qubegen.robust.margins import loop_margins

#: Perturbed pendulums of the report's Monte Carlo, and their spread.
RUNS = 200
SPREAD = 0.1
#: The figures of the section, as written into the output folder.
FIGURES = ("loop_gain.png", "disk_margin.png", "montecarlo.png")
#: The package's own folder (its source is part of the cache key).
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: Entries the cache keeps (the newest; about 0.4 MB each).
CACHE_ENTRIES = 64
#: Packages whose versions are part of the cache key.
VERSIONED = ("numpy", "scipy", "casadi", "matplotlib")


@dataclass(frozen=True)
class RobustnessBrief:
    """What the report shows of a design's robustness.

    Attributes
    ----------
    margins : qubegen.robust.margins.Margins
    k_sensitivity : qubegen.robust.k_sensitivity.KSensitivity
    monte_carlo : qubegen.robust.montecarlo.MonteCarloResult or None
        None where it could not run (``note`` says why).
    figures : dict
        File name (of :data:`FIGURES`) -> PNG bytes; empty without matplotlib.
    note : str
        What is missing and why ("" when nothing is).
    cached : bool
        Read from the cache (True) or computed (False).
    """

    margins: object
    k_sensitivity: object
    monte_carlo: object = None
    figures: dict = None
    note: str = ""
    cached: bool = False


def _version(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


def cache_key(params, variant, spec, seed):
    """The SHA-256 (hex) of everything the section depends on (module docstring)."""
    h = hashlib.sha256()
    for part in (repr(params.values()), variant, repr(spec), repr((RUNS, SPREAD, seed, DPI)),
                 repr([(name, _version(name)) for name in VERSIONED])):
        h.update(part.encode("utf-8") + b"\0")
    for folder, pattern in ((PACKAGE_DIR, "*.py"), (TEMPLATE_DIR, "*")):
        for path in sorted(p for p in folder.rglob(pattern) if p.is_file()):
            h.update(f"{folder.name}/{path.relative_to(folder)}".encode("utf-8") + b"\0"
                     + path.read_bytes())
    return h.hexdigest()


def _compute(params, variant, spec, seed, workers):
    """The brief, computed: margins, sensitivity, the Monte Carlo, the figures as bytes."""
    loop = loop_for(params, variant, spec)
    margins = loop_margins(loop)
    sensitivity = k_sensitivity(loop)
    from qubegen.robust.montecarlo import monte_carlo
    try:
        result = monte_carlo(params, variant, spec, RUNS, SPREAD, seed, workers=workers)
    except QubegenError as exc:  # no C compiler, for example: the margins stand alone
        return RobustnessBrief(margins, sensitivity, None, {}, f"Monte Carlo not run: {exc}")
    title = f"{params.name}, variant {variant}"
    try:
        from qubegen.robust.figures import plot_monte_carlo, plot_robustness
        with tempfile.TemporaryDirectory() as tmp:
            paths = plot_robustness(loop, margins, tmp, title=title) + (
                plot_monte_carlo(result, Path(tmp) / FIGURES[2], title=title),)
            figures = {Path(p).name: Path(p).read_bytes() for p in paths}
    except QubegenError as exc:  # matplotlib missing: the figures are optional
        return RobustnessBrief(margins, sensitivity, result, {}, f"figures not drawn: {exc}")
    return RobustnessBrief(margins, sensitivity, result, figures)


def robustness_brief(params, variant, spec, seed=0, workers=None, cache_dir=None):
    """The :class:`RobustnessBrief` of ``spec``, from the cache or computed (and cached).

    Parameters
    ----------
    params : qubegen.model.params.Parameters
    variant : str
    spec : qubegen.controller.spec.ControllerSpec
    seed : int
        Seed of the Monte Carlo (its pendulums and noise).
    workers : int, optional
        Of the Monte Carlo (default: one per core).
    cache_dir : path-like, optional
        Default ``build/robust`` beside the package.

    Raises
    ------
    QubegenError
        If the sampled-data loop of ``spec`` is unstable (it has no margins).
    """
    path = Path(cache_dir or DEFAULT_BUILD_DIR / "robust") / \
        f"{cache_key(params, variant, spec, seed)[:32]}.pickle"
    try:
        with open(path, "rb") as handle:
            cached = pickle.load(handle)
        if isinstance(cached, RobustnessBrief):
            return RobustnessBrief(cached.margins, cached.k_sensitivity, cached.monte_carlo,
                                   cached.figures, cached.note, cached=True)
    except Exception:  # noqa: BLE001 -- absent, truncated or damaged: pickle raises
        pass  # any of a dozen types on bad bytes, and a cache entry is never worth a crash
    brief = _compute(params, variant, spec, seed, workers)
    if brief.monte_carlo is not None:  # not a brief that lacks a run for a passing reason
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_writer(path, binary=True) as handle:
                pickle.dump(brief, handle, protocol=pickle.HIGHEST_PROTOCOL)
            _prune(path.parent)
        except OSError:
            pass  # a read-only build folder: the section is computed every time
    return brief


def _prune(folder):
    """Remove all but the :data:`CACHE_ENTRIES` newest entries of the cache."""
    entries = sorted(folder.glob("*.pickle"), key=lambda p: p.stat().st_mtime, reverse=True)
    for stale in entries[CACHE_ENTRIES:]:
        stale.unlink(missing_ok=True)
