"""Cross-phase neighbours and volume fractions of the two-phase step (the cloud's geometry).

Cross-phase neighbours. Gas particles stay sorted along x, so each cloud particle j gets a window
of ``W`` consecutive gas particles starting at ``searchsorted(x_g, x_j) - W/2`` (clipped to the
tube; periodic: wrapped, indices modulo N and positions shifted by the period). A window is too narrow
when a gas particle just outside it still lies inside the kernel support; that is flagged (error bit
32), never silently truncated.

Weights. omega_jb = V_b W(x_j - x_b, h_b) / sum_b' V_b' W(x_j - x_b', h_b') (a partition of unity
over the window). Gas properties at a particle are omega-weighted (Shepard) interpolations
(:func:`gas_at`), and everything a particle exchanges with "the gas" is handed to the window's gas
particles with the same weights (:mod:`.exchange`).

Void fractions. theta_d at gas particle b: sum_j (m_j / rho_mat) W(x_b - x_j, h_b) (scattered
from the windows); at cloud particle j: rho^_d,j / rho_mat with rho^_d,j = sum_i m_i W(x_j - x_i, h_j)
over the cloud stencil (mirror ghosts at walls; h_j = eta_d (x_{j+1} - x_{j-1}) / 2, at a free cloud edge
eta_d (x_2 - x_0) / 2). The gas sees theta_g = 1 - theta_d (eq. 1). With ``density = "gas"``
(``numerics.cloud_density``) the cloud's bulk density at parcel j is instead the gas-side volume
fraction interpolated with the parcel's own window weights, rho^_d,j = rho_mat sum_b omega_jb
theta_d,b: on the gas's resolution, and smooth in the parcel positions also where parcels cross
(the smoothing lengths h_j, used by the collision term, stay the cloud stencil's).
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from . import boundary as bnd
from .kernels import get_kernel
from .materialise import materialised
from .state import Dust, Gas


class CloudGeom(NamedTuple):
    idx: jnp.ndarray  # (M, W) gas indices of each window
    w: jnp.ndarray  # (M, W) omega weights (rows sum to 1 where the row has support)
    theta_d_gas: jnp.ndarray  # (N,) particle volume fraction at gas particles
    theta_d: jnp.ndarray  # (M,) particle volume fraction at cloud particles
    rho_hat_d: jnp.ndarray  # (M,) cloud bulk density [kg/m^3]
    h_d: jnp.ndarray  # (M,) cloud smoothing lengths
    window_ok: jnp.ndarray  # (M,) bool
    stencil_ok: jnp.ndarray  # (M,) bool (cloud-cloud stencil)


def _cloud_self(d: Dust, dm, model):
    """Cloud-cloud number density and smoothing lengths on the index stencil (mirror ghosts), in the
    parcels' order (``dm.self_order``).

    The cloud is kept sorted by its end-of-step positions (:mod:`.exchange`), but this is evaluated at
    the mid-point positions, where two pressureless parcels that cross within the first half of a step
    are out of order: their gap is negative, and so may be the smoothing length (and the kernel sum).
    Whether a crossing falls in the first or the second half of a step is a discrete event, so the
    run is then a discontinuous function of everything that moves the crossing (the burn parameters;
    forward-mode and finite-difference derivatives of the coupled loss then disagree, docs/fitting.md).
    ``self_order = "sorted"`` sorts the positions given first (the sorted positions, their gaps and
    the kernel sums are continuous in the positions) and returns the results in the parcels' order;
    ``"index"`` (default) takes the index order as it is.
    """
    if dm.self_order == "sorted":
        order = jnp.argsort(d.x, stable=True)
        inv = jnp.zeros_like(order).at[order].set(jnp.arange(order.shape[0]))
        rho_hat, h, ok, xp, hp = _cloud_self_ordered(d._replace(x=d.x[order], m=d.m[order]), dm, model)
        return rho_hat[inv], h[inv], ok[inv], xp, hp
    if dm.self_order != "index":
        raise ValueError(f"self_order must be 'sorted' or 'index', got {dm.self_order!r}")
    return _cloud_self_ordered(d, dm, model)


def _cloud_self_ordered(d: Dust, dm, model):
    K, G, M = dm.K_d, dm.K_d + 1, d.x.shape[0]
    ker = get_kernel(model.gas.kernel)
    pad = lambda q, kind="s": bnd.pad(q, G, model.bc, kind, model.x_min, model.x_max)
    xp = pad(d.x, "x")
    gap_l, gap_r = d.x - bnd.shift(xp, -1, G, M), bnd.shift(xp, 1, G, M) - d.x
    # the ends of the cloud: a ghost (mirror about a wall, periodic image) farther than the next two
    # parcels means a free edge, not a wall the cloud touches; the end parcel then takes its inner
    # neighbour's far gap for the missing one, h = eta (x_2 - x_0) / 2 (else the end parcel of a cloud
    # 5.7 m from the left wall gets h ~ 7 m and a density 1000 times too low)
    first, last = jnp.arange(M) == 0, jnp.arange(M) == M - 1
    g2r = bnd.shift(xp, 2, G, M) - bnd.shift(xp, 1, G, M)  # x_{j+2} - x_{j+1}
    g2l = bnd.shift(xp, -1, G, M) - bnd.shift(xp, -2, G, M)  # x_{j-1} - x_{j-2}
    free_l = first & (gap_l > gap_r + g2r)
    free_r = last & (gap_r > gap_l + g2l)
    gap_l, gap_r = jnp.where(free_l, g2r, gap_l), jnp.where(free_r, g2l, gap_r)
    h = dm.eta_d * 0.5 * (gap_l + gap_r)
    hp = pad(h)
    mp = pad(d.m)
    rho_hat = d.m * ker.w(0.0, h)
    for k in bnd.offsets(K):
        rho_hat = rho_hat + bnd.shift(mp, k, G, M) * ker.w(d.x - bnd.shift(xp, k, G, M), h)
    far_r = bnd.shift(xp, K + 1, G, M) - d.x
    far_l = d.x - bnd.shift(xp, -K - 1, G, M)
    ok = (far_r >= ker.support * jnp.maximum(h, bnd.shift(hp, K + 1, G, M))) & (
        far_l >= ker.support * jnp.maximum(h, bnd.shift(hp, -K - 1, G, M)))
    return rho_hat, h, ok, xp, hp


def cloud_geometry(g: Gas, d: Dust, geom, model, probe=None) -> CloudGeom:
    """Cross-phase windows, interpolation weights and volume fractions (:class:`CloudGeom`).

    ``probe`` (the integrator passes the time t): compute it behind a
    :func:`~diffsph.core.materialise.materialised` boundary. The window weights ``w`` (M, W) and the
    kernel values behind ``theta_d_gas`` feed eight gathers of gas fields at the parcels and the
    exchange's scatters back to the gas; without the boundary XLA:CPU re-evaluated the kernel on the
    windows inside each of them (in the JVP of a coupled step ~10 copies, a quarter of the step's
    fused instructions).
    """
    return materialised(lambda a: _cloud_geometry(*a, model), (g, d, geom), probe)


def _cloud_geometry(g: Gas, d: Dust, geom, model) -> CloudGeom:
    dm = model.dust
    N, W = g.x.shape[0], dm.window
    ker = get_kernel(model.gas.kernel)
    if model.bc == "periodic":
        # windows wrap around the period: indices modulo N, image positions shifted by L
        L = model.x_max - model.x_min
        raw = (jnp.searchsorted(g.x, d.x) - W // 2)[:, None] + jnp.arange(-1, W + 1)[None, :]
        img = jnp.mod(raw, N)
        ximg = g.x[img] + L * jnp.floor_divide(raw, N).astype(g.x.dtype)
        idx, xb, hb = img[:, 1:-1], ximg[:, 1:-1], geom.h[img[:, 1:-1]]
        out_l = jnp.abs(d.x - ximg[:, 0]) >= ker.support * geom.h[img[:, 0]]
        out_r = jnp.abs(ximg[:, -1] - d.x) >= ker.support * geom.h[img[:, -1]]
    else:
        s = jnp.clip(jnp.searchsorted(g.x, d.x) - W // 2, 0, N - W)
        idx = s[:, None] + jnp.arange(W)[None, :]
        xb, hb = g.x[idx], geom.h[idx]
        # window check: neighbours just outside must be outside their support
        lo, hi = s - 1, s + W
        out_l = jnp.where(lo >= 0, jnp.abs(d.x - g.x[jnp.maximum(lo, 0)]) >= ker.support * geom.h[jnp.maximum(lo, 0)], True)
        out_r = jnp.where(hi < N, jnp.abs(g.x[jnp.minimum(hi, N - 1)] - d.x) >= ker.support * geom.h[jnp.minimum(hi, N - 1)], True)
    Vb = 1.0 / geom.n[idx]
    kw = ker.w(d.x[:, None] - xb, hb)  # (M, W); W is even in x, so one evaluation serves both uses
    k = Vb * kw
    norm = jnp.sum(k, axis=1, keepdims=True)
    w = jnp.where(norm > 0, k / jnp.where(norm > 0, norm, 1.0), 0.0)
    vol = d.m / dm.rho_mat
    theta_gas = jnp.zeros_like(g.x).at[idx].add(vol[:, None] * kw)
    rho_hat_d, h_d, ok_d, _, _ = _cloud_self(d, dm, model)
    if dm.density == "gas":
        # the cloud's volume fraction at each parcel on the gas's resolution (module docstring)
        rho_hat_d = dm.rho_mat * jnp.sum(w * theta_gas[idx], axis=1)
    elif dm.density != "parcels":
        raise ValueError(f"cloud density must be 'parcels' or 'gas', got {dm.density!r}")
    return CloudGeom(idx, w, theta_gas, rho_hat_d / dm.rho_mat, rho_hat_d, h_d, out_l & out_r, ok_d)


class GasAt(NamedTuple):
    """Gas state interpolated at the cloud particles."""

    rho: jnp.ndarray  # material density
    rho_hat: jnp.ndarray  # bulk density theta_g rho
    v: jnp.ndarray
    T: jnp.ndarray
    p: jnp.ndarray
    theta: jnp.ndarray


def gas_at(cg: CloudGeom, rho, v, u, p, theta, model) -> GasAt:
    it = lambda q: jnp.sum(cg.w * q[cg.idx], axis=1)
    rho_j, th = it(rho), it(theta)
    return GasAt(rho_j, rho_j * th, it(v), it(u) / model.gas.cv, it(p), th)
