r"""Particle thermophysics: the specific energy e_d(T) of the particle material and its inverse T_d(e_d).

The particle phase carries a temperature T_d; what the exchange step moves is energy, so the step
adds the heat it exchanged to the specific energy and takes the new temperature from the energy,

.. math:: T_d^{n+1} = T\big(e(T_d^n) + \Delta q\big),\qquad \Delta q = \frac{\text{heat into the parcel}}{m_j}
          \quad [\mathrm{J/kg}],

and the total energy of the run counts :math:`\sum_j m_j (e(T_j) + v_j^2/2)`; a closed tube then
conserves energy to round-off whatever e(T) is (:mod:`diffsph.core.exchange`). Two laws
(``THERMO_LAWS``; scene key ``cloud.thermo``):

``"constant"`` -- :math:`e = c_d T`, a constant heat capacity ``cloud.c_d`` (the dusty-gas test
problems' model, and diffsph's earlier default with c_d = 900 J/(kg K)).

``"aluminium"`` -- pure aluminium from the NIST-JANAF tables (M. W. Chase, *NIST-JANAF Thermochemical
Tables*, 4th ed., J. Phys. Chem. Ref. Data Monograph 9, 1998), in the Shomate form the NIST Chemistry
WebBook gives for Al (CAS 7429-90-5; solid 298-933.45 K, liquid 933.45-2790.812 K), t = T/1000:

.. math:: c_p^\circ = A + Bt + Ct^2 + Dt^3 + E/t^2\quad[\mathrm{J/(mol\,K)}],\qquad
          H^\circ(T) - H^\circ_{f,298} = 1000\,(At + Bt^2/2 + Ct^3/3 + Dt^4/4 - E/t + F - H)\quad[\mathrm{J/mol}]

=====  ===========  ==============
coef.  solid        liquid
=====  ===========  ==============
A      28.08920     31.75104
B      -5.414849    3.935826e-8
C      8.560423     -1.786515e-8
D      3.427370     2.694171e-9
E      -0.277375    5.480037e-9
F      -9.147187    -0.945684
H      0            10.56201
=====  ===========  ==============

Both branches share the reference of the elements (solid Al at 298.15 K: H = 0), so the absolute
enthalpy of either phase is :math:`1000\,(At + \dots - E/t + F)` and the latent heat of fusion is the
jump between them at the melting point, :math:`L = H_l(T_m) - H_s(T_m)` = 10.71 kJ/mol = 397 kJ/kg
(JANAF: 10.711 kJ/mol at T_m = 933.473 K; :data:`T_MELT` = 933.47 K). The energy zero is the crystal at
0 K, the same zero as the gas's :math:`u = c_v T`: :math:`e(298.15) = (H_{298} - H_0)/M` with the JANAF
value :math:`H_{298} - H_0` = 4.540 kJ/mol (:data:`H298_MINUS_H0`). Four pieces, per kg (M = 26.9815385 g/mol):

1. :math:`T < T_r = 298.15` K (below the fit): :math:`e = aT + bT^2`, the linear c = a + 2bT that meets
   e(0) = 0 and the Shomate e and c_p at T_r (a = 232, b = 1.12: c(100 K) = 456 J/(kg K), the
   measured value is ~480);
2. :math:`T_r \le T \le T_1 = T_m - w/2`: the solid Shomate branch;
3. :math:`T_1 < T < T_2 = T_m + w/2`: the melting plateau, e linear between e_s(T_1) and e_l(T_2), so
   dT/de is finite (:math:`c = (e_l(T_2) - e_s(T_1))/w \approx L/w`) and a parcel passing through
   it absorbs the latent heat (exactly :math:`e_l(T_2) - e_s(T_1) = L + \int c\,dT` over the plateau);
   pure aluminium melts isothermally, w (``cloud.melt_width``) only regularises the jump;
4. :math:`T \ge T_2`: the liquid branch (c_p = 1176.8 J/(kg K), constant to 1e-9; the fit ends at
   2790.8 K, extrapolated above).

Against tabulated c_p of Al (Incropera & DeWitt, App. A: 903, 949, 1033, 1146 J/(kg K) at 300, 400,
600, 800 K) the solid branch gives 899, 955, 1034, 1133.

The inverse :func:`temperature` is exact in pieces 1 and 3 and Newton's method (from the piece's
chord, :data:`NEWTON_ITERATIONS` steps: converged to round-off) in 2 and 4; its derivative is
defined by the implicit-function rule dT/de = 1/c(T) (``jax.custom_jvp``), so jax.grad and jacfwd
through the plateau are finite and equal to finite differences away from the two kinks T_1, T_2.
All functions are elementwise, jit- and grad-safe (each piece is evaluated on inputs clipped to its
own range, so no unused branch produces inf or NaN).
"""
from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = [
    "M_AL", "T_MELT", "T_REF", "H298_MINUS_H0", "SHOMATE_SOLID", "SHOMATE_LIQUID", "NEWTON_ITERATIONS",
    "THERMO_LAWS", "Shomate", "shomate_cp", "shomate_enthalpy", "latent_heat", "aluminium_energy",
    "aluminium_heat_capacity", "aluminium_temperature", "energy", "heat_capacity", "temperature",
]

M_AL = 26.9815385e-3  #: molar mass of aluminium [kg/mol] (IUPAC 2013)
T_MELT = 933.47  #: melting point of aluminium [K] (NIST-JANAF: 933.473 K)
T_REF = 298.15  #: lower end of the Shomate solid fit [K]
H298_MINUS_H0 = 4540.0  #: H(298.15 K) - H(0 K) of solid aluminium [J/mol] (NIST-JANAF)
NEWTON_ITERATIONS = 6  #: Newton steps of the inverse on the Shomate branches (converged to round-off)


class Shomate(NamedTuple):
    """Shomate coefficients A-H of the NIST Chemistry WebBook (c_p in J/(mol K), H in kJ/mol, t = T/1000)."""

    A: float
    B: float
    C: float
    D: float
    E: float
    F: float
    G: float
    H: float


#: solid aluminium, 298-933.45 K (NIST WebBook, from Chase 1998)
SHOMATE_SOLID = Shomate(28.08920, -5.414849, 8.560423, 3.427370, -0.277375, -9.147187, 61.90981, 0.0)
#: liquid aluminium, 933.45-2790.812 K (NIST WebBook, from Chase 1998)
SHOMATE_LIQUID = Shomate(31.75104, 3.935826e-8, -1.786515e-8, 2.694171e-9, 5.480037e-9, -0.945684, 71.53840,
                         10.56201)


def shomate_cp(c: Shomate, T):
    r""":math:`c_p^\circ = A + Bt + Ct^2 + Dt^3 + E/t^2` [J/(mol K)], t = T/1000 (T > 0)."""
    t = T / 1000.0
    return c.A + t * (c.B + t * (c.C + t * c.D)) + c.E / (t * t)


def shomate_enthalpy(c: Shomate, T):
    r"""Absolute enthalpy (elements' reference, solid at 298.15 K = 0):
    :math:`1000\,(At + Bt^2/2 + Ct^3/3 + Dt^4/4 - E/t + F)` [J/mol] (T > 0)."""
    t = T / 1000.0
    return 1000.0 * (t * (c.A + t * (c.B / 2.0 + t * (c.C / 3.0 + t * c.D / 4.0))) - c.E / t + c.F)


def latent_heat(T=T_MELT):
    """Latent heat of fusion L = H_l(T) - H_s(T) at the melting point [J/kg] (397 kJ/kg)."""
    return (shomate_enthalpy(SHOMATE_LIQUID, T) - shomate_enthalpy(SHOMATE_SOLID, T)) / M_AL


# ---------------------------------------------------------------------------
# the four pieces, per kg, energy zero at 0 K
# ---------------------------------------------------------------------------
_E0 = H298_MINUS_H0 / M_AL  # e(T_REF) [J/kg]


_H_REF = shomate_enthalpy(SHOMATE_SOLID, T_REF)  # the fit's own H(298.15 K): -0.35 J/mol, not 0


def _e_sol(T):
    return (shomate_enthalpy(SHOMATE_SOLID, T) - _H_REF + H298_MINUS_H0) / M_AL


def _c_sol(T):
    return shomate_cp(SHOMATE_SOLID, T) / M_AL


def _e_liq(T):
    return (shomate_enthalpy(SHOMATE_LIQUID, T) - _H_REF + H298_MINUS_H0) / M_AL


def _c_liq(T):
    return shomate_cp(SHOMATE_LIQUID, T) / M_AL


# piece 1: e = a T + b T^2 through e(0) = 0 with e and c continuous at T_REF
_B_LOW = (_c_sol(T_REF) * T_REF - _E0) / T_REF**2
_A_LOW = _c_sol(T_REF) - 2.0 * _B_LOW * T_REF


def _knots(width):
    T1, T2 = T_MELT - 0.5 * width, T_MELT + 0.5 * width
    return T1, T2, _e_sol(T1), _e_liq(T2)


def aluminium_energy(T, width=2.0):
    r"""Specific energy e(T) of aluminium [J/kg] from 0 K (the module docstring's four pieces);
    ``width`` the melting plateau w [K]."""
    T = jnp.asarray(T)
    T1, T2, e1, e2 = _knots(width)
    lo = jnp.clip(T, None, T_REF)
    e_low = lo * (_A_LOW + _B_LOW * lo)
    e_s = _e_sol(jnp.clip(T, T_REF, T1))
    e_m = e1 + (e2 - e1) * (jnp.clip(T, T1, T2) - T1) / width
    e_l = _e_liq(jnp.clip(T, T2, None))
    return jnp.where(T < T_REF, e_low, jnp.where(T <= T1, e_s, jnp.where(T < T2, e_m, e_l)))


def aluminium_heat_capacity(T, width=2.0):
    r"""de/dT of :func:`aluminium_energy` [J/(kg K)]: c_p of the solid and the liquid, (e_l(T_2) -
    e_s(T_1))/w on the melting plateau (~2e5 J/(kg K) for w = 2 K)."""
    T = jnp.asarray(T)
    T1, T2, e1, e2 = _knots(width)
    c_low = _A_LOW + 2.0 * _B_LOW * jnp.clip(T, None, T_REF)
    c_s = _c_sol(jnp.clip(T, T_REF, T1))
    c_m = (e2 - e1) / width * jnp.ones_like(T)
    c_l = _c_liq(jnp.clip(T, T2, None))
    return jnp.where(T < T_REF, c_low, jnp.where(T <= T1, c_s, jnp.where(T < T2, c_m, c_l)))


def _newton(e_fn, c_fn, e, T_a, T_b, e_a, e_b):
    """Root of e_fn(T) = e on [T_a, T_b] by Newton's method from the chord."""
    T = T_a + (T_b - T_a) * (e - e_a) / (e_b - e_a)
    for _ in range(NEWTON_ITERATIONS):
        T = T - (e_fn(T) - e) / c_fn(T)
    return T


def _temperature(e, width):
    T1, T2, e1, e2 = _knots(width)
    # piece 1: b T^2 + a T - e = 0, the cancellation-free root 2e / (a + sqrt(a^2 + 4 b e)); a negative
    # energy gives a negative temperature, which the solver flags (error bit 64)
    el = jnp.clip(e, None, _E0)
    disc = jnp.maximum(_A_LOW**2 + 4.0 * _B_LOW * el, 0.0)
    T_low = 2.0 * el / (_A_LOW + jnp.sqrt(disc))
    T_s = _newton(_e_sol, _c_sol, jnp.clip(e, _E0, e1), T_REF, T1, _E0, e1)
    T_m = T1 + width * (jnp.clip(e, e1, e2) - e1) / (e2 - e1)
    e_top = e2 + _c_liq(T2) * 1000.0
    T_l = _newton(_e_liq, _c_liq, jnp.clip(e, e2, None), T2, T2 + 1000.0, e2, e_top)
    return jnp.where(e < _E0, T_low, jnp.where(e <= e1, T_s, jnp.where(e < e2, T_m, T_l)))


@partial(jax.custom_jvp, nondiff_argnums=(1,))
def aluminium_temperature(e, width=2.0):
    r"""The inverse of :func:`aluminium_energy`: T(e) [K] for e [J/kg]; dT/de = 1/c(T)."""
    return _temperature(jnp.asarray(e), width)


@aluminium_temperature.defjvp
def _aluminium_temperature_jvp(width, primals, tangents):
    (e,), (de,) = primals, tangents
    T = _temperature(jnp.asarray(e), width)
    return T, de / aluminium_heat_capacity(T, width)


# ---------------------------------------------------------------------------
# by law name (what physics.laws.ParcelLaws calls)
# ---------------------------------------------------------------------------
#: each law's (e(T) [J/kg], de/dT [J/(kg K)], T(e) [K]), as functions of (x, c_d, width): "constant"
#: e = c_d T; "aluminium" the Shomate tables with the smoothed latent heat (:func:`aluminium_energy`)
_LAWS = {
    "constant": (lambda T, c_d, w: c_d * jnp.asarray(T),
                 lambda T, c_d, w: c_d * jnp.ones_like(jnp.asarray(T, dtype=float)),
                 lambda e, c_d, w: jnp.asarray(e) / c_d),
    "aluminium": (lambda T, c_d, w: aluminium_energy(T, w),
                  lambda T, c_d, w: aluminium_heat_capacity(T, w),
                  lambda e, c_d, w: aluminium_temperature(e, w)),
}
#: the law names (scene key ``cloud.thermo``)
THERMO_LAWS = tuple(_LAWS)


def _law(law: str):
    try:
        return _LAWS[law]
    except KeyError:
        raise ValueError(f"thermo law must be one of {THERMO_LAWS}, got {law!r}") from None


def energy(T, law="aluminium", c_d=900.0, width=2.0):
    r"""Specific energy e(T) [J/kg]: :math:`c_d T` (``"constant"``) or :func:`aluminium_energy`."""
    return _law(law)[0](T, c_d, width)


def heat_capacity(T, law="aluminium", c_d=900.0, width=2.0):
    r"""de/dT [J/(kg K)]: c_d (``"constant"``) or :func:`aluminium_heat_capacity`."""
    return _law(law)[1](T, c_d, width)


def temperature(e, law="aluminium", c_d=900.0, width=2.0):
    r"""T(e) [K]: e / c_d (``"constant"``) or :func:`aluminium_temperature`."""
    return _law(law)[2](e, c_d, width)
