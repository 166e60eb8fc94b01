"""Initial particle placement along the tube.

The tube is cut into segments at the domain ends, the membrane and every refinement-zone edge;
each segment gets a uniform spacing, particles sit at segment-cell centres (so mirror ghosts about
a wall continue the lattice). ``equal_mass`` scales the spacing of each side of the membrane by
1/rho (equal particle masses); ``equal_spacing`` keeps the base spacing everywhere. Refinement
zones divide the base spacing by a power of two (the paper refines h by factors of two).
"""
from __future__ import annotations

import math

import numpy as np

from ..base.errors import ConfigError

#: the most gas particles a scene may place (a particle's state, snapshots and neighbour data take a few
#: hundred bytes; 10^8 of them are tens of GB, past any machine this runs on)
MAX_PARTICLES = 10**8


def base_spacing(cfg) -> float:
    d, n = cfg["domain"], cfg["numerics"]
    if n["dx"] > 0:
        return n["dx"]
    L = d["x_max"] - d["x_min"]
    if n["spacing"] == "equal_mass" and cfg["scene"]["kind"] in ("riemann", "tube"):
        # N = L_L/dx_L + L_R/dx_R with dx_L = dx_R * rho_R / rho_L; return dx_R
        rl, rr = cfg["left"]["rho"], cfg["right"]["rho"]
        LL, LR = d["x_membrane"] - d["x_min"], d["x_max"] - d["x_membrane"]
        return (LL * rl / rr + LR) / n["particles"]
    return L / n["particles"]


def spacing_at(x: float, cfg, dx: float) -> float:
    d, n = cfg["domain"], cfg["numerics"]
    s = dx
    if n["spacing"] == "equal_mass" and cfg["scene"]["kind"] in ("riemann", "tube"):
        if x < d["x_membrane"]:
            s = dx * cfg["right"]["rho"] / cfg["left"]["rho"]
    fac = 1
    for x0, x1, f in n["refine"]:
        if x0 <= x < x1:
            fac = max(fac, f)
    return s / fac


def positions(cfg) -> np.ndarray:
    return cells(cfg)[0]


def cells(cfg) -> tuple[np.ndarray, np.ndarray]:
    """(centres, right faces) of the initial cells."""
    d, n = cfg["domain"], cfg["numerics"]
    dx = base_spacing(cfg)
    cuts = {d["x_min"], d["x_max"]}
    if cfg["scene"]["kind"] in ("riemann", "tube"):
        cuts.add(d["x_membrane"])
    for x0, x1, _ in n["refine"]:
        cuts.update(min(max(v, d["x_min"]), d["x_max"]) for v in (x0, x1))
    cuts = sorted(cuts)
    segs, total = [], 0.0
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a <= 0:
            continue
        want = (b - a) / spacing_at(0.5 * (a + b), cfg, dx)
        total += want
        if total <= MAX_PARTICLES:  # (a NaN fails too)
            segs.append((a, b, max(1, int(round(want)))))
    if not total <= MAX_PARTICLES or sum(c for _, _, c in segs) > MAX_PARTICLES:
        what = f"numerics.dx = {n['dx']:g} m" if n["dx"] > 0 else f"numerics.particles = {n['particles']}"
        raise ConfigError(f"{what} would place more than {MAX_PARTICLES:.0e} gas particles (with the refinement "
                          "zones); use a coarser spacing")
    xs, fs = [], []
    for a, b, count in segs:
        s = (b - a) / count
        xs.append(a + (np.arange(count) + 0.5) * s)
        fs.append(a + (np.arange(count) + 1.0) * s)
    fs = np.concatenate(fs)
    fs[-1] = d["x_max"]
    return np.concatenate(xs), fs


def needed_stencil(x: np.ndarray, eta: float, support: float, bc: str, x_min: float, x_max: float) -> int:
    """Largest number of neighbours on one side inside the kernel support on this lattice."""
    G = 64
    if bc == "periodic":
        L = x_max - x_min
        xp = np.concatenate([x[-G:] - L, x, x[:G] + L])
    else:
        xp = np.concatenate([2 * x_min - x[:G][::-1], x, 2 * x_max - x[-G:][::-1]])
    N = len(x)
    h = eta * 0.5 * (xp[G + 1 : G + 1 + N] - xp[G - 1 : G - 1 + N])
    hp = np.concatenate([h[:G][::-1], h, h[-G:][::-1]]) if bc != "periodic" else np.concatenate([h[-G:], h, h[:G]])
    need = 1
    for k in range(1, G):
        r = np.abs(xp[G + k : G + k + N] - x) < support * np.maximum(h, hp[G + k : G + k + N])
        l = np.abs(x - xp[G - k : G - k + N]) < support * np.maximum(h, hp[G - k : G - k + N])
        if not (r.any() or l.any()):
            break
        need = k
    return need


def auto_stencil(x, eta, support, bc, x_min, x_max, margin_factor=1.6) -> int:
    """Stencil half-width: the t = 0 need, widened for compression (a shock compresses the
    lattice behind it by up to (gamma+1)/(gamma-1) = 6 in density, but h shrinks with it; the
    mismatch at a shock front is ~ the density ratio over the kernel's reach)."""
    need = needed_stencil(x, eta, support, bc, x_min, x_max)
    return max(need + 1, int(math.ceil(need * margin_factor)))
