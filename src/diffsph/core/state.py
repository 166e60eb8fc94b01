"""Simulation state as explicit pytrees (NamedTuples): positions, velocities, energies, masses.

All quantities are per unit tube cross-section (1D): masses in kg/m^2, volumes in m.

Shapes: gas arrays (N,), particle ("dust") arrays (M,). Particle order along x is preserved by
the 1D dynamics, so neighbours are found by index (see ``boundary.py``).
"""
from __future__ import annotations

from typing import NamedTuple, Optional

import jax.numpy as jnp


class Gas(NamedTuple):
    x: jnp.ndarray  # position [m]
    v: jnp.ndarray  # velocity [m/s]
    u: jnp.ndarray  # specific internal energy [J/kg]
    m: jnp.ndarray  # mass per unit area [kg/m^2]
    xf: Optional[jnp.ndarray] = None  # gsph only: right-face position of each particle's cell [m]


class Dust(NamedTuple):
    x: jnp.ndarray  # position [m]
    v: jnp.ndarray  # velocity [m/s]
    T: jnp.ndarray  # temperature [K]
    m: jnp.ndarray  # mass per unit area of the SPH parcel [kg/m^2]
    m0: jnp.ndarray  # initial mass [kg/m^2] (diameter d = d0 (m/m0)^(1/3))
    g: jnp.ndarray  # ignition progress in [0, 1] (latched switch value)
    pid: jnp.ndarray  # int32 parcel identity (the cloud is re-sorted along x every step)


class Memory(NamedTuple):
    """Rates from the previous step's mid-point, used to predict the next mid-point state."""

    ag: jnp.ndarray  # gas acceleration [m/s^2]
    dug: jnp.ndarray  # gas du/dt [W/kg]
    ad: Optional[jnp.ndarray]  # particle acceleration
    dTd: Optional[jnp.ndarray]  # particle dT/dt
    vf: Optional[jnp.ndarray] = None  # gsph: velocity of each particle's right cell face
    # the largest signal rate of the last step's mid-point, max_a v_sig,a / (spacing) [1/s] (a scalar of the
    # gas dtype): the measured Courant number of a step is dt * rate; the adaptive step is chosen from it
    rate: Optional[jnp.ndarray] = None
    # the Hancock predictor with a particle phase (numerics.predictor = "hancock"): the gas acceleration
    # [m/s^2] and du/dt [W/kg] the phase exchange gave in the last step (the source terms its face states
    # are moved with); None otherwise
    sa: Optional[jnp.ndarray] = None
    su: Optional[jnp.ndarray] = None


class Err(NamedTuple):
    """First failure seen inside the jitted run (errors travel as values).

    code: bit flags (see ``ERROR_CODES``), 0 = healthy; step/t/index: where it first happened.
    cfl_max, cfl_min: the largest and smallest measured Courant number of the steps of the run (dt times
    the largest signal rate at the step's mid-point; cfl_min is +inf before the first step).
    """

    code: jnp.ndarray
    step: jnp.ndarray
    t: jnp.ndarray
    index: jnp.ndarray
    cfl_max: jnp.ndarray
    cfl_min: jnp.ndarray


ERROR_CODES = {
    1: "non-finite value",
    2: "non-positive gas density or internal energy",
    4: "stencil too narrow for the kernel support",
    8: "measured Courant number above numerics.cfl_limit",
    16: "particle left the tube",
    32: "cloud window too narrow for the kernel support",
    64: "negative particle mass or temperature",
    128: "particle order broken (particles crossed)",
    256: "packing constraint violated (the cloud does not fit between the walls at coupling.packing_fraction)",
}


def describe_error(code: int) -> str:
    return "; ".join(msg for bit, msg in ERROR_CODES.items() if code & bit) or "ok"


class State(NamedTuple):
    t: jnp.ndarray
    step: jnp.ndarray
    gas: Gas
    dust: Optional[Dust]
    mem: Memory
    err: Err


def no_error(dtype) -> Err:
    return Err(
        code=jnp.zeros((), jnp.int32),
        step=jnp.full((), -1, jnp.int32),
        t=jnp.zeros((), dtype),
        index=jnp.full((), -1, jnp.int32),
        cfl_max=jnp.zeros((), dtype),
        cfl_min=jnp.full((), jnp.inf, dtype),
    )


def record_error(err: Err, bad_flags, step, t, index, cfl) -> Err:
    """Keep the first failure: once ``code`` is non-zero, later failures only OR into the flags."""
    first = (err.code == 0) & (bad_flags != 0)
    return Err(
        code=err.code | bad_flags,
        step=jnp.where(first, step, err.step),
        t=jnp.where(first, t, err.t),
        index=jnp.where(first, index, err.index),
        cfl_max=jnp.fmax(err.cfl_max, cfl),  # fmax: a NaN Courant number does not hide the last finite one
        cfl_min=jnp.fmin(err.cfl_min, cfl),
    )
