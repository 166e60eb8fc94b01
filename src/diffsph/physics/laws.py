r"""The gas-parcel laws of one run, chosen by name: what the solver core's exchange step is given.

:class:`ParcelLaws` is a frozen dataclass of law names and constants (hashable, compared by value, so
it can sit in the static :class:`~diffsph.core.model.DustModel` under ``jax.jit``). Its methods evaluate
the laws of the registries in this package; the core calls them without importing any law
(:class:`~diffsph.core.model.ParcelLawsProtocol`).

Per parcel j with the gas state interpolated at it (``ga``: material density rho, void fraction
theta, velocity v, temperature T), diameter d = d0 (m/m0)^(1/3) (:mod:`.particle`):

- viscosity mu(T) (``viscosity``: :data:`.transport.VISCOSITY_LAWS`) and Re = rho theta d |v - v_d| / mu
  (eq. 10);
- drag rate r_s [1/s] (``drag``: :data:`.drag.DRAG_LAWS`, ``"off"`` gives 0), the momentum relaxation
  rate of the parcel: dv_d/dt = r_s (v - v_d);
- convective heat rate r_T [1/s] (``heat``: :data:`.heat.HEAT_LAWS`, ``"off"`` gives 0) with the gas
  conductivity k from the same viscosity (``conductivity``: ``"prandtl"``, k = c_p mu / Pr, or
  ``"eucken"``, k = mu (c_p + 5R/4), :data:`.transport.CONDUCTIVITY_LAWS`): dT_d/dt = r_T (T - T_d),
  r_T = 6 k Nu / (rho_mat c d^2) with the particle heat capacity c = c(T_d);
- radiation (eqs. 2-3, linearised exactly): eps sigma (T^4 - T_d^4) = eps sigma (T + T_d)(T^2 + T_d^2)
  (T - T_d), so r_R = 6 eps sigma (T + T_d)(T^2 + T_d^2) / (rho_mat c d);
- the particle material's specific energy e(T) [J/kg], its heat capacity c(T) = de/dT and the inverse
  T(e) (``thermo``: :data:`.thermo.THERMO_LAWS`; ``"constant"``: e = c_d T; ``"aluminium"``:
  NIST-JANAF c_p(T) with the latent heat of melting on a plateau of width ``melt_width``), so the
  exchange step moves energy and takes the temperature from it (:meth:`ParcelLaws.add_heat`);
- the particle pressure of the collision term, eq. (8) (``collision_law``:
  :data:`.collision.COLLISION_LAWS`);
- the hard-contact packing constraint (:func:`.packing.pack`).
"""
from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp

from ..core.numerics import safe_div
from . import drag as dragmod
from . import heat as heatmod
from . import packing as packmod
from . import thermo as thermomod
from . import transport
from .collision import CollisionParams, collision_pressure
from .particle import particle_diameter
from .radiation import STEFAN_BOLTZMANN

__all__ = ["ParcelLaws"]


@dataclass(frozen=True)
class ParcelLaws:
    """Law names and constants of the gas-parcel coupling (the ``[coupling]`` section of a scene, whose
    schema holds their defaults: :data:`diffsph.scenes.schema.SCHEMA`)."""

    drag: str  # drag law (physics.drag registry) or "off"
    drag_constant: float  # K for drag = "constant" [kg/(m^3 s)]
    heat: str  # Nusselt law (physics.heat registry) or "off"
    viscosity: str  # gas viscosity law (physics.transport registry)
    prandtl: float  # gas Prandtl number [-]
    radiation: bool  # radiative exchange, eqs. (2)-(3)
    emissivity: float  # particle emissivity [-]
    collision: bool  # the collision term of eq. (8)
    collision_law: str  # particle-pressure law (physics.collision registry)
    collision_ps: float  # collision pressure scale P_s [Pa]
    collision_a: float  # collision sound speed a_c [m/s]
    packing: bool  # hard-contact packing constraint (physics.packing)
    packing_fraction: float  # packing fraction at which parcels touch [-]
    thermo: str = "constant"  # particle e(T) law (physics.thermo registry)
    c_d: float = 900.0  # heat capacity of thermo = "constant" [J/(kg K)]
    melt_width: float = 2.0  # melting plateau of thermo = "aluminium" [K]
    conductivity: str = "prandtl"  # gas conductivity from mu: "prandtl" | "eucken"
    collision_slip: float = 1.0  # C_s of collision_law = "slip" [-]

    # -- particle thermophysics (physics.thermo) --------------------------------------------------
    def enthalpy(self, T):
        """Specific energy of the particle material e(T) [J/kg] (``thermo``)."""
        return thermomod.energy(T, self.thermo, self.c_d, self.melt_width)

    def heat_capacity(self, T):
        """c(T) = de/dT [J/(kg K)] (``thermo``; on the melting plateau ~L/w)."""
        return thermomod.heat_capacity(T, self.thermo, self.c_d, self.melt_width)

    def temperature(self, e):
        """T(e) [K], the inverse of :meth:`enthalpy` (``thermo``)."""
        return thermomod.temperature(e, self.thermo, self.c_d, self.melt_width)

    def add_heat(self, T, q):
        """Temperature after adding the specific energy q [J/kg] at temperature T:
        T + q/c_d (``"constant"``, as written), T(e(T) + q) otherwise."""
        if self.thermo == "constant":
            return T + q / self.c_d
        return self.temperature(self.enthalpy(T) + q)

    # -- exchange rates -----------------------------------------------------------------------------
    def relaxation_rates(self, m, m0, v_d, T_d, ga, rho_hat_d, dust, gas):
        """(r_s [1/s], r_T [1/s], Re [-], d [m]) per parcel (module docstring).

        ``m``, ``m0``, ``v_d``, ``T_d`` parcel mass, initial mass, velocity, temperature (M,); ``ga`` the
        gas at the parcels; ``rho_hat_d`` cloud bulk density (M,) [kg/m^3]; ``dust`` the DustModel (d0,
        rho_mat); ``gas`` the GasModel (gamma, cv, R)."""
        dia = particle_diameter(m, m0, dust.d0)
        mu = transport.viscosity(ga.T, self.viscosity)
        Re = transport.reynolds(ga.rho, ga.theta, dia, jnp.abs(ga.v - v_d), mu)
        if self.drag == "off":
            r_s = jnp.zeros_like(m)
        else:
            r_s = dragmod.drag_rate(self.drag, Re, mu, dia, dust.rho_mat, rho_hat_d,
                                    dragmod.DragParams(K=self.drag_constant))
        if self.heat == "off":
            r_T = jnp.zeros_like(m)
        else:
            cp = gas.gamma * gas.cv
            if self.conductivity == "eucken":
                k = transport.k_eucken(ga.T, mu, cp=cp, R=gas.R)
                Pr = transport.prandtl(mu, k, cp=cp)
            else:
                k = transport.k_from_prandtl(ga.T, mu, cp=cp, Pr=self.prandtl)
                Pr = self.prandtl
            Nu = heatmod.nusselt(Re, Pr, self.heat) if self.heat != "constant" else None
            r_T = heatmod.thermal_rate(self.heat, dia, dust.rho_mat, self.heat_capacity(T_d), k, Nu, rho_hat_d)
        return r_s, r_T, Re, dia

    def radiation_rate(self, T_g, T_d, dia, rho_mat, c_d):
        """r_R = 6 eps sigma (T_g + T_d)(T_g^2 + T_d^2) / (rho_mat c_d d) [1/s] (0 at d = 0)."""
        return safe_div(6.0 * self.emissivity * STEFAN_BOLTZMANN * (T_g + T_d) * (T_g * T_g + T_d * T_d),
                        rho_mat * c_d * dia)

    def collision_pressure(self, theta_d, rho_mat, slip):
        """P_c of eq. (8) [Pa] by ``collision_law`` from the parcels' volume fraction theta_d and (the
        ``"slip"`` law) their slip |v_g - v_d| [m/s]."""
        params = CollisionParams(P_s=self.collision_ps, a_c=self.collision_a, C_s=self.collision_slip)
        return collision_pressure(theta_d, self.collision_law, rho_mat, params, slip=slip)

    def pack(self, x, v, v_new, m, rho_mat, dt, walls):
        """The packing constraint after the explicit step: ``(v, heat, x, ok)`` (:func:`.packing.pack`)."""
        return packmod.pack(x, v, v_new, m, rho_mat, self.packing_fraction, dt, *walls)
