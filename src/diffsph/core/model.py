"""Static structure of a run (hashable; passed to ``jax.jit`` as a static argument).

Everything here is *structure*: counts, stencil width, which physics is on, the time-step rule,
physical constants that are not fitted. Differentiable quantities (burn parameters) live in a
separate pytree passed to :func:`diffsph.core.integrator.simulate`.

The physics a two-phase step uses is *passed in* through two static objects, so the core never
imports a physics law or a burn model:

- ``DustModel.laws``: the pointwise gas-parcel laws (drag, heat transfer, viscosity, radiation,
  collisions, packing) and the particle material's thermophysics (e(T), c(T), T(e)), an object with the methods of :class:`ParcelLawsProtocol`; the scenes layer
  builds a :class:`diffsph.physics.laws.ParcelLaws` from the config;
- ``Model.burn``: the burn model, an object with the methods of :class:`BurnProtocol`
  (:class:`diffsph.burn.rates.BurnSettings`), or None for an inert run.

Both are frozen dataclasses of names and numbers: hashable and compared by value, so two runs with the
same settings share their compiled code.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol


@dataclass(frozen=True)
class GasModel:
    gamma: float
    R: float
    kernel: str
    eta: float
    K: int  # stencil half-width
    alpha: float
    beta: float
    alpha_u: float
    av_switch: bool
    scheme: str = "gsph"  # gsph (Riemann-solver SPH) | av (artificial viscosity + conduction)
    second_order: bool = True
    limiter: str = "vanleer"  # gsph MUSCL slope limiter (core.gas.gsph.LIMITERS)
    predictor: str = "lagged"  # gsph mid-point predictor (core.gas.scheme.PREDICTORS)

    @property
    def cv(self) -> float:
        return self.R / (self.gamma - 1.0)


class ParcelLawsProtocol(Protocol):
    """What the exchange step asks of the gas-parcel laws (implemented by ``physics.laws.ParcelLaws``)."""

    collision: bool  # the collision term of eq. (8) is on
    radiation: bool  # radiative exchange, eqs. (2)-(3), is on
    packing: bool  # the hard-contact packing constraint is on

    def relaxation_rates(self, m, m0, v_d, T_d, ga, rho_hat_d, dust, gas):
        """(drag rate r_s [1/s], convective heat rate r_T [1/s], Re [-], diameter [m]) per parcel."""

    def radiation_rate(self, T_g, T_d, dia, rho_mat, c_d):
        """Linearised radiative relaxation rate r_R [1/s] per parcel (``c_d``: its heat capacity)."""

    def enthalpy(self, T):
        """Specific energy of the particle material e(T) [J/kg]."""

    def heat_capacity(self, T):
        """de/dT [J/(kg K)]."""

    def temperature(self, e):
        """T(e) [K], the inverse of ``enthalpy``."""

    def add_heat(self, T, q):
        """Temperature after adding the specific energy q [J/kg] at temperature T [K]."""

    def collision_pressure(self, theta_d, rho_mat, slip):
        """Particle pressure P_c of eq. (8) [Pa] (``slip``: |v_g - v_d| at the parcels [m/s])."""

    def pack(self, x, v, v_new, m, rho_mat, dt, walls):
        """(v, heat, x, ok) after the packing constraint."""


class BurnProtocol(Protocol):
    """What the exchange step and the diagnostics ask of a burn model (``burn.rates.BurnSettings``)."""

    def ignition(self, g_old, T_d, T_ign):
        """Updated ignition progress g in [0, 1] (the latch)."""

    def specific_rate(self, m, m0, d0, rho_m, T_d, T_g, Re, theta_d, g, params):
        """Specific burn rate k = -(dm/dt)/m [1/s]."""

    def observables(self, rate, T_d) -> dict:
        """The cloud intensities of the records (``burn_rate``, ``burn_rate_rad``) from per-parcel rates."""


@dataclass(frozen=True)
class DustModel:
    """The particle ("dust") phase: its static structure and the laws that couple it to the gas."""

    d0: float  # initial particle diameter [m]
    rho_mat: float  # material density [kg/m^3]
    window: int  # gas particles per cloud-particle window
    K_d: int  # cloud-cloud stencil half-width
    eta_d: float  # cloud smoothing length factor
    laws: object  # the gas-parcel laws (ParcelLawsProtocol; physics.laws.ParcelLaws)
    drag_heating: str = "gas"  # gas | split
    heat_release: float = 0.0  # [J/kg] released to the gas per kg burnt (0: the paper's equations)
    self_order: str = "index"  # cloud density at the mid-point: index order | sorted positions (cloud._cloud_self)
    density: str = "parcels"  # the cloud's density at a parcel: parcels (cloud-cloud kernel) | gas (cloud.py)


@dataclass(frozen=True)
class Model:
    """The static structure of a run.

    Time grid: records every ``dt * n_sub`` [s], ``n_rec`` records per snapshot, ``n_snap`` snapshots, so
    ``t_end = dt * n_sub * n_rec * n_snap``. ``dt_mode`` says how the steps are chosen
    (:mod:`diffsph.core.integrator`):

    - ``"fixed"``: ``n_sub`` steps of ``dt`` per record (the reference; reverse-mode differentiable);
    - ``"adaptive"``: each step from the flow, dt = min(dt_aim * cfl / rate, dt) with ``rate`` the largest
      signal rate of the previous step (``Memory.rate``), redone with a smaller step if its measured Courant
      number passes ``cfl``; records are interpolated linearly in time between the two steps around each
      record time, the run lands on ``t_end`` exactly. ``dt`` is then the largest step allowed.
    """

    gas: GasModel
    bc: str  # wall | periodic
    x_min: float
    x_max: float
    dt: float  # fixed: the step [s]; adaptive: the largest step [s]
    n_sub: int  # fixed: steps per record; adaptive: record interval / dt
    n_rec: int  # records per snapshot
    n_snap: int  # snapshots
    cfl_limit: float
    sensors: tuple  # sensor positions [m]
    dust: Optional[DustModel] = None
    burn: Optional[object] = None  # the burn model (BurnProtocol; burn.rates.BurnSettings) or None
    remat: str = "step"
    contact_index: int = -1  # last driver particle: its right face is the contact surface
    parcel_records: bool = False  # record every parcel's x, T (and burn rate) at every record
    dt_mode: str = "fixed"  # fixed | adaptive
    cfl: float = 0.0  # adaptive: no accepted step has a measured Courant number above it
    dt_aim: float = 0.95  # adaptive: the step aims at dt_aim * cfl from the last step's signal rate
    cfl_low: float = 0.8  # adaptive: a step measured below cfl_low * cfl is redone with dt from its own rate

    @property
    def t_rec(self) -> float:
        """Record interval [s]."""
        return self.dt * self.n_sub

    @property
    def n_steps(self) -> int:
        """Steps of a fixed-step run (adaptive: the fewest a run can take)."""
        return self.n_sub * self.n_rec * self.n_snap

    @property
    def t_end(self) -> float:
        return self.dt * self.n_steps
