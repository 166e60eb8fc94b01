"""The compiled-code cache a ``diffsph`` process turns on (diffsph.base.cache): where it lives, how it is
turned off, and that a command served from it gives the same result as the one that filled it."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from diffsph.base import cache

SMALL = ["--set", "numerics.particles=100", "--set", "run.t_end=0.05",
         "--set", 'sensors.names=["A", "B"]', "--set", "sensors.positions=[0.3, 0.7]"]


@pytest.mark.parametrize("env, expect", [
    ({"DIFFSPH_CACHE": "/x/c"}, "/x/c/jax"),
    ({"DIFFSPH_CACHE": "off"}, None),
    ({"DIFFSPH_CACHE": "/x/c", "DIFFSPH_COMPILE_CACHE": "off"}, None),
    ({"DIFFSPH_CACHE": "/x/c", "DIFFSPH_COMPILE_CACHE": "0"}, None),
    ({"XDG_CACHE_HOME": "/x/xdg"}, "/x/xdg/diffsph/jax"),
])
def test_compile_cache_dir_follows_the_cache_rule(monkeypatch, env, expect):
    for k in ("DIFFSPH_CACHE", "DIFFSPH_COMPILE_CACHE", "XDG_CACHE_HOME"):
        monkeypatch.delenv(k, raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    got = cache.compile_cache_dir()
    assert (None if got is None else str(got)) == expect


def _run(tmp_path, cache_root, name):
    env = dict(os.environ, DIFFSPH_CACHE=str(cache_root), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    env.pop("DIFFSPH_COMPILE_CACHE", None)
    p = subprocess.run([sys.executable, "-m", "diffsph", "run", "sod", *SMALL, "--json",
                        "--out", str(tmp_path / f"{name}.h5")], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_a_diffsph_process_fills_the_cache_and_a_second_reads_the_same_result(tmp_path):
    root = tmp_path / "cache"
    first = _run(tmp_path, root, "a")
    entries = sorted(p.name for p in (root / "jax").iterdir())
    assert entries, "the first process wrote no compiled executable"
    second = _run(tmp_path, root, "b")
    # the second process served its executables from the cache (no new entry for the same programs) ...
    assert sorted(p.name for p in (root / "jax").iterdir()) == entries
    # ... and they compute the same numbers
    for k in ("l1_density", "mass_rel_error", "energy_rel_error"):
        assert second[k] == first[k], k


def test_in_process_commands_leave_jax_config_alone():
    """``cli.main(argv)`` (a notebook, the tests) does not turn the cache on: only a real process does."""
    import jax

    from inprocess import invoke

    before = jax.config.jax_compilation_cache_dir
    rc, out, err = invoke("--version")
    assert rc == 0, err
    assert jax.config.jax_compilation_cache_dir == before
