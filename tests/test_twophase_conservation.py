"""Exact conservation of the two-phase step with every coupling term on (drag, convective heat,
radiation, collisions; drag heating to the gas or split), and the cloud geometry it rests on:
free cloud edges, clouds touching a wall, periodic windows."""
import numpy as np
import pytest

from diffsph.core import cloud as coupling
from diffsph.core.gas import scheme as gasmod
from diffsph.host.api import run
from diffsph.scenes.load import load_scene
from diffsph.scenes import build

# scene closed_cloud: a 1 m closed tube, a Mach ~1.6 shock into a cloud of 10 um aluminium (theta_d =
# 0.005, mass loading 11) 0.15 m from the end wall, every coupling term on (see its TOML)


_THOROUGH = pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py


@pytest.mark.parametrize("heating,thermo", [pytest.param("gas", "aluminium", marks=_THOROUGH),
                                            pytest.param("split", "aluminium", marks=_THOROUGH), ("gas", "constant")])
def test_closed_tube_with_every_coupling_term_conserves_mass_and_energy(heating, thermo):
    r = run(load_scene("closed_cloud", [f'coupling.drag_heating="{heating}"', f'cloud.thermo="{thermo}"']))
    rec = r.records
    M, E = rec["mass"], rec["energy"]
    assert np.max(np.abs(M - M[0])) / M[0] < 1e-14
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-12  # measured 6e-16
    # the coupling did work: the particles were heated and set moving
    assert r.summary["max_particle_temperature_K"] > 350.0
    assert r.summary["max_relative_velocity_m_s"] > 100.0
    assert float(np.max(rec["max_dT"])) > 20.0


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_closed_tube_conserves_energy_while_the_particles_freeze():
    """Liquid aluminium parcels (950 K) in a cooler gas pass through the melting plateau, giving up the latent
    heat of fusion: total energy (gas u + v^2/2, particles e(T_d) + v^2/2) stays exact."""
    r = run(load_scene("closed_cloud", ["cloud.T0=950.0", "run.n_snapshots=10"]))
    E = r.records["energy"]
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-12
    Td = np.asarray(r.snapshots["dust_T"])
    assert np.all(Td[0] > 934.5)  # all liquid at the start
    assert np.min(Td[-1]) < 932.0  # some solid at the end: through the plateau (933.47 +- 1 K)
    on_plateau = np.abs(Td - 933.47) < 1.0
    assert on_plateau.any()  # caught freezing, at the melting point


def _geometry(scene, over=()):
    s = build(load_scene(scene, list(over)))
    m, g, d = s.model, s.state.gas, s.state.dust
    geom = gasmod.geometry(g.x, m.gas, m.bc, m.x_min, m.x_max, g.xf)
    return s, coupling.cloud_geometry(g, d, geom, m)


def test_free_cloud_edges_keep_a_local_smoothing_length():
    # exp6's cloud ends 5.69 m from the left wall and 10 mm from the right one: its end parcels must
    # not be smoothed with their mirror ghosts (h was 6.8 m and the density 1000x too low before)
    s, cg = _geometry("exp6_inert")
    h, rho = np.asarray(cg.h_d), np.asarray(cg.rho_hat_d)
    spacing = 0.08 / 80
    assert np.allclose(h, 1.2 * spacing, rtol=1e-9)
    interior = np.median(rho)
    assert abs(interior / (0.001 * 2700) - 1) < 0.005
    assert 0.7 < rho[0] / interior < 0.85 and 0.7 < rho[-1] / interior < 0.85  # a smooth free edge
    assert bool(np.all(cg.stencil_ok)) and bool(np.all(cg.window_ok))


def test_a_cloud_touching_the_end_wall_is_continued_by_its_mirror_image():
    _, cg = _geometry("exp6_inert", ["cloud.x1=5.78"])
    rho = np.asarray(cg.rho_hat_d)
    assert abs(rho[-1] / np.median(rho) - 1) < 0.01  # no edge at the wall
    assert 0.7 < rho[0] / np.median(rho) < 0.85  # the free edge upstream


def test_periodic_windows_wrap_around_the_domain():
    s, cg = _geometry("dustywave", ["numerics.particles=32", "wave.amplitude=1e-12"])
    w, idx = np.asarray(cg.w), np.asarray(cg.idx)
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-14)
    # the first and last parcels see gas on both sides of the period
    assert set(idx[0]) & {30, 31} and set(idx[-1]) & {0, 1}
    # uniform background: every parcel interpolates the same gas density, the ends included
    rho_g = np.asarray(s.state.gas.m) * 32
    interp = np.sum(w * rho_g[idx], axis=1)
    assert np.ptp(interp) < 1e-10 * np.mean(interp)
    # and the void fraction the gas sees is uniform across the period's ends too
    th = np.asarray(cg.theta_d_gas)
    assert np.ptp(th) < 1e-6 * np.mean(th)
    assert bool(np.all(cg.window_ok))
