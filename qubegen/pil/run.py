"""Run a PIL firmware on its emulator and exchange samples with it.

The wire protocol (the harness, ``templates/pil_harness.c.j2``, documents it
too) is one text line each way, with every number in hex:

* the firmware greets: ``H <target> <bytes of qube_real_t> <ticks empty>
  <ticks of 500 nops> <ticks of 1000 nops> <spec SHA-256>``;
* ``S <theta> <alpha> <theta_ref>`` (the IEEE bits of ``qube_real_t``) is
  answered by ``<u bits> <status> <fault> <ticks> <stack bytes>``
  (``qube_ctrl_status``, ``qube_ctrl_fault``: 0 for the balance-only
  controller);
* ``R`` (``qube_ctrl_init``) by ``R``; ``Q`` ends the run.

Transport: on the Cortex-M4F, QEMU ``mps2-an386`` with semihosting
(``-semihosting-config enable=on,target=native``): the firmware opens the
host's ``/dev/stdin`` and ``/dev/stdout`` and reads and writes them with
``SYS_READ``/``SYS_WRITE``, one call per line. (Its CMSDK UART works too but
QEMU delivers about one received byte per main-loop turn, 0.2 ms a byte,
10 ms a sample; semihosting exchanges a sample in about 0.2 ms.) QEMU runs
with ``-icount shift=10`` so the SysTick ticks count instructions
(:mod:`qubegen.pil.cost`). On the ATmega328P, simavr through the runner
(:func:`qubegen.pil.firmware.build_runner`), USART0 at 2 Mbaud joined to the
runner's standard input and output.

Two ways to drive it, one firmware: :meth:`Session.run_batch` writes every
sample at once (a thread feeds the pipe while the answers are read), the
open-loop test; :class:`PilController` exchanges one sample per
``step()``, the controller object :func:`qubegen.sim.simulate.simulate`
drives in the closed loop.
"""
from dataclasses import dataclass
import subprocess
import threading
import time

import numpy as np

from qubegen.pil.firmware import build_runner
from qubegen.pil.targets import ICOUNT_SHIFT, PilError, get_target

#: Seconds to wait for the greeting, and for each answer.
TIMEOUT_S = 60.0

_BITS = {"double": (np.float64, np.uint64, 16), "float": (np.float32, np.uint32, 8)}


@dataclass(frozen=True)
class Greeting:
    """What the firmware says when it starts.

    Attributes
    ----------
    target : str
    real_bytes : int
        ``sizeof(qube_real_t)`` on the target.
    ticks_empty : int
        Counter ticks of an empty measurement (subtracted from every step).
    ticks_nops : tuple of int
        Counter ticks of CALIBRATION_NOPS (500) and of twice as many ``nop``
        instructions in code of one shape (their counts must differ by
        exactly CALIBRATION_NOPS).
    sha256 : str
        ``QUBE_SPEC_SHA256`` of the controller linked in.
    """

    target: str
    real_bytes: int
    ticks_empty: int
    ticks_nops: int
    sha256: str


@dataclass(frozen=True)
class BatchResult:
    """The target's answers to a sequence of samples.

    Attributes
    ----------
    u : numpy.ndarray
        Voltages (float32 or float64, as ``qube_real_t``).
    status : numpy.ndarray of int
    fault : numpy.ndarray of int
        ``qube_ctrl_fault`` after each step.
    ticks : numpy.ndarray of int
        Raw counter ticks around each ``qube_ctrl_step`` (see :mod:`qubegen.pil.cost`).
    stack : numpy.ndarray of int
        Stack bytes each step used (painted).
    """

    u: np.ndarray
    status: np.ndarray
    fault: np.ndarray
    ticks: np.ndarray
    stack: np.ndarray


def emulator_command(firmware, build_dir=None):
    """The command line that runs ``firmware`` (a :class:`~qubegen.pil.firmware.Firmware`)."""
    target = get_target(firmware.target)
    if target.name == "cortex-m4f":
        return ["qemu-system-arm", "-M", "mps2-an386", "-nodefaults", "-display", "none",
                "-monitor", "none", "-serial", "none",
                "-semihosting-config", "enable=on,target=native",
                "-icount", f"shift={ICOUNT_SHIFT}", "-kernel", str(firmware.elf)]
    return [str(build_runner(build_dir)), str(firmware.elf)]


def encode(values, real):
    """Hex IEEE bits of ``values`` as ``qube_real_t``.

    Float: rounded as the C conversion does, out of range to +-inf.
    """
    dtype, itype, digits = _BITS[real]
    with np.errstate(over="ignore"):
        bits = np.asarray(values, dtype=np.float64).astype(dtype).view(itype)
    return [format(int(b), f"0{digits}x") for b in bits.ravel()]


def decode(text, real):
    """The ``qube_real_t`` whose hex IEEE bits are ``text``, as a NumPy scalar."""
    dtype, itype, _ = _BITS[real]
    return np.array([int(text, 16)], dtype=itype).view(dtype)[0]


class Session:
    """One emulator process running a PIL firmware (a context manager).

    Parameters
    ----------
    firmware : qubegen.pil.firmware.Firmware
    build_dir : str or os.PathLike, optional
        Where the simavr runner is built (ATmega328P).

    Attributes
    ----------
    greeting : Greeting
    """

    def __init__(self, firmware, build_dir=None):
        self.firmware = firmware
        self.real = firmware.real
        command = emulator_command(firmware, build_dir)
        try:
            # buffered: readline() on an unbuffered pipe is one read(2) per byte;
            # every write is flushed at once instead
            self._process = subprocess.Popen(command, stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        except OSError as exc:
            raise PilError(f"{command[0]}: cannot start it ({exc})") from None
        self._stdout = self._process.stdout
        self._stderr_text = []
        # stderr is drained by a thread, so a chatty emulator never blocks on it
        self._stderr_thread = threading.Thread(target=self._drain_stderr, daemon=True)
        self._stderr_thread.start()
        # a hung firmware would block readline() for ever: a watchdog kills the
        # emulator when an answer is TIMEOUT_S late (cheaper than a reader thread)
        self._waiting_since = None
        self._closed = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, daemon=True)
        self._watchdog.start()
        words = self._read_line().split()
        if len(words) != 7 or words[0] != "H":
            self.close(check=False)
            raise PilError(f"{firmware.elf}: expected the harness greeting, got {words!r}")
        self.greeting = Greeting(words[1], int(words[2], 16), int(words[3], 16),
                                 (int(words[4], 16), int(words[5], 16)), words[6])

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close(check=exc_info[0] is None)

    def reset(self):
        """``qube_ctrl_init`` on the target."""
        self._send("R\n")
        answer = self._read_line()
        if answer != "R":
            raise PilError(f"reset: expected 'R' from the target, got {answer!r}")

    def step(self, theta, alpha, theta_ref):
        """One sample: ``(u, status, fault, ticks, stack)``, ``u`` a NumPy scalar of ``qube_real_t``."""
        self._send("S " + " ".join(encode([theta, alpha, theta_ref], self.real)) + "\n")
        return self._parse(self._read_line())

    def run_batch(self, samples):
        """Send every row ``(theta, alpha, theta_ref)`` of ``samples`` and collect the answers.

        Returns
        -------
        BatchResult
        """
        rows = self._batch("S", samples, 3, self._parse)
        dtype = _BITS[self.real][0]
        return BatchResult(u=np.array([r[0] for r in rows], dtype=dtype),
                           status=np.array([r[1] for r in rows], dtype=np.int64),
                           fault=np.array([r[2] for r in rows], dtype=np.int64),
                           ticks=np.array([r[3] for r in rows], dtype=np.int64),
                           stack=np.array([r[4] for r in rows], dtype=np.int64))

    def run_operations(self, pairs):
        """The operation probe (:func:`qubegen.pil.firmware.build_ops_firmware`) on rows ``(a, b)``.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            The bits of ``a + b``, ``a - b``, ``a * b``, ``fmod(a, b)``,
            ``sin(a)`` and ``cos(a)``, shape (N, 6) of unsigned integers,
            and the comparison flags (N,).
        """
        def parse(line):
            words = line.split()
            if len(words) != 7 or words[0] == "E":
                raise PilError(f"operation: expected 7 words from the target, got {line!r}")
            return [int(w, 16) for w in words]

        rows = np.array(self._batch("O", pairs, 2, parse), dtype=np.uint64)
        return rows[:, :6].astype(_BITS[self.real][1]), rows[:, 6].astype(np.int64)

    def _batch(self, command, values, width, parse):
        """Write one ``command`` line per row of ``values`` (a thread feeds the pipe) and parse
        the answers."""
        values = np.asarray(values, dtype=np.float64).reshape(-1, width)
        words = encode(values, self.real)
        lines = "".join(f"{command} {' '.join(words[width * i:width * (i + 1)])}\n"
                        for i in range(values.shape[0])).encode("ascii")
        writer = threading.Thread(target=self._write_all, args=(lines,), daemon=True)
        writer.start()
        rows = [parse(self._read_line()) for _ in range(values.shape[0])]
        writer.join()
        return rows

    def close(self, check=True):
        """Send ``Q`` and wait for the emulator to exit; ``check``: raise unless it exited 0."""
        process = self._process
        if process.poll() is None:
            try:
                process.stdin.write(b"Q\n")
                process.stdin.close()
            except OSError:
                pass
            try:
                process.wait(timeout=TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        self._closed.set()
        self._stderr_thread.join(timeout=5)
        self._stdout.close()
        process.stderr.close()
        if check and process.returncode != 0:
            raise PilError(f"{self.firmware.target.name}: the emulator exited with "
                           f"{process.returncode}: {''.join(self._stderr_text).strip()}")

    def _parse(self, line):
        words = line.split()
        if len(words) != 5 or words[0] == "E":
            raise PilError(f"sample: expected 'u status fault ticks stack' from the target, "
                           f"got {line!r}")
        return (decode(words[0], self.real), *(int(w, 16) for w in words[1:]))

    def _send(self, text):
        try:
            self._process.stdin.write(text.encode("ascii"))
            self._process.stdin.flush()
        except OSError as exc:
            raise PilError(f"the emulator stopped reading ({exc}): "
                           f"{''.join(self._stderr_text).strip()}") from None

    def _write_all(self, data):
        try:
            self._process.stdin.write(data)
            self._process.stdin.flush()
        except OSError:
            pass  # the reader reports the missing answers

    def _read_line(self):
        self._waiting_since = time.monotonic()
        line = self._stdout.readline()
        self._waiting_since = None
        if not line.endswith(b"\n"):
            self._process.poll()
            raise PilError(f"{self.firmware.target.name}: the target stopped answering "
                           f"(exit {self._process.returncode}): "
                           f"{''.join(self._stderr_text).strip()}")
        return line.decode("ascii", errors="replace").strip()

    def _watch(self):
        while not self._closed.wait(1.0):
            since = self._waiting_since
            if since is not None and time.monotonic() - since > TIMEOUT_S:
                self._stderr_text.append(f"no answer for {TIMEOUT_S:g} s: killed\n")
                self._process.kill()
                return

    def _drain_stderr(self):
        for line in iter(self._process.stderr.readline, b""):
            self._stderr_text.append(line.decode(errors="replace"))


class PilController:
    """The controller on the emulated MCU, for :func:`qubegen.sim.simulate.simulate`.

    ``reset()``, ``step(theta, alpha, theta_ref) -> volts``, ``status`` and
    ``fault``, as :class:`qubegen.controller.reference.ReferenceController`;
    every ``step`` is one exchange with the target. ``ticks``, ``stack``
    and ``faults`` keep each step's counter ticks, stack use and latched fault.

    Parameters
    ----------
    session : Session
    """

    def __init__(self, session):
        self.session = session
        self.reset_records()

    def reset_records(self):
        """Forget the status and the recorded steps (as ``qube_ctrl_init`` leaves them)."""
        self.status = 0
        self.fault = 0
        self.ticks = []
        self.stack = []
        self.faults = []

    def reset(self):
        """``qube_ctrl_init`` on the target; forgets the recorded steps."""
        self.session.reset()
        self.reset_records()

    def step(self, theta, alpha, theta_ref):
        """One sample through the target: measured angles and reference (rad) -> volts."""
        u, self.status, self.fault, ticks, stack = self.session.step(theta, alpha, theta_ref)
        self.ticks.append(ticks)
        self.stack.append(stack)
        self.faults.append(self.fault)
        return float(u)
