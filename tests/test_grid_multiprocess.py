"""``diffsph grid`` as several processes of one JAX program, and a grid that resumes where it stopped.

* Two processes on this machine over loopback (127.0.0.1, a free port; one CPU device each, started
  as ``python -m diffsph grid ... --coordinator --num-processes 2 --process-id I``) give the grid of
  one process: the same losses and curves, process 0 alone writing and printing.
* A grid interrupted after its first batch (Ctrl-C raised where the first checkpoint is written)
  continues from its checkpoint when the same command runs again, evaluates only the missing batches
  and ends with the uninterrupted grid's loss array, to the bit; the checkpoint is then gone.
* A checkpoint of another grid is refused (one line, exit 2, nothing written) and ``--restart``
  discards it.
* The collectives on their own (two processes): every process's bytes gathered in order (what the
  coverage benchmark gathers its records with), process 0's arrays shared, a differing token refused.

The grid is 7 x 6 = 42 points of the frozen loss at the test resolution (dx = 16 mm) in batches of 8
(6 batches, the last of 2 points); the inert history is the session's cached one (tests/test_fit_driver.py).
Multi-hosts and SLURM are not tested here (docs/fitting.md, "Grids across machines").
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import diffsph
from diffsph.fit import grid

from test_fit_driver import fit_cache, invoke, write_config  # noqa: F401  (the session's shared history cache)

AXES = ["--param", "T_ign=700:760:7", "--param", "c2=3e-6:1e-4:6:log", "--batch-size", "8"]
N_BATCHES = 6  # ceil(42 / 8)


def _loss_and_curves(path):
    with h5py.File(path, "r") as f:
        return f["loss"][()], f["experiments/exp6/curves"][()]


@pytest.fixture(scope="module")
def one(tmp_path_factory):
    """The grid run in one process, uninterrupted (in-process: it also fills the history cache)."""
    d = tmp_path_factory.mktemp("grid1")
    cfg = write_config(d)
    rc, o, e = invoke("grid", cfg, *AXES, "--out", d / "g.h5", "--json")
    assert rc == 0, e
    loss, curves = _loss_and_curves(d / "g.h5")
    return dict(dir=d, config=cfg, summary=json.loads(o), loss=loss, curves=curves)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _two_processes(argv_of, timeout, cwd=None):
    """Run ``argv_of(0)`` and ``argv_of(1)`` at once, with this checkout's package first on the path and one
    CPU device each; ``[(exit code, stdout, stderr)]`` in process order."""
    src = str(Path(diffsph.__file__).resolve().parents[1])
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env.update(PYTHONPATH=os.pathsep.join([src, env.get("PYTHONPATH", "")]), JAX_PLATFORMS="cpu")
    procs = [subprocess.Popen(argv_of(i), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                              cwd=cwd) for i in (0, 1)]
    try:
        res = [p.communicate(timeout=timeout) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return [(p.returncode, o, e) for p, (o, e) in zip(procs, res)]


def test_two_processes_over_loopback_give_the_one_process_grid(one, tmp_path):
    s1 = one["summary"]
    assert s1["n_processes"] == 1 and s1["batches"] == dict(total=N_BATCHES, evaluated=N_BATCHES, resumed=0)
    out = tmp_path / "g.h5"
    launch = ["--coordinator", f"127.0.0.1:{_free_port()}", "--num-processes", "2", "--connect-timeout", "120"]
    argv = [sys.executable, "-m", "diffsph", "grid", str(one["config"]), *AXES, "--out", str(out), "--json", *launch]
    (r0, o0, e0), (r1, o1, e1) = _two_processes(lambda i: argv + ["--process-id", str(i)], 240, cwd=tmp_path)
    assert [r0, r1] == [0, 0], (e0, e1)
    assert o1 == "" and e1 == "", (o1, e1)  # process 1 computes and prints nothing
    s2 = json.loads(o0)  # process 0's stdout is the JSON alone (gloo's connection line kept out of it)
    assert s2["n_processes"] == 2 and s2["n_devices"] == 2 and s2["batch_size"] == 8
    assert s2["batches"] == dict(total=N_BATCHES, evaluated=N_BATCHES, resumed=0)
    loss, curves = _loss_and_curves(out)
    rel = np.max(np.abs(loss - one["loss"]) / np.abs(one["loss"]))
    print(f"one vs two processes: max relative difference of the loss {rel:.3g}, bitwise equal "
          f"{np.array_equal(loss, one['loss'])}; curves bitwise equal {np.array_equal(curves, one['curves'])}")
    assert np.all(np.isfinite(loss)) and loss.shape == (7, 6)
    assert rel <= 1e-12
    np.testing.assert_allclose(curves, one["curves"], rtol=1e-12, atol=0)
    assert s2["best"] == s1["best"]
    assert sorted(q.name for q in tmp_path.iterdir()) == ["g.h5", "g.png"]  # no checkpoint, nothing else


def _interrupt_after_first_checkpoint(monkeypatch, calls):
    """``grid.write_partial`` that counts its calls and raises Ctrl-C after the first one."""
    real = grid.write_partial

    def stop(*a, **k):
        real(*a, **k)
        calls.append(int(a[2].n_done))
        if len(calls) == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(grid, "write_partial", stop)
    return real


def test_an_interrupted_grid_resumes_with_only_the_missing_batches(one, tmp_path, monkeypatch):
    out = tmp_path / "g.h5"
    part = grid.partial_path(out)
    calls = []
    real = _interrupt_after_first_checkpoint(monkeypatch, calls)
    rc, o, e = invoke("grid", one["config"], *AXES, "--out", out, "--json")
    assert rc == 130, e
    assert f"1 of {N_BATCHES} batches are saved in {part}" in e and o == ""
    assert not out.exists() and part.exists()
    with h5py.File(part, "r") as f:
        done, saved = f["done"][()], f["loss"][()]
    assert done.tolist() == [True] + [False] * (N_BATCHES - 1)
    np.testing.assert_array_equal(saved[:8], one["loss"].ravel()[:8])
    assert np.all(np.isnan(saved[8:]))

    calls.clear()
    monkeypatch.setattr(grid, "write_partial", lambda *a, **k: (calls.append(int(a[2].n_done)), real(*a, **k)))
    rc, o, e = invoke("grid", one["config"], *AXES, "--out", out, "--json")
    assert rc == 0, e
    assert f"resuming {part}: 1 of {N_BATCHES} batches done" in e
    s = json.loads(o)
    assert s["batches"] == dict(total=N_BATCHES, evaluated=N_BATCHES - 1, resumed=1)
    assert calls == list(range(2, N_BATCHES + 1))  # one checkpoint per evaluated batch, the first not redone
    loss, curves = _loss_and_curves(out)
    np.testing.assert_array_equal(loss, one["loss"])  # to the bit
    np.testing.assert_array_equal(curves, one["curves"])
    assert not part.exists()


def test_a_checkpoint_of_another_grid_is_refused_and_restart_discards_it(one, tmp_path, monkeypatch):
    out = tmp_path / "g.h5"
    part = grid.partial_path(out)
    calls = []
    real = _interrupt_after_first_checkpoint(monkeypatch, calls)
    rc, o, e = invoke("grid", one["config"], *AXES, "--out", out)
    assert rc == 130 and part.exists(), e
    monkeypatch.setattr(grid, "write_partial", real)
    before = part.read_bytes()
    other = ["--param", "T_ign=700:760:8", *AXES[2:]]  # another grid: one more T_ign point
    rc, o, e = invoke("grid", one["config"], *other, "--out", out, "--json")
    lines = e.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("diffsph: error: "), e
    assert "checkpoint of a different grid" in lines[0] and "--restart" in lines[0]
    assert o == "" and not out.exists() and part.read_bytes() == before
    # the same grid in batches of another size is another grid too
    rc, o, e = invoke("grid", one["config"], *AXES[:4], "--batch-size", "16", "--out", out)
    assert rc == 2 and "batch size 8" in e and "batch size 16" in e, e
    # a file there that is no checkpoint at all: one line too
    part.write_text("not a checkpoint\n")
    rc, o, e = invoke("grid", one["config"], *AXES, "--out", out)
    assert rc == 2 and len(e.strip().splitlines()) == 1 and "not a grid checkpoint" in e, e
    part.write_bytes(before)
    rc, o, e = invoke("grid", one["config"], *other, "--out", out, "--json", "--restart")
    assert rc == 0, e
    s = json.loads(o)
    assert s["n_points"] == 48 and s["batches"] == dict(total=N_BATCHES, evaluated=N_BATCHES, resumed=0)
    assert out.exists() and not part.exists()


#: run by each of two processes: the collectives of diffsph.fit.processes on their own (what the coverage
#: benchmark gathers its records with), printing what it got as one JSON line
_COLLECTIVES = """
import json, sys
import numpy as np
from diffsph.base.errors import DiffsphError
from diffsph.fit import processes
i, port = int(sys.argv[1]), sys.argv[2]
processes.start(processes.parse_launch(f"127.0.0.1:{port}", 2, i, timeout_s=120))
got = processes.gather_bytes([b"", "process one: \\u00e9".encode()][i])
shared = processes.share((np.arange(3.0) * (i + 1), np.asarray([7 * (i + 1)], np.int32)))
processes.agree(token=b"same")
try:
    processes.agree(token=b"mine %d" % i, what="token")
    mismatch = None
except DiffsphError as e:
    mismatch = str(e)
print(json.dumps(dict(got=[g.decode() for g in got], shared=[s.tolist() for s in shared], mismatch=mismatch,
                      leader=processes.is_leader())))
"""


def test_two_processes_gather_and_share_exact_values_and_refuse_a_differing_token():
    port = str(_free_port())
    res = _two_processes(lambda i: [sys.executable, "-c", _COLLECTIVES, str(i), port], 120)
    assert [rc for rc, _, _ in res] == [0, 0], [e for _, _, e in res]
    r = [json.loads(o.strip().splitlines()[-1]) for _, o, _ in res]
    for k, q in enumerate(r):
        assert q["got"] == ["", "process one: \u00e9"]  # every payload, in process order, lengths kept
        assert q["shared"] == [[0.0, 1.0, 2.0], [7]]  # process 0's values everywhere
        assert q["mismatch"] == "process 1's token differs from process 0's: every process must run the same " \
                                "command on the same files"
        assert q["leader"] == (k == 0)
