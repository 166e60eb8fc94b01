r"""Several processes, one program: JAX's multi-process runtime (``jax.distributed``) for grids.

A grid (:mod:`diffsph.fit.grid`) can run as ``N`` processes -- one per host, or per device group --
that together make one JAX program: after :func:`start`, ``jax.devices()`` lists the devices of every
process, :func:`diffsph.fit.sharding.map_batches` lays each batch over all of them and gathers the
results to every process. Every process runs the same command on the same files; process 0 (the
*leader*) reads and writes the files and prints, the others compute and stay quiet.

The launch (:class:`Launch`, from the command line's ``--coordinator HOST:PORT --num-processes N
--process-id I`` or ``--distributed``, :func:`parse_launch`) is started by :func:`start`, once, before
any JAX computation:

1. **A rendezvous of its own** over the coordinator's port, in plain sockets: process 0 listens on
   ``PORT``, the others connect (retrying until ``timeout_s``) and say who they are; process 0 answers
   ``go`` once all ``N - 1`` have come, or refuses them all in one line (a duplicate or out-of-range
   process id, a different ``N`` or diffsph version, a process missing at the timeout). JAX's own
   connect aborts the interpreter with a C++ stack trace when a process is missing at its timeout
   (measured with jax 0.10.2: a ``DEADLINE_EXCEEDED`` check failure, exit 134), which breaks the
   command line's one-line contract; after this rendezvous every process is known to be up.
2. ``jax.config.update("jax_cpu_collectives_implementation", "gloo")`` -- the cross-process
   collectives of the CPU backend (gloo is jax 0.10's default; earlier versions had none) -- and
   ``jax.distributed.initialize(coordinator, N, I)``, which starts JAX's coordination service in
   process 0 on the same port (the rendezvous closed it first).

``--distributed`` takes what is not given from the cluster's environment by
``jax.distributed.initialize``'s own detection (SLURM's ``srun``: ``SLURM_NTASKS``, ``SLURM_PROCID``
and the first node of the step, port 61440 + job id mod 4096; Open MPI's ``mpirun``), read before the
rendezvous so that it meets at the same address.

After :func:`start`: :func:`is_leader`, :func:`agree` (every process's checks passed, and every
process computed the same token, e.g. the grid's key), :func:`share` (process 0's arrays to every
process), :func:`gather_bytes` (every process's bytes to every process: the coverage benchmark's
records, each fitted by one process on its own devices) and :func:`native_stdout_quiet` (gloo prints ``[Gloo] Rank 0 is connected to 1 peer ranks``
on the C file descriptor 1 at the first collective, which would land in ``--json`` output). With one
process all of them are plain no-ops and nothing is started.
"""
from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import socket
import sys
import time
import warnings
from typing import Optional

import jax
import numpy as np
from jax._src import xla_bridge  # whether a backend exists yet (jax.distributed.initialize checks the same)
from jax.experimental import multihost_utils

from .. import __version__
from ..base.errors import DiffsphError

try:  # jax's own cluster detection (SLURM, Open MPI, ...), which --distributed reads; not public API
    from jax._src.clusters import ClusterEnv
except ImportError:  # pragma: no cover - a jax without it: --distributed then needs every value given
    ClusterEnv = None

__all__ = ["Launch", "parse_launch", "start", "started", "is_leader", "agree", "fingerprint", "share",
           "gather_bytes", "native_stdout_quiet", "DEFAULT_TIMEOUT_S"]

#: seconds every process waits for the others to connect (jax.distributed.initialize's default)
DEFAULT_TIMEOUT_S = 300.0
#: extra seconds a process waits for process 0's answer beyond its own timeout (process 0 answers at its
#: deadline at the latest, and it may have started later)
_ANSWER_GRACE_S = 30.0
_RETRY_S = 0.25


@dataclasses.dataclass(frozen=True)
class Launch:
    """How this process joins a multi-process run.

    ``coordinator``: ``"HOST:PORT"`` of process 0 (it listens there; every process gives the same);
    ``num_processes`` >= 1 (1: an ordinary run, nothing is started); ``process_id`` in
    ``0..num_processes-1``; ``timeout_s`` [s]: how long every process waits for all to connect;
    ``detect``: ``--distributed`` (JAX also takes each process's local device ids from the cluster,
    e.g. ``SLURM_LOCALID``; without it every process uses all its local devices)."""
    coordinator: Optional[str]
    num_processes: int
    process_id: int
    timeout_s: float = DEFAULT_TIMEOUT_S
    detect: bool = False

    @property
    def multi(self) -> bool:
        return self.num_processes > 1

    @property
    def leader(self) -> bool:
        return self.process_id == 0

    @property
    def host_port(self) -> tuple:
        host, _, port = self.coordinator.rpartition(":")
        return host.strip("[]"), int(port)


SINGLE = Launch(None, 1, 0)


def _check_address(text: str) -> str:
    host, sep, port = text.rpartition(":")
    if not sep or not host.strip("[]") or not port.isdigit() or not 0 < int(port) < 65536:
        raise DiffsphError(f"--coordinator {text!r}: expected HOST:PORT with a port 1..65535, e.g. node01:61234")
    return text


def _detected(coordinator, num_processes, process_id, timeout_s):
    """The values jax.distributed.initialize would detect from the cluster's environment for those
    not given (its own detection, so the rendezvous meets where JAX will)."""
    if ClusterEnv is None:  # pragma: no cover - a jax without it
        return coordinator, num_processes, process_id
    try:
        with warnings.catch_warnings():  # e.g. "Kubernetes environment detected, but ...": the missing values say it
            warnings.simplefilter("ignore")
            c, n, i, _ = ClusterEnv.auto_detect_unset_distributed_params(coordinator, num_processes, process_id,
                                                                         None, None, int(math.ceil(timeout_s)))
    except Exception as e:  # noqa: BLE001  (a broken environment: its own message, on one line)
        raise DiffsphError(f"--distributed: cannot read the cluster's environment: {e}") from None
    return c, n, i


def parse_launch(coordinator: Optional[str] = None, num_processes: Optional[int] = None,
                 process_id: Optional[int] = None, distributed: bool = False,
                 timeout_s: Optional[float] = None) -> Launch:
    """The command line's launch options -> :class:`Launch` (:class:`DiffsphError`, one line, when they
    cannot start: N < 1, an id outside 0..N-1, a missing value, a malformed address, a timeout that is
    not a positive number). Nothing given: one process."""
    t = DEFAULT_TIMEOUT_S if timeout_s is None else timeout_s
    if not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0):
        raise DiffsphError(f"--connect-timeout {timeout_s!r}: must be a positive number of seconds")
    if coordinator is not None:
        _check_address(coordinator)
    if num_processes is not None and num_processes < 1:
        raise DiffsphError(f"--num-processes {num_processes}: must be >= 1")
    if process_id is not None and process_id < 0:
        raise DiffsphError(f"--process-id {process_id}: must be >= 0")
    if distributed and None in (coordinator, num_processes, process_id):
        coordinator, num_processes, process_id = _detected(coordinator, num_processes, process_id, t)
        missing = [o for o, v in (("--coordinator", coordinator), ("--num-processes", num_processes),
                                  ("--process-id", process_id)) if v is None]
        if missing:
            raise DiffsphError(f"--distributed: no cluster environment (SLURM srun, Open MPI mpirun) gives "
                               f"{', '.join(missing)}; give them on the command line")
        _check_address(coordinator)
    if num_processes is None:
        if coordinator is not None or process_id is not None:
            raise DiffsphError("--coordinator and --process-id need --num-processes N (or --distributed)")
        return dataclasses.replace(SINGLE, timeout_s=float(t))
    if not 0 <= (process_id if process_id is not None else 0) < num_processes:
        raise DiffsphError(f"--process-id {process_id}: out of range for --num-processes {num_processes} "
                           f"(0..{num_processes - 1})")
    if num_processes > 1 and process_id is None:
        raise DiffsphError(f"--num-processes {num_processes}: give this process's --process-id (0..{num_processes - 1})")
    if num_processes > 1 and coordinator is None:
        raise DiffsphError(f"--num-processes {num_processes}: give --coordinator HOST:PORT (process 0's address)")
    return Launch(coordinator, int(num_processes), int(process_id or 0), float(t), bool(distributed))


# --------------------------------------------------------------------------------------------- rendezvous

def _send(conn, msg: dict) -> None:
    conn.sendall((json.dumps(msg) + "\n").encode())


def _receive(conn, deadline: float) -> Optional[dict]:
    """One JSON line from ``conn`` before ``deadline`` (monotonic), or None (closed, timed out, garbage)."""
    buf = b""
    while b"\n" not in buf:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        conn.settimeout(left)
        try:
            chunk = conn.recv(4096)
        except OSError:
            return None
        if not chunk:
            return None
        buf += chunk
    try:
        msg = json.loads(buf.split(b"\n", 1)[0])
    except ValueError:
        return None
    return msg if isinstance(msg, dict) else None


def _serve(launch: Launch) -> None:
    """Process 0: wait for the ``N - 1`` others on the coordinator's port, then answer them all."""
    _, port = launch.host_port
    where = f"--coordinator {launch.coordinator}"
    try:
        if socket.has_dualstack_ipv6():
            srv = socket.create_server(("", port), family=socket.AF_INET6, dualstack_ipv6=True)
        else:
            srv = socket.create_server(("", port))
    except OSError as e:
        raise DiffsphError(f"{where}: process 0 cannot listen on port {port} ({e.strerror or e})") from None
    deadline = time.monotonic() + launch.timeout_s
    conns, ids, problem = [], set(), None
    try:
        srv.settimeout(_RETRY_S)
        while len(ids) < launch.num_processes - 1 and problem is None:
            if time.monotonic() > deadline:
                missing = sorted(set(range(1, launch.num_processes)) - ids)
                problem = (f"only {len(ids)} of the {launch.num_processes - 1} other processes connected to "
                           f"{launch.coordinator} within {launch.timeout_s:g} s (missing: process "
                           f"{', '.join(map(str, missing))})")
                break
            try:
                conn, _ = srv.accept()
            except (socket.timeout, TimeoutError):
                continue
            conns.append(conn)
            hello = _receive(conn, min(deadline, time.monotonic() + 10.0)) or {}
            i = hello.get("process_id")
            if hello.get("num_processes") != launch.num_processes:
                problem = (f"a process started with --num-processes {hello.get('num_processes')} joined process "
                           f"0's --num-processes {launch.num_processes}")
            elif hello.get("version") != __version__:
                problem = f"a process runs diffsph {hello.get('version')}, process 0 runs {__version__}"
            elif i in ids or i == 0:
                problem = f"two processes gave --process-id {i}"
            elif not isinstance(i, int) or not 0 < i < launch.num_processes:
                problem = f"a process gave --process-id {i!r}"
            else:
                ids.add(i)
        answer = {"go": True} if problem is None else {"refused": problem}
        for conn in conns:
            with contextlib.suppress(OSError):
                _send(conn, answer)
        if problem is not None:
            raise DiffsphError(f"{where}: {problem}")
        for conn in conns:  # each closes first once answered, so the port is free for JAX's service
            _receive(conn, time.monotonic() + 10.0)
    finally:
        for conn in conns:
            conn.close()
        srv.close()


def _join(launch: Launch) -> None:
    """Process ``I > 0``: connect to process 0 (retrying until the timeout) and wait for its answer."""
    host, port = launch.host_port
    where = f"--coordinator {launch.coordinator}"
    deadline = time.monotonic() + launch.timeout_s
    last = None
    while True:
        try:
            conn = socket.create_connection((host, port), timeout=max(0.1, min(5.0, deadline - time.monotonic())))
            break
        except OSError as e:
            last = e.strerror or str(e) or type(e).__name__
        if time.monotonic() + _RETRY_S > deadline:
            raise DiffsphError(f"{where}: process 0 did not answer within {launch.timeout_s:g} s ({last})")
        time.sleep(_RETRY_S)
    with conn:
        try:
            _send(conn, dict(process_id=launch.process_id, num_processes=launch.num_processes, version=__version__))
        except OSError as e:
            raise DiffsphError(f"{where}: lost the connection to process 0 ({e.strerror or e})") from None
        answer = _receive(conn, deadline + _ANSWER_GRACE_S)
    if answer is None:
        raise DiffsphError(f"{where}: process 0 gave no answer (it stopped, or waited past its timeout)")
    if not answer.get("go"):
        raise DiffsphError(f"{where}: process 0 refused the launch: {answer.get('refused')}")


# --------------------------------------------------------------------------------------------- the runtime

_STATE = {"launch": SINGLE}


def start(launch: Launch) -> None:
    """Join the processes of ``launch`` (module docstring: rendezvous, then ``jax.distributed.initialize``);
    with one process nothing happens. Must run before any JAX computation, once."""
    if not launch.multi:
        return
    if _STATE["launch"].multi:
        raise DiffsphError("the multi-process runtime is already started in this process")
    if xla_bridge.backends_are_initialized():
        raise DiffsphError("the multi-process runtime must start before any JAX computation in this process")
    (_serve if launch.leader else _join)(launch)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        with warnings.catch_warnings():  # --distributed: the detection's warnings, as in _detected
            warnings.simplefilter("ignore")
            jax.distributed.initialize(coordinator_address=launch.coordinator, num_processes=launch.num_processes,
                                       process_id=launch.process_id,
                                       cluster_detection_method=None if launch.detect else "deactivate",
                                       initialization_timeout=int(math.ceil(launch.timeout_s)))
    except (RuntimeError, ValueError) as e:
        raise DiffsphError(f"--coordinator {launch.coordinator}: jax.distributed.initialize failed: {e}") from None
    _STATE["launch"] = launch


def started() -> Launch:
    """The launch this process joined (one process: ``num_processes == 1``)."""
    return _STATE["launch"]


def is_leader() -> bool:
    """Whether this process reads and writes the files and prints (process 0; always, with one process)."""
    return _STATE["launch"].leader


def _digest(token: bytes) -> np.ndarray:
    return np.frombuffer(hashlib.sha256(token).digest()[:16], dtype=np.int32).copy()


def agree(error: Optional[BaseException] = None, token: bytes = b"", what: str = "inputs",
          hint: str = "every process must run the same command on the same files") -> None:
    """Every process says whether its checks passed (``error``: the one it raised, or None) and what it
    computed (``token``, compared to process 0's); all then stop together or go on together.

    Raises ``error`` itself in the process that had it, a :class:`DiffsphError` naming the first failed
    process in the others, or one naming the first process whose token differs from process 0's
    (``what``: what the token stands for; ``hint``: what to do about it). One process: raises
    ``error`` if given, else nothing."""
    if not _STATE["launch"].multi:
        if error is not None:
            raise error
        return
    mine = np.concatenate([[0 if error is None else 1], _digest(token)]).astype(np.int32)
    every = np.asarray(multihost_utils.process_allgather(mine))  # (N, 5)
    if error is not None:
        raise error
    failed = np.flatnonzero(every[:, 0])
    if failed.size:
        raise DiffsphError(f"process {int(failed[0])} refused its inputs (its own error line says why); every "
                           "process stopped")
    differ = np.flatnonzero(np.any(every[:, 1:] != every[0, 1:], axis=1))
    if differ.size:
        raise DiffsphError(f"process {int(differ[0])}'s {what} differs from process 0's: {hint}")


def fingerprint(tree) -> bytes:
    """A digest of a pytree's arrays (shapes, dtypes, bytes): the token of :func:`agree` for data every
    process computed on its own (the inert histories)."""
    h = hashlib.sha256()
    for leaf in jax.tree.leaves(tree):
        a = np.ascontiguousarray(np.asarray(leaf))
        h.update(f"{a.shape}{a.dtype}".encode())
        h.update(a.tobytes())
    return h.digest()


def share(tree):
    """Process 0's pytree of host arrays, on every process (every process passes arrays of the same
    shapes; the others' values are ignored). One process: ``tree`` itself."""
    if not _STATE["launch"].multi:
        return tree
    return jax.tree.map(np.asarray, multihost_utils.broadcast_one_to_all(tree))


def gather_bytes(payload: bytes) -> list:
    """Every process's ``payload`` (any length, empty included), in process order, on every process:
    lengths first, then the payloads padded to the longest (two ``process_allgather`` calls). One
    process: ``[payload]``."""
    if not _STATE["launch"].multi:
        return [payload]
    sizes = np.asarray(multihost_utils.process_allgather(np.asarray([len(payload)], np.int32))).reshape(-1)
    buf = np.zeros(max(1, int(sizes.max())), np.uint8)
    buf[:len(payload)] = np.frombuffer(payload, np.uint8)
    every = np.asarray(multihost_utils.process_allgather(buf))
    return [every[i, :int(n)].tobytes() for i, n in enumerate(sizes)]


@contextlib.contextmanager
def native_stdout_quiet():
    """In a multi-process run, point the C file descriptor 1 at /dev/null for the block (the gloo library
    prints its connection lines there; module docstring); Python's buffered stdout is flushed before and
    after, and nothing of diffsph's output is written inside. One process: nothing changes."""
    if not _STATE["launch"].multi:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.close(null)
    try:
        yield
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
