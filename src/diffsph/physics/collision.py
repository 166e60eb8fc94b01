r"""Particle-phase collision "pressure" P(theta_d) for paper eq. (8).

Eq. (8) adds to the dust momentum equation a pressure-like SPH term

.. math:: \left.\frac{dv_i}{dt}\right|_{pp} = -\sum_j m_j
          \left(\frac{P_i\theta_i}{\hat\rho_i^2} + \frac{P_j\theta_j}{\hat\rho_j^2}\right)\nabla_i W_{ij}

but gives no equation of state for P.  We supply one as a function of the
particle volume fraction theta (``COLLISION_LAWS``; config ``collision.law``):

* ``"harris_crighton"`` (default) -- the inter-particle stress of Harris &
  Crighton (1994) used in MP-PIC by Snider (2001, J. Comput. Phys. 170, 523)
  and in OpenFOAM's MPPIC solvers:

  .. math:: P(\theta) = \frac{P_s\,\theta^\beta}{\max(\theta_{cp} - \theta,\ \varepsilon(1-\theta))}

  with P_s [Pa], 2 <= beta <= 5, close packing theta_cp ~ 0.6, eps ~ 1e-7.
  Defaults P_s = 10 Pa, beta = 3, theta_cp = 0.6, eps = 1e-7.  Negligible
  in dilute regions, stiff near close packing (it is a packing limiter).
* ``"ideal"`` -- an isothermal "granular gas" law :math:`P = \theta\rho_m a_c^2`
  with a constant collision speed a_c [m/s] (the particle analogue of the gas
  pressure term the paper says eq. (8) imitates).
* ``"slip"`` -- a granular gas whose velocity fluctuation is the local gas-particle slip,
  :math:`P = C_s\,\theta\rho_m |v_g - v_d|^2 = C_s\hat\rho_d |v_g - v_d|^2` (``C_s`` =
  ``collision_slip``). Not a collision law from the literature: the magnitude eq. (8) needs for the
  paper's statement that the largest collision acceleration is of the order of the largest drag
  acceleration. Eq. (8) accelerates a parcel by :math:`\theta\nabla P/\hat\rho = \nabla P/\rho_m`,
  so that statement needs P to change by about :math:`\rho_m a_{drag} h` (~0.9 MPa for 40 um Al,
  a_drag = 2.7e5 m/s^2, h = 1.2 mm) across a kernel; :math:`\hat\rho_d \Delta v^2` = 0.8 MPa at the
  incident shock's slip of 540 m/s is such a P, and no granular stress of a 0.1 % suspension is
  (docs/physics.md §5).
* ``"none"`` -- P = 0.

``collision_sound_speed`` returns :math:`\sqrt{dP/d\hat\rho} = \sqrt{P'(\theta)/\rho_m}`
for time-step limits.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..core.numerics import safe_pow, safe_sqrt

__all__ = [
    "CollisionParams",
    "pressure_harris_crighton",
    "pressure_ideal",
    "pressure_slip",
    "pressure_none",
    "COLLISION_LAWS",
    "collision_pressure",
    "collision_sound_speed",
]


class CollisionParams(NamedTuple):
    r"""Parameters of the collision pressure laws (a pytree).

    P_s [Pa], beta [-], theta_cp [-], eps [-] for Harris-Crighton;
    a_c [m/s] for ``"ideal"``; C_s [-] for ``"slip"``.
    """

    P_s: float = 10.0
    beta: float = 3.0
    theta_cp: float = 0.6
    eps: float = 1e-7
    a_c: float = 10.0
    C_s: float = 1.0


def pressure_harris_crighton(theta, rho_m=None, params=CollisionParams(), slip=None):
    r"""Harris-Crighton / Snider: :math:`P_s\theta^\beta/\max(\theta_{cp}-\theta, \varepsilon(1-\theta))` [Pa].

    ``theta`` particle volume fraction [-]; 0 for theta <= 0 (grad-safe).
    The denominator is additionally floored at eps * 1e-6 (i.e. theta is
    effectively capped at 1 - 1e-6) so theta = 1 stays finite.
    """
    del rho_m, slip
    theta = jnp.asarray(theta)
    den = jnp.maximum(params.theta_cp - theta, params.eps * (1.0 - theta))
    den = jnp.maximum(den, params.eps * 1e-6)
    return params.P_s * safe_pow(theta, params.beta) / den


def pressure_ideal(theta, rho_m, params=CollisionParams(), slip=None):
    r"""Isothermal granular-gas pressure :math:`P = \theta\rho_m a_c^2 = \hat\rho_d a_c^2` [Pa]."""
    del slip
    return jnp.asarray(theta) * rho_m * params.a_c**2


def pressure_slip(theta, rho_m, params=CollisionParams(), slip=None):
    r"""Slip granular gas :math:`P = C_s\,\theta\rho_m |v_g - v_d|^2` [Pa] (``slip`` = |v_g - v_d| [m/s];
    module docstring)."""
    if slip is None:
        raise ValueError("collision law 'slip' needs the gas-particle slip")
    return params.C_s * jnp.asarray(theta) * rho_m * jnp.square(slip)


def pressure_none(theta, rho_m=None, params=CollisionParams(), slip=None):
    r"""No collision pressure (P = 0)."""
    del rho_m, params, slip
    return jnp.zeros_like(jnp.asarray(theta, dtype=float))


#: name -> (theta, rho_m, params) -> P [Pa]
COLLISION_LAWS = {
    "harris_crighton": pressure_harris_crighton,
    "ideal": pressure_ideal,
    "slip": pressure_slip,
    "none": pressure_none,
}


def collision_pressure(theta, law="harris_crighton", rho_m=2700.0, params=CollisionParams(), slip=None):
    r"""Collision pressure P(theta) [Pa] for eq. (8) by law name (``slip`` [m/s]: the ``"slip"`` law's)."""
    return COLLISION_LAWS[law](theta, rho_m, params, slip=slip)


def collision_sound_speed(theta, law="harris_crighton", rho_m=2700.0, params=CollisionParams()):
    r"""Collision 'sound speed' :math:`c = \sqrt{dP/d\hat\rho_d} = \sqrt{P'(\theta)/\rho_m}` [m/s].

    P'(theta) is taken by forward-mode differentiation of the selected law
    (elementwise).  Negative slopes give 0.
    """
    theta = jnp.asarray(theta, dtype=float)
    f = lambda t: collision_pressure(t, law, rho_m, params)  # noqa: E731
    _, dP = jax.jvp(f, (theta,), (jnp.ones_like(theta),))
    return safe_sqrt(dP / rho_m)
