"""Static structure of a run (hashable; passed to ``jax.jit`` as a static argument).

Everything here is *structure*: counts, stencil width, which physics is on, fixed time step,
physical constants that are not fitted. Differentiable quantities (burn parameters) live in a
separate pytree passed to :func:`diffsph.integrator.simulate`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional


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

    @property
    def cv(self) -> float:
        return self.R / (self.gamma - 1.0)


@dataclass(frozen=True)
class DustModel:
    """The particle ("dust") phase and which coupling terms are on (static structure)."""

    d0: float  # initial particle diameter [m]
    rho_mat: float  # material density [kg/m^3]
    c_d: float  # specific heat [J/(kg K)]
    window: int  # gas particles per cloud-particle window
    K_d: int  # cloud-cloud stencil half-width
    eta_d: float  # cloud smoothing length factor
    drag: str  # drag law name or "off"
    drag_constant: float  # K for drag = "constant" [kg/(m^3 s)]
    heat: str  # Nusselt law or "off"
    viscosity: str
    prandtl: float
    radiation: bool
    emissivity: float
    collision: bool
    collision_law: str
    collision_ps: float
    collision_a: float
    drag_heating: str  # gas | split
    heat_release: float = 0.0  # [J/kg] released to the gas per kg burnt (0: the paper's equations)
    packing: bool = False  # hard-contact packing constraint (physics.packing)
    packing_fraction: float = 0.55


@dataclass(frozen=True)
class Model:
    gas: GasModel
    bc: str  # wall | periodic
    x_min: float
    x_max: float
    dt: float
    n_sub: int  # steps per record
    n_rec: int  # records per snapshot
    n_snap: int  # snapshots
    cfl_limit: float
    sensors: tuple  # sensor positions [m]
    dust: Optional[DustModel] = None
    burn: Optional[object] = None  # diffsph.burn.rates.BurnSettings (static burn choices) or None
    remat: str = "step"
    contact_index: int = -1  # last driver particle: its right face is the contact surface

    @property
    def n_steps(self) -> int:
        return self.n_sub * self.n_rec * self.n_snap

    @property
    def t_end(self) -> float:
        return self.dt * self.n_steps
