r"""Aluminium burn-rate models of the paper (eqs. 9, 11-14) as pointwise JAX functions.

Rates are mass per unit mixture volume per time, J [kg/(m^3 s)], lost by the
particle phase and gained by the gas.  Symbols (SI):

* :math:`\hat\rho_d = \theta_d\rho_m` particle bulk density [kg/m^3],
  theta_d particle volume fraction [-], rho_m = 2700 kg/m^3 for Al;
* d particle diameter [m], :math:`n_p = 6\theta_d/(\pi d^3)` number density [1/m^3];
* Re particle Reynolds number, eq. (10) (:func:`diffsph.physics.transport.reynolds`).

Models
------
Diffusive, eq. (9) (Khasainov & Veyssiere):

.. math:: J_{diff} = s(T_d)\,\frac{3 f_\theta\,\hat\rho_d}{\tau_b}(1 + 0.276\sqrt{\mathrm{Re}})

with the ignition switch s (:func:`update_latch`) and
:math:`f_\theta = 1` (default, ``theta_factor="one"``) or :math:`f_\theta = \theta_d`
(the literal ``3\theta_j\hat\rho_j``, ``theta_factor="volume_fraction"``);
see docs/physics.md for why the literal reading is 1000x too slow.
Burn times: K&V eq. (13) :math:`\tau_{b1} = K d^2\phi^{-0.9}`, O&H eq. (14)
:math:`\tau_{b2} = c_2\exp(E_{a2}/(R_g T_5))` with T_5 the reflected-shock temperature of the
ideal shock tube (the paper's form; ``oh_temperature = "T5"``, the scene supplies T_5 from
:func:`diffsph.exact.shocktube.ideal_shock_tube`), a fixed temperature (``"fixed"``) or the local gas
temperature at the parcel (``"gas_local"``).

Kinetic, eq. (11): :math:`J_{kin} = \pi d^2 n_p Z_{hyb}\exp(-E_{a1}/(R_g T_d))`
(not gated by the ignition switch; the paper gates only the diffusive models).

Total, eq. (12): :math:`J_{tot} = (1/J_{kin} + 1/J_{diff})^{-1} = J_kJ_d/(J_k + J_d)`.

Per particle (for the stepper): the specific rate :math:`J/\hat\rho_d` is the
same for a physical particle and for an SPH particle of mass m carrying a fixed
number of them, so :math:`dm/dt = -m\,J/\hat\rho_d`; :func:`particle_mass_rate`
returns dm/dt directly in forms that stay finite at m -> 0 (d^2-law).

Units of the parameter pytree :class:`BurnParams`: K [s/m^2], c2 [s],
Ea2 [J/mol] (with R = 8.314 J/(mol K)), T_ign [K], Ea1 [J/kmol] (with
R = 8314 J/(kmol K)), Z_hyb [kg/(m^2 s)].  Table 3 conversions:
:mod:`diffsph.burn.presets`.

Ignition switch and latch (eq. 9's condition; :func:`update_latch`)
------------------------------------------------------------------
The diffusive burn models burn only for T_d > T_ign (paper eq. 9):

* sharp:  :math:`s(T_d) = H(T_d - T_{ign})` (1 for T_d > T_ign, else 0; zero gradient);
* smooth: :math:`s(T_d) = \sigma((T_d - T_{ign})/w)`, the logistic
  :math:`\sigma(x) = 1/(1 + e^{-x})` with width w [K].  For every T_d != T_ign,
  s -> H(T_d - T_ign) as w -> 0 (at T_d = T_ign it stays 1/2); w <= 0 selects
  the sharp switch exactly.  The smooth switch makes the ignition time, and so
  the burn history, differentiable w.r.t. T_ign and the particle temperature.

Latching (default ``latch=True``): once a particle has ignited it keeps
burning.  The model adds no heat of combustion to the particle, so without a
latch a burning particle that is cooled by the surrounding gas below T_ign
would "extinguish", whereas a real burning particle is far hotter than the gas.
The state carries an ignition progress g in [0, 1], updated pointwise each
step by :func:`update_latch`:

.. math:: g^{n+1} = \max(g^n,\ s(T_d^{n+1}))\quad(\text{latched}),\qquad
          g^{n+1} = s(T_d^{n+1})\quad(\text{unlatched}),

with g^0 = 0.  ``max`` is differentiable almost everywhere (JAX passes the
cotangent to the larger argument, split 1/2-1/2 on exact ties), so gradients
flow through whichever of the history / current switch is active.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..core.numerics import safe_div, safe_pow, safe_sqrt
from ..physics.particle import particle_diameter
from ..physics.transport import R_AIR, R_UNIVERSAL, reynolds, viscosity
from .observable import cloud_intensities

__all__ = [
    "sharp_switch",
    "smooth_switch",
    "ignition_switch",
    "update_latch",
    "R_MOL",
    "R_KMOL",
    "A_RE",
    "RHO_AL",
    "PARAM_UNITS",
    "P5_EXP6",
    "BurnParams",
    "BurnSettings",
    "BURN_MODELS",
    "SCENE_MODELS",
    "OH_TEMPERATURES",
    "MASS_EXCHANGE",
    "tau_kv",
    "tau_oh",
    "reynolds_enhancement",
    "theta_prefactor",
    "j_diff",
    "j_kin",
    "j_tot",
    "number_density",
    "particle_diameter",
    "particle_mass_rate",
    "specific_burn_rate",
    "burn_rate_profiles",
]


def sharp_switch(T_d, T_ign):
    r"""Heaviside switch :math:`H(T_d - T_{ign})`: 1.0 where T_d > T_ign, else 0.0 [-]."""
    return jnp.where(jnp.asarray(T_d) > T_ign, 1.0, 0.0)


def smooth_switch(T_d, T_ign, width):
    r"""Logistic switch :math:`1/(1+\exp(-(T_d - T_{ign})/w))` [-]; sharp where w <= 0.

    ``T_d``, ``T_ign`` [K], ``width`` w [K]; all broadcast.  Grad-safe at w = 0.
    """
    w = jnp.asarray(width, dtype=float)
    dT = jnp.asarray(T_d) - T_ign
    pos = w > 0
    x = safe_div(dT, jnp.where(pos, w, 1.0))
    return jnp.where(pos, jax.nn.sigmoid(x), sharp_switch(T_d, T_ign))


def ignition_switch(T_d, T_ign, width=0.0, smooth=False):
    r"""Instantaneous switch s(T_d): :func:`smooth_switch` if ``smooth`` (static bool), else :func:`sharp_switch`."""
    if smooth:
        return smooth_switch(T_d, T_ign, width)
    return sharp_switch(T_d, T_ign)


def update_latch(g_old, T_d, T_ign, width=0.0, latch=True, smooth=False):
    r"""Pointwise ignition-progress update :math:`g_{new} = \max(g_{old}, s(T_d))` (latched)
    or :math:`s(T_d)` (unlatched) [-].

    ``g_old`` previous progress in [0, 1] (start at 0), ``T_d`` current
    particle temperature [K], ``T_ign`` [K], ``width`` [K] (smooth only),
    ``latch`` / ``smooth`` static bools.  Multiply the diffusive burn rate by
    the returned g.
    """
    s = ignition_switch(T_d, T_ign, width, smooth)
    if latch:
        return jnp.maximum(jnp.asarray(g_old), s)
    return s

R_MOL = R_UNIVERSAL  #: universal gas constant [J/(mol K)] (used with Ea2; physics.transport.R_UNIVERSAL)
R_KMOL = 1e3 * R_UNIVERSAL  #: universal gas constant [J/(kmol K)] (used with Ea1)
A_RE = 0.276  #: Reynolds-enhancement coefficient of eq. (9) [-]
RHO_AL = 2700.0  #: aluminium material density [kg/m^3]
#: reflected-shock pressure of experiment 6 (ideal shock tube, Ms = 2.31,
#: p1 = 0.103 MPa, T1 = p1/(rho1 R) = 301.5 K, gamma = 1.4) [Pa]; T5 = 937.1 K
P5_EXP6 = 2.4566e6

#: names accepted by ``BurnSettings.oh_temperature`` (the temperature of eq. 14)
OH_TEMPERATURES = ("T5", "fixed", "gas_local")
#: names accepted by ``BurnSettings.mass_exchange``
MASS_EXCHANGE = ("merge", "printed")
#: names accepted by ``BurnSettings.model``
BURN_MODELS = ("diff_kv", "diff_oh", "kin", "tot")
#: the scene/fit spelling of each (``burn.model``, ``fit.burn_model``) -> ``BurnSettings.model``
SCENE_MODELS = {"kv": "diff_kv", "oh": "diff_oh", "kin": "kin", "tot": "tot"}


#: the fittable burn parameters, in BurnParams order, with their units (the one list: fit configs, grids,
#: reports and the CLI take names and units from here)
PARAM_UNITS = {"K": "s/m^2", "c2": "s", "Ea2": "J/mol", "T_ign": "K", "Ea1": "J/kmol", "Z_hyb": "kg/(m^2 s)"}


class BurnParams(NamedTuple):
    r"""Burn-model parameters in SI (a pytree; every field is fittable).

    Defaults are Table 3 test 4 under the adopted reading (docs/physics.md).

    K     : K&V burn constant, tau_b1 = K d^2   [s/m^2]
    c2    : O&H prefactor                        [s]
    Ea2   : O&H activation energy (per mol)      [J/mol]
    T_ign : ignition temperature                 [K]
    Ea1   : kinetic activation energy (per kmol) [J/kmol]
    Z_hyb : kinetic pre-exponential factor       [kg/(m^2 s)]
    """

    K: float = 22.0e4
    c2: float = 0.0139e-3
    Ea2: float = 30.85e3
    T_ign: float = 718.0
    Ea1: float = 1.28e8
    Z_hyb: float = 3500.0


@dataclass(frozen=True)
class BurnSettings:
    r"""Static (non-differentiable) burn-model choices; hashable, pass as a jit static arg.

    model          : "diff_kv" | "diff_oh" (default, the paper's preferred) | "kin" | "tot"
    tot_tau        : burn time inside J_diff of J_tot: "kv" (paper Fig. 1) | "oh"
    theta_factor   : "one" (default) | "volume_fraction" -- f_theta of eq. (9)
    shrink         : True (default): d = d0 (m/m0)^(1/3) in tau_b1 and J_kin (d^2-law,
                     finite burnout); False: initial diameter d0 throughout
    oh_temperature : the temperature of eq. (14): "T5" (the paper's: T_fixed holds the scene's ideal
                     reflected-shock T_5) | "fixed" (T_fixed) | "gas_local" (the gas at the parcel)
    T_fixed        : temperature for oh_temperature="T5" or "fixed" [K]
    mass_exchange  : particle side of the mass exchange: "merge" (conservative, default) | "printed"
                     (eqs. 5 and 7 as printed; not energy-conserving, see diffsph.core.exchange)
    gate_kinetic   : also multiply J_kin by the ignition switch (default False)
    phi            : oxidiser volume fraction of eq. (13) (paper: 1)
    a_re           : 0.276 of eq. (9)
    latch, smooth, width : ignition switch options (see :func:`update_latch`)

    The methods are what the solver core asks of a burn model
    (:class:`diffsph.core.model.BurnProtocol`): the ignition latch, the specific burn rate and the
    intensity observables.
    """

    model: str = "diff_oh"
    tot_tau: str = "kv"
    theta_factor: str = "one"
    shrink: bool = True
    oh_temperature: str = "gas_local"
    T_fixed: float = 937.1
    mass_exchange: str = "merge"
    gate_kinetic: bool = False
    phi: float = 1.0
    a_re: float = A_RE
    latch: bool = True
    smooth: bool = False
    width: float = 0.0

    def ignition(self, g_old, T_d, T_ign):
        """Updated ignition progress (:func:`update_latch` with these options)."""
        return update_latch(g_old, T_d, T_ign, self.width, self.latch, self.smooth)

    def specific_rate(self, m, m0, d0, rho_m, T_d, T_g, Re, theta_d, g, params):
        """Specific burn rate k = -(dm/dt)/m [1/s] (:func:`specific_burn_rate` with these settings)."""
        return specific_burn_rate(m, m0, d0, rho_m, T_d, T_g, Re, theta_d, g, params, self)

    def observables(self, rate, T_d) -> dict:
        """The cloud intensities from per-parcel rates ``rate = k m`` (:mod:`diffsph.burn.observable`)."""
        return cloud_intensities(rate, T_d)


# ---------------------------------------------------------------------------
# burn times
# ---------------------------------------------------------------------------
def tau_kv(d, params, phi=1.0, phi_exponent=0.9):
    r"""K&V burn time, eq. (13): :math:`\tau_{b1} = K d^2 \phi^{-0.9}` [s].

    ``d`` [m] (current or initial diameter, see ``BurnSettings.shrink``),
    ``params.K`` [s/m^2], ``phi`` oxidiser volume fraction (paper: 1).
    Table 3 test 4, d = 40 um: 22e4 * (40e-6)^2 = 0.352 ms.
    """
    d = jnp.asarray(d)
    return params.K * d * d * jnp.asarray(phi) ** (-phi_exponent)


def tau_oh(T_gas, params, R_g=R_MOL, T_floor=1.0):
    r"""O&H burn time, eq. (14): :math:`\tau_{b2} = c_2\exp(E_{a2}/(R_g T))` [s].

    ``T_gas`` [K] (local gas temperature, or T5), ``params.c2`` [s],
    ``params.Ea2`` [J/mol], ``R_g`` [J/(mol K)].  T is floored at ``T_floor``
    to keep exp finite.  Adopted reading: 0.0139e-3 s * exp(30850/(8.314*937.1))
    = 0.730 ms at 937 K, 2.79 ms at 700 K.
    """
    T = jnp.maximum(jnp.asarray(T_gas), T_floor)
    return params.c2 * jnp.exp(params.Ea2 / (R_g * T))


# ---------------------------------------------------------------------------
# volumetric rates
# ---------------------------------------------------------------------------
def reynolds_enhancement(Re, a_re=A_RE):
    r"""Convective enhancement of eq. (9): :math:`1 + 0.276\sqrt{\mathrm{Re}}` [-]; grad-safe at Re = 0."""
    return 1.0 + a_re * safe_sqrt(Re)


def theta_prefactor(theta_d, theta_factor="one"):
    r"""f_theta of eq. (9): 1 (``"one"``) or theta_d (``"volume_fraction"``)."""
    if theta_factor == "one":
        return jnp.ones_like(jnp.asarray(theta_d, dtype=float))
    if theta_factor == "volume_fraction":
        return jnp.asarray(theta_d)
    raise ValueError(f"theta_factor must be 'one' or 'volume_fraction', got {theta_factor!r}")


def j_diff(rho_hat_d, theta_d, tau_b, Re, theta_factor="one", a_re=A_RE):
    r"""Diffusive burn rate (burning branch of eq. 9) [kg/(m^3 s)]:

    .. math:: J_{diff} = \frac{3 f_\theta\hat\rho_d}{\tau_b}(1 + 0.276\sqrt{\mathrm{Re}})

    Multiply by the ignition switch for the full eq. (9).  ``rho_hat_d``
    [kg/m^3], ``theta_d`` [-], ``tau_b`` [s] (:func:`tau_kv` or :func:`tau_oh`),
    ``Re`` [-].  Returns 0 where tau_b = 0.
    """
    f = theta_prefactor(theta_d, theta_factor)
    return safe_div(3.0 * f * jnp.asarray(rho_hat_d), tau_b) * reynolds_enhancement(Re, a_re)


def j_kin(d, n_p, T_d, params, R_g=R_KMOL, T_floor=1.0):
    r"""Kinetic burn rate, eq. (11) [kg/(m^3 s)]:

    .. math:: J_{kin} = \pi d^2 n_p Z_{hyb}\exp(-E_{a1}/(R_g T_d))

    ``d`` [m], ``n_p`` [1/m^3] (:func:`number_density`), ``T_d`` particle
    temperature [K] (floored at ``T_floor``), ``params.Ea1`` [J/kmol] with
    ``R_g`` [J/(kmol K)], ``params.Z_hyb`` [kg/(m^2 s)].
    """
    d = jnp.asarray(d)
    T = jnp.maximum(jnp.asarray(T_d), T_floor)
    return jnp.pi * d * d * n_p * params.Z_hyb * jnp.exp(-params.Ea1 / (R_g * T))


def j_tot(j_kin, j_diff):
    r"""Total burn rate, eq. (12): :math:`J_{tot} = J_kJ_d/(J_k + J_d)` [kg/(m^3 s)].

    Harmonic combination written without reciprocals, with a safe denominator:
    0 (value and finite gradient) when J_k + J_d = 0, and exactly 0 when either
    rate is 0.  Limits: J_k << J_d -> J_k; J_d << J_k -> J_d.
    """
    jk = jnp.asarray(j_kin)
    jd = jnp.asarray(j_diff)
    return safe_div(jk * jd, jk + jd)


def number_density(theta_d, d):
    r"""Particle number density :math:`n_p = 6\theta_d/(\pi d^3)` [1/m^3] (0 at d = 0)."""
    d = jnp.asarray(d)
    return safe_div(6.0 * jnp.asarray(theta_d), jnp.pi * d * d * d)


# ---------------------------------------------------------------------------
# per-particle mass rate for the stepper
# ---------------------------------------------------------------------------
def _diffusive_magnitude(m, m0, d0, T_g, Re, theta_d, params, settings, tau_name):
    """-dm/dt of the diffusive model (ungated), finite at m -> 0."""
    f = theta_prefactor(theta_d, settings.theta_factor)
    enh = reynolds_enhancement(Re, settings.a_re)
    pre = 3.0 * f * enh
    if tau_name == "kv":
        if settings.shrink:
            # m / tau = m / (K d0^2 x^(2/3) phi^-0.9) = m0 x^(1/3) / tau_kv(d0)
            x = safe_div(m, m0)
            return pre * safe_div(jnp.asarray(m0) * safe_pow(x, 1.0 / 3.0), tau_kv(d0, params, settings.phi))
        return pre * safe_div(jnp.asarray(m), tau_kv(d0, params, settings.phi))
    if tau_name == "oh":
        if settings.oh_temperature not in OH_TEMPERATURES:
            raise ValueError(f"oh_temperature must be one of {OH_TEMPERATURES}, got {settings.oh_temperature!r}")
        T = T_g if settings.oh_temperature == "gas_local" else settings.T_fixed
        return pre * jnp.asarray(m) / tau_oh(T, params)
    raise ValueError(f"unknown burn time {tau_name!r}")


def _kinetic_arrhenius(T_d, params, R_g=R_KMOL, T_floor=1.0):
    """Surface mass flux of eq. (11): Z_hyb exp(-Ea1/(R_g T_d)) [kg/(m^2 s)]."""
    return params.Z_hyb * jnp.exp(-params.Ea1 / (R_g * jnp.maximum(jnp.asarray(T_d), T_floor)))


def particle_mass_rate(m, m0, d0, rho_m, T_d, T_g, Re, theta_d, ignited, params, settings=BurnSettings()):
    r"""dm/dt [kg/s] (<= 0) of a dust (SPH) particle of current mass m.

    .. math:: \frac{dm}{dt} = -m\,\frac{J}{\hat\rho_d}

    * diffusive: :math:`-m\,g\,3f_\theta(1+0.276\sqrt{\mathrm{Re}})/\tau_b`;
      K&V with ``shrink``: :math:`\tau_{b1} = K d_0^2 x^{2/3}` (x = m/m0), so
      :math:`dm/dt = -g\,3f_\theta(1+0.276\sqrt{\mathrm{Re}})\,m_0x^{1/3}/(K d_0^2)`
      (burnout in finite time, t = tau_b1(d0)/(2(1+0.276 sqrt Re)) at constant Re);
    * kinetic: :math:`-m\,6Z_{hyb}e^{-E_{a1}/(R_gT_d)}/(\rho_m d)` with
      d = d0 x^(1/3) if ``shrink`` (= per physical particle :math:`-\pi d^2 Z e^{-E/RT}`);
    * total: harmonic combination :math:`r_kr_d/(r_k+r_d)` of the two magnitudes.

    Arguments (broadcasting arrays): ``m``, ``m0`` current / initial mass [kg]
    (any consistent unit: SPH particle mass or physical particle mass),
    ``d0`` initial diameter [m], ``rho_m`` [kg/m^3], ``T_d``, ``T_g`` [K],
    ``Re`` [-] (computed by the caller with the *current* diameter), ``theta_d``
    [-] (only used by ``theta_factor="volume_fraction"``), ``ignited`` switch /
    latch value g in [0, 1] (:func:`update_latch`),
    ``params`` :class:`BurnParams`, ``settings`` :class:`BurnSettings` (static).
    Finite with finite gradients at m = 0, Re = 0, and on both sides of T_ign.
    """
    g = jnp.asarray(ignited)
    model = settings.model
    if model not in BURN_MODELS:
        raise ValueError(f"burn model must be one of {BURN_MODELS}, got {model!r}")

    def diff(tau_name):
        return g * _diffusive_magnitude(m, m0, d0, T_g, Re, theta_d, params, settings, tau_name)

    def kin():
        six_flux = 6.0 * _kinetic_arrhenius(T_d, params)
        if settings.shrink:
            # m / d = m0 x / (d0 x^(1/3)) = m0 x^(2/3) / d0
            x = safe_div(m, m0)
            r = six_flux * safe_div(jnp.asarray(m0) * safe_pow(x, 2.0 / 3.0), rho_m * jnp.asarray(d0))
        else:
            r = six_flux * safe_div(jnp.asarray(m), rho_m * jnp.asarray(d0))
        return g * r if settings.gate_kinetic else r

    if model == "diff_kv":
        r = diff("kv")
    elif model == "diff_oh":
        r = diff("oh")
    elif model == "kin":
        r = kin()
    else:  # "tot"
        r = j_tot(kin(), diff(settings.tot_tau))
    return -r


def specific_burn_rate(m, m0, d0, rho_m, T_d, T_g, Re, theta_d, ignited, params, settings=BurnSettings()):
    r"""Specific burn rate :math:`J/\hat\rho_d = -(dm/dt)/m` [1/s] (0 where m = 0).

    Same arguments as :func:`particle_mass_rate`.  With the d^2-law this
    grows without bound as m -> 0; prefer :func:`particle_mass_rate`.
    """
    dmdt = particle_mass_rate(m, m0, d0, rho_m, T_d, T_g, Re, theta_d, ignited, params, settings)
    return safe_div(-dmdt, m)


# ---------------------------------------------------------------------------
# Fig. 1
# ---------------------------------------------------------------------------
def burn_rate_profiles(
    T,
    params=BurnParams(),
    dv=400.0,
    p=P5_EXP6,
    d=40e-6,
    theta_d=1e-3,
    rho_m=RHO_AL,
    viscosity_law="chapman_enskog",
    theta_factor="one",
    R_gas=R_AIR,
    gate=False,
    a_re=A_RE,
):
    r"""Burn-rate curves of Fig. 1 against temperature [kg/(m^3 s)].

    Gas state assumed: air at pressure ``p`` (default p5 of experiment 6,
    2.457 MPa, ideal reflected shock) with gas temperature = particle
    temperature = T, :math:`\rho_g = p/(R T)`, mu from ``viscosity_law``,
    :math:`\theta_g = 1-\theta_d`; slip ``dv`` = 400 m/s; d = 40 um,
    theta_d = 1e-3, rho_m = 2700 kg/m^3 (so rho_hat_d = 2.7 kg/m^3,
    :math:`\pi d^2 n_p = 6\theta_d/d = 150` 1/m).  ``gate=True`` applies the
    sharp switch T > T_ign to the diffusive rates (as the paper does in the
    simulations); the default shows the ungated curves.

    Returns a dict of arrays shaped like ``T``: ``Re``, ``mu``, ``rho_g``,
    ``tau_kv``, ``tau_oh``, ``J_diff_kv``, ``J_diff_oh``, ``J_kin``,
    ``J_tot`` (J_tot combines J_kin with J_diff(K&V), as in Fig. 1).
    """
    T = jnp.asarray(T, dtype=float)
    rho_g = p / (R_gas * T)
    mu = viscosity(T, viscosity_law)
    Re = reynolds(rho_g, 1.0 - theta_d, d, dv, mu)
    rho_hat_d = theta_d * rho_m
    t1 = tau_kv(d, params) * jnp.ones_like(T)
    t2 = tau_oh(T, params)
    s = jnp.where(T > params.T_ign, 1.0, 0.0) if gate else 1.0
    jd_kv = s * j_diff(rho_hat_d, theta_d, t1, Re, theta_factor, a_re)
    jd_oh = s * j_diff(rho_hat_d, theta_d, t2, Re, theta_factor, a_re)
    jk = j_kin(d, number_density(theta_d, d), T, params)
    return {
        "Re": Re,
        "mu": mu,
        "rho_g": rho_g,
        "tau_kv": t1,
        "tau_oh": t2,
        "J_diff_kv": jd_kv,
        "J_diff_oh": jd_oh,
        "J_kin": jk,
        "J_tot": j_tot(jk, jd_kv),
    }
