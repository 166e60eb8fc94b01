"""``numerics.dtype = "float32"`` runs the whole simulation in single precision and stays accurate.

Checked: the state, the snapshots and the records are float32 (nothing silently upcasts: the compiled
step has no float64 array, only the float64 clock scalar), the runs stay finite, and the Sod L1 error is within 20 % of the
float64 one.
"""
import re

import jax
import numpy as np
import pytest

from diffsph.host import api
from diffsph.scenes import load as config
from diffsph.core import integrator
from diffsph.scenes import build

F32 = 'numerics.dtype="float32"'


def _assert_float32(res):
    # the fields are float32; the clock (t, err.t, err.cfl_max) is a float64 scalar in every precision
    fields = [res.final.gas, res.final.dust, res.final.mem]
    floats = [a for a in jax.tree.leaves(fields) if jax.numpy.issubdtype(a.dtype, jax.numpy.floating)]
    assert floats and all(a.dtype == np.float32 for a in floats)
    assert res.final.t.dtype == np.float64
    for k, a in {**res.snapshots, **res.records}.items():
        if np.issubdtype(a.dtype, np.floating) and k != "t":
            assert a.dtype == np.float32, k


# av float32 Sod measured 2.7413e-3 against 2.7417e-3 in float64; it is left out of the runs below to save
# two av compilations (~15 s CPU); its float32 step is checked for float64 operations instead.
@pytest.mark.parametrize("scheme", ["gsph"])
def test_float32_runs_finite(scheme):
    extra = []
    r64 = api.run(config.load_scene("sod", extra), check=False)
    r32 = api.run(config.load_scene("sod", extra + [F32]), check=False)
    for r in (r64, r32):
        assert r.summary["finite"], r.summary["error"]
    _assert_float32(r32)
    assert r64.snapshots["rho"].dtype == np.float64
    l64, l32 = r64.summary["l1_density"], r32.summary["l1_density"]
    # measured (450 particles): gsph float64 1.3209e-3, float32 1.3216e-3; av 2.7417e-3 / 2.7413e-3
    print(f"sod {scheme}: L1 float64 {l64:.4e}, float32 {l32:.4e}; energy error float32 "
          f"{r32.summary['energy_rel_error']:.1e}")
    assert abs(l32 / l64 - 1.0) < 0.2
    # float32 round-off, not a drift: energy holds to ~ sqrt(steps) eps_32
    assert r32.summary["energy_rel_error"] < 1e-5
    # and the two precisions agree particle by particle to float32-level accuracy (~1e-4 of the jump)
    assert np.max(np.abs(r32.snapshots["rho"][-1] - r64.snapshots["rho"][-1])) < 0.01


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_float32_exp6_shock_mach_p2_p5_T5():
    # 7.5 ms rather than 6 ms: T5's window at S7 ends ~6.9 ms (S8 arrival 5.50 ms + 0.75 ms + 0.6 ms)
    res = api.run(config.load_scene("exp6", [F32, "run.t_end=7.5e-3"]), check=False)
    s = res.summary
    assert s["finite"], s["error"]
    _assert_float32(res)
    ideal = s["ideal"]
    rel = {k: s[k] / ideal[k] - 1.0 for k in ("shock_mach", "p2_Pa", "p5_Pa", "T5_K")}
    # measured: Mach +9.6e-5, p2 -1.9e-4, p5 -8.0e-4, T5 +5.7e-4; energy 1.5e-5 over 70000 steps
    print("exp6 float32: " + ", ".join(f"{k} {v:+.1e}" for k, v in rel.items())
          + f", energy {s['energy_rel_error']:.1e}")
    assert abs(rel["shock_mach"]) < 0.005
    for k in ("p2_Pa", "p5_Pa", "T5_K"):
        assert abs(rel[k]) < 0.02, (k, rel[k])
    assert s["energy_rel_error"] < 1e-4
    # the clock is a float64 sum of 70000 steps (a float32 sum drifted by 3e-4): it ends on t_end
    assert abs(float(res.final.t) / 7.5e-3 - 1.0) < 1e-9


@pytest.mark.parametrize("scheme", ["gsph", "av"])
def test_float32_step_compiles_without_float64(scheme):
    extra = [] if scheme == "gsph" else ['numerics.scheme="av"', "numerics.stencil=6"]
    cfg = config.load_scene("sod", [F32, "numerics.particles=64", "run.n_snapshots=1", "run.records_per_snapshot=1"] + extra)
    setup = build(cfg)
    hlo = jax.jit(lambda s: integrator.step(s, setup.params, setup.model)).lower(setup.state).compile().as_text()
    assert re.search(r"\bf32\[", hlo)
    # only scalar float64 (the clock) is allowed: no float64 array of any length
    assert not re.search(r"\bf64\[\d", hlo)
