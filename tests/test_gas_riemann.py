"""Verification of the gas solver against exact Riemann solutions (Sod, Lax, 123, strong).

Every number asserted here is measured from a run and compared with ``diffsph.exact.riemann``.
Runs are shared between tests through a cache keyed by (scene, overrides); JAX also reuses the
compiled program when two runs have the same static model.
"""
from functools import lru_cache

import numpy as np
import pytest

from diffsph.host import api
from diffsph.scenes import load as config
from diffsph.exact.riemann import sample, star_state


@lru_cache(maxsize=None)
def _run(scene, *overrides):
    return api.run(config.load_scene(scene, list(overrides)), check=False)


def _healthy(res):
    s = res.summary
    assert s["finite"], s["error"]
    assert int(res.final.err.code) == 0
    assert s["t_end_s"] == pytest.approx(res.cfg["run"]["t_end"], rel=1e-9)


def _orders(ns, errs):
    return [np.log(errs[i] / errs[i + 1]) / np.log(ns[i + 1] / ns[i]) for i in range(len(ns) - 1)]


def _exact_star(cfg):
    L, R = cfg["left"], cfg["right"]
    return star_state((L["rho"], L["u"], L["p"]), (R["rho"], R["u"], R["p"]), cfg["gas"]["gamma"])


# ---------------------------------------------------------------------------------------- Sod

SOD_SCHEMES = {
    "gsph": (),
    "av": ('numerics.scheme="av"', "numerics.stencil=6"),
}


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
@pytest.mark.parametrize("scheme", list(SOD_SCHEMES))
def test_sod_density_l1_converges(scheme):
    ns = (225, 450, 900)
    errs = []
    for n in ns:
        res = _run("sod", f"numerics.particles={n}", *SOD_SCHEMES[scheme])
        _healthy(res)
        errs.append(res.summary["l1_density"])
    orders = _orders(ns, errs)
    # measured (float64): gsph 2.58e-3, 1.32e-3, 6.47e-4 (orders 0.97, 1.03);
    #                     av   5.00e-3, 2.74e-3, 1.48e-3 (orders 0.87, 0.89)
    print(f"sod {scheme}: L1 {errs} orders {orders}")
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] <= 3.3e-3
    assert errs[2] <= 1.8e-3
    assert min(orders) >= 0.7, orders


def test_sod_star_state_plateaus():
    """Between the rarefaction tail and the shock the run holds p* and u* of the exact solution."""
    res = _run("sod", "numerics.particles=900")
    _healthy(res)
    st = _exact_star(res.cfg)
    ws = st.wave_speeds()
    t = float(res.snapshots["t"][-1])
    x0 = res.cfg["domain"]["x_membrane"]
    x, v, p = (res.snapshots[k][-1] for k in ("x", "v", "p"))
    # the star region minus 0.03 at each end (the shock and rarefaction tail are smeared over a few particles)
    m = (x > x0 + ws["left_tail"] * t + 0.03) & (x < x0 + ws["right_shock"] * t - 0.03)
    assert m.sum() > 100
    assert np.max(np.abs(p[m] / st.p_star - 1.0)) < 0.01
    assert np.max(np.abs(v[m] / st.u_star - 1.0)) < 0.01
    # and the shock sits where it should: the pressure crosses (p* + p_R)/2 within 2 particle spacings
    xs = x0 + ws["right_shock"] * t
    half = 0.5 * (st.p_star + res.cfg["right"]["p"])
    j = int(np.nonzero(p > half)[0].max())
    x_half = x[j] + (half - p[j]) / (p[j + 1] - p[j]) * (x[j + 1] - x[j])
    assert abs(x_half - xs) < 2.0 / 900


# ---------------------------------------------------------------------------------------- Lax

# lax.toml is posed on [0, 1] between walls with u_L = 0.698: the left wall launches a rarefaction at
# u + c = 4.0 that reaches x = 0.06 by t = 0.14 and runs into the Riemann fan from t ~ 0.075, so the
# exact solution does not hold there (domain L1 stalls at 0.044). The tube is extended to x_min = -1
# (the wall wave then stays left of x = -0.43) and the error is taken over [0, 1].
LAX_WIDE = ("domain.x_min=-1.0", "run.l1_window=[0.0, 1.0]")


def test_lax_l1_falls():
    ns = (450, 900, 1800)  # over a tube of length 2: 225, 450, 900 particles per unit length
    errs = []
    for n in ns:
        res = _run("lax", f"numerics.particles={n}", *LAX_WIDE)
        _healthy(res)
        errs.append(res.summary["l1_density"])
    orders = _orders(ns, errs)
    # measured: 2.48e-3, 1.00e-3, 5.19e-4 (orders 1.31, 0.95)
    print(f"lax: L1 {errs} orders {orders}")
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] <= 1.5e-3
    assert min(orders) >= 0.7, orders


# ------------------------------------------------------------------------------------ sod123


def test_sod123_positive_and_converges():
    ns = (800, 1600, 3200)  # scene: [-1.5, 2.5], L1 over [0, 1]
    errs = []
    for n in ns:
        res = _run("sod123", f"numerics.particles={n}")
        _healthy(res)
        snaps = res.snapshots
        for k in ("x", "rho", "v", "p", "T"):
            assert np.all(np.isfinite(snaps[k])), k
        # every snapshot, every particle: strictly positive density and pressure
        assert np.all(snaps["rho"] > 0.0) and np.all(snaps["p"] > 0.0)
        # the centre is near vacuum (exact rho* = 0.02185) but the run never undershoots it by 2x
        rho_c = _exact_star(res.cfg).rho_star_left
        assert np.min(snaps["rho"][-1]) > 0.5 * rho_c
        errs.append(res.summary["l1_density"])
    orders = _orders(ns, errs)
    # measured: 9.85e-3, 5.07e-3, 3.75e-3 (orders 0.96, 0.44: the near-vacuum centre converges slowly)
    print(f"sod123: L1 {errs} orders {orders}")
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] / errs[2] >= 2.0
    assert errs[2] <= 5e-3


# ------------------------------------------------------------------------------------ strong


def _strong():
    """Table 2 experiment-6 states (density ratio 107, p ratio 96) at dx = 1 mm, t = 0.5 ms."""
    res = _run("strong")
    _healthy(res)
    cfg = res.cfg
    st = _exact_star(cfg)
    ws = st.wave_speeds()
    t = float(res.snapshots["t"][-1])
    x0 = cfg["domain"]["x_membrane"]
    return res, st, x0 + ws["contact"] * t, x0 + ws["right_shock"] * t


def test_strong_contact_no_pressure_blip():
    res, st, xc, xs = _strong()
    x, v, p = (res.snapshots[k][-1] for k in ("x", "v", "p"))
    near = np.abs(x - xc) < 0.04
    assert near.sum() >= 40  # 40 mm on each side, dx = 1 mm on the driver side
    blip = np.max(np.abs(p[near] - st.p_star)) / st.p_star
    dv = np.max(np.abs(v[near] - st.u_star)) / abs(st.u_star)
    # measured: pressure 0.06 %, velocity 0.02 %
    print(f"strong: contact pressure blip {blip:.2e}, velocity deviation {dv:.2e}")
    assert blip < 0.03
    assert dv < 0.02
    # each side of the contact separately: the plateau pressures match p* within 2 %
    for side in (near & (x < xc), near & (x > xc)):
        assert side.sum() >= 5
        assert abs(np.median(p[side]) / st.p_star - 1.0) < 0.02
        assert abs(np.median(v[side]) / st.u_star - 1.0) < 0.02
    # the contact itself is where the exact solution puts it (density jump 107 -> 0.5 kg/m^3 over a few cells)
    rho = res.snapshots["rho"][-1]
    mid = np.sqrt(st.rho_star_left * st.rho_star_right)
    j = int(np.nonzero(rho > mid)[0].max())
    assert abs(x[j] - xc) < 0.005


def test_strong_post_shock_temperature():
    res, st, xc, xs = _strong()
    R = res.cfg["gas"]["R"]
    T2_exact = st.p_star / (st.rho_star_right * R)
    assert T2_exact == pytest.approx(585.7, abs=0.1)
    x, T = res.snapshots["x"][-1], res.snapshots["T"][-1]
    region2 = (x > xc + 0.01) & (x < xs - 0.01)
    assert region2.sum() > 50
    T2 = float(np.median(T[region2]))
    # measured: 586.37 K (+0.12 %)
    print(f"strong: T2 {T2:.2f} K vs exact {T2_exact:.2f} K")
    assert abs(T2 / T2_exact - 1.0) < 0.01
    # and the driver side of the contact (region 3, spacing 7 mm, T3 = 122 K) is at its exact temperature
    # too, away from the start-up entropy error of the last two driver cells (+5 %, +15 %)
    T3_exact = st.p_star / (st.rho_star_left * R)
    ws = st.wave_speeds()
    t = float(res.snapshots["t"][-1])
    x0 = res.cfg["domain"]["x_membrane"]
    region3 = (x > x0 + ws["left_tail"] * t + 0.01) & (x < xc - 0.01)
    assert region3.sum() >= 8
    assert abs(np.median(T[region3]) / T3_exact - 1.0) < 0.01
