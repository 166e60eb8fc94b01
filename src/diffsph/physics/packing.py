r"""Packing constraint for dense clouds: hard-contact, inelastic parcel collisions (an operator split
after the explicit exchange step).

Why. Eq. (8)'s collision pressure (Harris-Crighton law, ``physics.collision``) is negligible below
theta_d ~ 0.3 and singular at close packing theta_cp = 0.6. Where a shock drives a dense cloud
(theta_d = 0.05, mass loading ~100) into its own stagnant rear, the parcels pile up within ~0.2 ms; the
explicit pressure term then acts as a hard wall with a stiffness no explicit step resolves, and the
run blows up (docs/two_phase.md, "Stability"). Granular solvers (MP-PIC's collision limiters, DEM
contact projection, position-based dynamics) handle this with a constraint rather than a force.

What. Parcel j of a 1D cloud (mass per unit area m_j [kg/m^2]) occupies, at packing fraction
theta_p, the length

.. math:: \ell_j = \frac{m_j}{\rho_m \theta_p},\qquad s_{j,j+1} = \tfrac12(\ell_j + \ell_{j+1})

(the smallest centre distance of two neighbours; the walls need x_0 >= x_min + l_0/2 and
x_{M-1} <= x_max - l_{M-1}/2). After the explicit step has produced v^{n+1} (drag, collisions) the
operator applies, to the sorted cloud:

1. *Velocities (inelastic contact).* With gap_j = x_{j+1} - x_j at t^n, the predicted gap
   gap_j + dt (vbar_{j+1} - vbar_j) stays >= s_j exactly when
   v_{j+1} - v_j >= c_j = 2 (s_j - gap_j) / dt - (v^n_{j+1} - v^n_j). The new velocities are the
   mass-weighted projection of v^{n+1} onto {v_{j+1} - v_j >= min(c_j, 0)} (walls: ghost parcels of
   infinite mass at rest). Capping c_j at 0 makes every contact inelastic, never a bounce: the
   feasible set contains every uniform velocity, so the projection conserves momentum (walls
   excepted) and cannot raise the kinetic energy in any frame. The energy it removes,

   .. math:: \Delta K_B = \sum_{j\in B} \tfrac12 m_j \big((v^{n+1}_j)^2 - v_j^2\big) \ge 0

   over each block B of parcels it moves together, heats that block in proportion to mass (equal
   temperature rise), so total energy stays exact. A pair whose c_j has no feasible chance of
   binding (c_j below -2.5 max|v|) cuts the cloud into independent chains.
2. *Positions (projection).* Predicted positions x + dt vbar with the new velocities (a pair that
   needed a bounce, c_j > 0, still overlaps), then the mass-weighted projection onto
   {x_{j+1} - x_j >= s_j, walls}. Positions carry no energy, so this changes no conserved quantity;
   the centre of mass of each free block stays put.

Both are weighted isotonic regressions: with w_j = v_j - sum_{i<j} min(c_i, 0) (resp.
y_j = x_j - sum_{i<j} s_i) the constraints read "w (y) non-decreasing", and the solution is the
min-max formula (Barlow et al. 1972) f_j = max_{i<=j} min_{k>=j} Av(i..k), evaluated exactly and
in parallel from prefix sums, O(M^2) work and memory per step (6400 entries for the 80-parcel
clouds of the scenes). Iterative alternatives (pairwise Gauss-Seidel, parallel block merging) need
O(M) passes when a compaction front runs into a packed layer; measured on exp6_inert_dense, 16
passes of block merging were not enough within the first 0.3 ms of compaction. The config loader
refuses clouds above 4000 parcels with the constraint on.

A gap left below s after the projection (only possible if the cloud cannot fit between the walls
at theta_p) raises error bit 256, never silently ignored.

Setting: ``coupling.packing`` (off by default; a scene turns it on) and
``coupling.packing_fraction`` theta_p (default 0.55: below the Harris-Crighton singularity at 0.6,
so the explicit pressure stays bounded, ~33 Pa at 0.55, and near random loose packing of spheres,
0.55-0.60). Periodic tubes are not supported (the wrap-around pair closes the chain into a ring,
which the min-max formula does not cover); the config loader refuses the combination.

Shapes: all (M,) arrays of a cloud sorted along x. Units SI.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from ..core.numerics import safe_div

__all__ = ["packing_lengths", "isotonic", "pack"]


def packing_lengths(m, rho_mat, theta_p):
    """l_j = m_j / (rho_m theta_p) [m]: the length parcel j fills at packing fraction theta_p."""
    return m / (rho_mat * theta_p)


def isotonic(val, w, pinned, cut):
    """Weighted isotonic (non-decreasing) regression of ``val`` (n,) with weights ``w`` (n,) >= 0,
    exactly, by the min-max formula f_j = max_{i<=j} min_{k>=j} Av(i..k).

    ``pinned`` (n,) items of infinite weight (walls; only the first and the last item may be
    pinned): an average over a range holding one is that item's value. ``cut`` (n-1,) pairs left unconstrained: ranges never span a cut. Items of zero
    weight must be cut off on both sides (they keep their value).

    Returns (f (n,), joined (n-1,)): joined marks neighbours in the same block (equal f, same chain).
    """
    n = val.shape[0]
    chain = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(cut).astype(jnp.int32)])
    wv = jnp.where(pinned, 0.0, w * val)
    ww = jnp.where(pinned, 0.0, w)
    P = jnp.concatenate([jnp.zeros(1, val.dtype), jnp.cumsum(wv)])
    W = jnp.concatenate([jnp.zeros(1, val.dtype), jnp.cumsum(ww)])
    npin = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(pinned.astype(jnp.int32))])
    i, k = jnp.arange(n)[:, None], jnp.arange(n)[None, :]
    Psum, Wsum = P[k + 1] - P[i], W[k + 1] - W[i]
    A = safe_div(Psum, Wsum)
    # a range holding a wall takes the wall's value (both walls: the cloud spans the tube; the left one)
    pins = npin[k + 1] - npin[i]
    pv = jnp.where((i == 0) & pinned[0], val[0], val[-1])
    A = jnp.where(pins > 0, pv, A)
    A = jnp.where(i == k, val[i], A)  # a singleton keeps its value exactly
    valid = (i <= k) & (chain[i] == chain[k])
    B = jax.lax.cummin(jnp.where(valid, A, jnp.inf), axis=1, reverse=True)  # min over k >= j
    f = jnp.max(jnp.where(valid, B, -jnp.inf), axis=0)  # max over i <= j (valid[i, j]: i <= j, same chain)
    joined = (~cut) & (f[1:] == f[:-1])
    return f, joined


def _blocks(joined):
    """(block id, block size) of each item from the (n-1,) joined flags of neighbour pairs."""
    seg = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(~joined).astype(jnp.int32)])
    n = seg.shape[0]
    return seg, jax.ops.segment_sum(jnp.ones(n, jnp.int32), seg, n)[seg]


def _ghosts(a, left, right):
    return jnp.concatenate([jnp.full(1, left, a.dtype), a, jnp.full(1, right, a.dtype)])


def pack(x, v_old, v_new, m, rho_mat, theta_p, dt, x_min, x_max):
    """Apply the packing constraint (module docstring).

    Args: x (M,) sorted positions at t^n; v_old, v_new (M,) velocities at t^n and after the explicit
    step; m (M,) masses [kg/m^2]; rho_mat [kg/m^3]; theta_p packing fraction; dt [s] (a static float
    or a traced scalar: > 0, or 0 for the start-up evaluation, where no velocity changes); walls x_min, x_max [m] (None: no wall that side).

    Returns (v (M,) constrained velocities, q (M,) heat added to each parcel [J/m^2] (the kinetic
    energy lost, shared in proportion to mass within each block; walls take the momentum of what
    they stop), x_new (M,) projected positions at t^{n+1}, ok: no gap left below s).
    """
    wall_l, wall_r = x_min is not None, x_max is not None
    ell = _ghosts(packing_lengths(m, rho_mat, theta_p), 0.0, 0.0)
    s = 0.5 * (ell[:-1] + ell[1:])  # (M+1,) contact distances, wall pairs included
    mg = _ghosts(m, 0.0, 0.0)
    pinned = _ghosts(jnp.zeros(m.shape, bool), wall_l, wall_r)
    xg = _ghosts(x, x_min if wall_l else 0.0, x_max if wall_r else 0.0)
    vo, v0 = _ghosts(v_old, 0.0, 0.0), _ghosts(v_new, 0.0, 0.0)
    # pairs that exist: both real with mass, or a real parcel with mass against a wall
    real = jnp.concatenate([jnp.array([wall_l]), m > 0, jnp.array([wall_r])])
    exists = real[:-1] & real[1:]
    # velocities: v_{j+1} - v_j >= c' = min(c, 0)
    gap = xg[1:] - xg[:-1]
    moving = dt > 0  # a Python bool for a static dt, a traced one in adaptive runs
    c = 2.0 * (s - gap) / jnp.where(moving, dt, 1.0) - (vo[1:] - vo[:-1])
    vmax = jnp.max(jnp.abs(v0)) + jnp.max(jnp.abs(vo))
    cut = ~exists | (c < -2.5 * vmax) | jnp.logical_not(moving)
    cc = jnp.where(cut, 0.0, jnp.minimum(c, 0.0))
    C = jnp.concatenate([jnp.zeros(1, x.dtype), jnp.cumsum(cc)])
    f, joined = isotonic(v0 - C, mg, pinned, cut)
    seg, size = _blocks(joined)
    n = v0.shape[0]
    v = jnp.where((size > 1) & ~pinned, f + C, v0)
    dK = jax.ops.segment_sum(0.5 * mg * (v0 * v0 - v * v), seg, n)
    Mb = jax.ops.segment_sum(mg, seg, n)
    q = (mg * safe_div(dK, Mb)[seg])[1:-1]
    # positions: y = x - S non-decreasing  <=>  every gap >= its contact distance
    S = jnp.concatenate([jnp.zeros(1, x.dtype), jnp.cumsum(jnp.where(exists, s, 0.0))])
    xp = xg + 0.5 * dt * (vo + v)
    cut_x = ~exists
    y, joined_x = isotonic(xp - S, mg, pinned, cut_x)
    _, size_x = _blocks(joined_x)
    xn = jnp.where((size_x > 1) & ~pinned, y + S, xp)
    tol = 64 * jnp.finfo(x.dtype).eps * (jnp.max(jnp.abs(xg)) + 1.0)
    ok = jnp.all(~exists | (xn[1:] - xn[:-1] >= s - tol))
    return v[1:-1], q, xn[1:-1], ok
