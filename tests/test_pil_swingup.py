"""The whole controller on the emulated Cortex-M4F, double build: its only difference is libm.

The double build on the Cortex-M4F differs from the host's on some
swing-up samples (by an ulp or so of the voltage, then through the plant
in closed loop), because newlib's ``sin`` and ``cos`` round some arguments
differently from glibc's. These tests show that this is the whole story:
the Python reference controller (which the host double build equals to the
bit) with ``math.sin`` and ``math.cos`` replaced by the target's own
(:class:`qubegen.pil.probe.TargetLibm`, the operation probe on the same
emulator) equals the target to the bit, open loop on the recorded swing-up
from hanging and in the 10-s closed loop from hanging with noise and
quantization. The corpus tests need no cross tools.
"""
import math
import types

import numpy as np
import pytest

from qubegen.controller import swingup
from qubegen.controller.reference import ReferenceController
from qubegen.controller.spec import FLAG_BAD_INPUT, FLAG_BALANCING, FLAG_FAULT, FLAG_SWINGING
from qubegen.pil.corpus import FAULT_AT_S, default_loop, swingup_sequences
from qubegen.pil.firmware import build_firmware
from qubegen.pil.probe import TargetLibm
from qubegen.pil.run import PilController, Session
from qubegen.pil.targets import skip_reason
from qubegen.sim.simulate import hanging, simulate


@pytest.fixture(scope="module")
def loop():
    return default_loop()


@pytest.fixture(scope="module")
def sequences(loop):
    return swingup_sequences(*loop)


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("pil_swingup")


def needs_arm():
    reason = skip_reason("cortex-m4f")
    if reason is not None:
        pytest.skip(reason)


def with_libm(monkeypatch, libm):
    """The swing-up law's ``math`` with the target's sin and cos (the rest unchanged)."""
    names = {name: getattr(math, name) for name in dir(math) if not name.startswith("_")}
    monkeypatch.setattr(swingup, "math", types.SimpleNamespace(
        **dict(names, sin=libm.sin, cos=libm.cos)))


# ---- the corpus, on the host ----------------------------------------------

def test_the_sequences_take_the_paths_they_are_named_after(loop, sequences):
    spec = loop[1]
    Ts, sup = spec.Ts, spec.supervisor
    swing = sequences["swing-up"][1].flags
    assert swing[0] & FLAG_SWINGING and swing[-1] & FLAG_BALANCING and not (swing & FLAG_FAULT).any()

    def latch(name):
        flags = sequences[name][1].flags
        return np.flatnonzero(flags & FLAG_FAULT)[0] * Ts

    # the blocked arm stalls: at least stall_time after the block (the count
    # goes down on the brief dips of |V| of a swing against the stop)
    assert FAULT_AT_S + sup.stall_time <= latch("stall") <= FAULT_AT_S + sup.stall_time + 0.5
    # encoder loss: the sensor timeout after the loss, to the sample
    loss = sequences["encoder-loss"][1].flags
    assert abs(latch("encoder-loss") - (FAULT_AT_S + sup.sensor_timeout)) <= Ts + 1e-12
    assert (loss[round(FAULT_AT_S / Ts):round(FAULT_AT_S / Ts) + 10] == FLAG_BAD_INPUT).all()
    # arm limit: the latch comes at the first measured |theta| beyond the limit
    limit = sequences["arm-limit"]
    beyond = np.flatnonzero(np.abs(limit[0][0][:, 0]) > sup.arm_limit)[0]
    assert latch("arm-limit") == beyond * Ts
    # the reset sequence: two segments, split after the latch
    first, second = sequences["reset"][0]
    assert len(first) * Ts > latch("stall") and len(second) * Ts > sup.stall_time


# ---- the double build on the Cortex-M4F against the reference -------------

def test_the_target_equals_the_reference_with_its_own_sin_and_cos_open_loop(
        monkeypatch, loop, sequences, build_dir):
    needs_arm()
    plant, spec = loop
    samples = sequences["swing-up"][0][0]
    firmware = build_firmware(spec, "cortex-m4f", "double", build_dir)
    with Session(firmware, build_dir) as session:
        session.reset()
        target = session.run_batch(samples)
    reference = ReferenceController(spec)
    with TargetLibm(spec, "cortex-m4f", "double", build_dir) as libm:
        with_libm(monkeypatch, libm)
        reference.reset()
        u = np.array([reference.step(*row) for row in samples.tolist()])
        assert libm.calls > 1000  # the swing-up really called the target's library
    assert np.array_equal(u.view(np.uint64), target.u.view(np.uint64))


def test_the_closed_loop_from_hanging_equals_the_reference_with_its_own_sin_and_cos(
        monkeypatch, loop, build_dir):
    needs_arm()
    plant, spec = loop
    options = hanging(duration=10.0, noise=True, quantize=True, seed=0)
    firmware = build_firmware(spec, "cortex-m4f", "double", build_dir)
    with Session(firmware, build_dir) as session:
        target = simulate(plant, PilController(session), options)
    with TargetLibm(spec, "cortex-m4f", "double", build_dir) as libm:
        with_libm(monkeypatch, libm)
        reference = simulate(plant, ReferenceController(spec), options)
    assert np.array_equal(reference.x, target.x)
    assert np.array_equal(reference.u.view(np.uint64), target.u.view(np.uint64))
    assert np.array_equal(reference.flags, target.flags)
    assert target.flags[-1] & FLAG_BALANCING  # swung up, caught and balanced
