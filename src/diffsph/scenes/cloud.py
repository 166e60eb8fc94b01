"""The particle cloud of a tube scene, from its config: placement, the window width, the static
:class:`~diffsph.core.model.DustModel` with its gas-parcel laws, and the burn model and parameters.

This is where the ``[cloud]``, ``[coupling]`` and ``[burn]`` sections become typed objects: the core
gets a :class:`~diffsph.physics.laws.ParcelLaws` and a :class:`~diffsph.burn.rates.BurnSettings`
(static, passed in through the model) and a :class:`~diffsph.burn.rates.BurnParams` pytree (the
differentiable parameters), and never sees the dicts.
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..base.errors import ConfigError
from ..burn.presets import preset
from ..burn.rates import SCENE_MODELS, BurnParams, BurnSettings
from ..core.kernels import get_kernel
from ..core.model import DustModel
from ..core.state import Dust
from ..exact.shocktube import ideal_shock_tube
from ..physics.laws import ParcelLaws

__all__ = ["auto_window", "init_cloud", "dust_model", "parcel_laws", "burn_settings", "burn_params"]


def auto_window(x_gas: np.ndarray, eta: float, support: float, x0: float, x1: float) -> int:
    """Window width from the gas lattice under the cloud: the kernel reach (support * eta spacing)
    on both sides, doubled for the compression of a reflected shock (density x ~7)."""
    dx = np.diff(x_gas)
    sel = (x_gas[:-1] >= x0 - 0.05) & (x_gas[:-1] <= x1 + 0.05)
    spacing = dx[sel] if sel.any() else dx
    reach = support * eta * np.max(spacing) / np.min(spacing)
    return int(2 * np.ceil(reach) + 2) * 2


def parcel_laws(cfg) -> ParcelLaws:
    """The ``[coupling]`` section (and the particle material's thermophysics of ``[cloud]``) as the
    gas-parcel laws the exchange step is given."""
    cp, c = cfg["coupling"], cfg["cloud"]
    return ParcelLaws(drag=cp["drag"], drag_constant=cp["drag_constant"], heat=cp["heat"], viscosity=cp["viscosity"],
                      prandtl=cp["prandtl"], radiation=cp["radiation"], emissivity=cp["emissivity"],
                      collision=cp["collision"], collision_law=cp["collision_law"], collision_ps=cp["collision_ps"],
                      collision_a=cp["collision_a"], packing=cp["packing"], packing_fraction=cp["packing_fraction"],
                      thermo=c["thermo"], c_d=c["c_d"], melt_width=c["melt_width"], conductivity=cp["conductivity"],
                      collision_slip=cp["collision_slip"])


def dust_model(cfg, window) -> DustModel:
    c, n, b = cfg["cloud"], cfg["numerics"], cfg["burn"]
    return DustModel(d0=c["diameter"], rho_mat=c["rho_material"], window=window, K_d=n["cloud_stencil"],
                     eta_d=n["cloud_eta"], laws=parcel_laws(cfg), drag_heating=cfg["coupling"]["drag_heating"],
                     heat_release=b["heat_release"], self_order=n["cloud_order"],
                     density=n["cloud_density"])


def oh_temperature(cfg) -> float:
    """The temperature of eq. (14) for ``burn.oh_temperature`` "T5" (T_5 of the ideal shock tube of the
    scene's driver and driven states, :func:`diffsph.exact.shocktube.ideal_shock_tube`) or "fixed"
    (``burn.oh_T_fixed``) [K]; "gas_local", and a model without eq. (14), return ``oh_T_fixed`` (unused)."""
    b = cfg["burn"]
    L, R, g = cfg["left"], cfg["right"], cfg["gas"]
    is_tube = cfg["scene"]["kind"] == "tube" and L["p"] > R["p"]
    if b["oh_temperature"] != "T5" or (b["model"] != "oh" and not is_tube):
        return b["oh_T_fixed"]
    if not is_tube:
        raise ConfigError("burn.oh_temperature = 'T5' needs a shock tube (scene.kind = 'tube', left.p > right.p) for "
                          "the reflected-shock temperature; use 'fixed' with burn.oh_T_fixed, or 'gas_local'")
    return float(ideal_shock_tube(L["p"], L["rho"], R["p"], R["rho"], g["gamma"], g["R"]).T5)


def burn_settings(cfg) -> BurnSettings | None:
    """The static burn model of the ``[burn]`` section (None for ``burn.model = "none"``)."""
    b = cfg["burn"]
    if b["model"] == "none":
        return None
    return BurnSettings(model=SCENE_MODELS[b["model"]], theta_factor=b["theta_factor"],
                        shrink=b["kv_diameter"] == "current", oh_temperature=b["oh_temperature"],
                        T_fixed=oh_temperature(cfg), mass_exchange=b["mass_exchange"],
                        phi=b["phi"], latch=b["latch"], smooth=b["ignition"] == "smooth",
                        width=b["width"] if b["ignition"] == "smooth" else 0.0)


def burn_params(cfg, dtype) -> BurnParams:
    """The burn parameters of the ``[burn]`` section (a Table 3 preset, or its explicit values) as a
    pytree of ``dtype`` scalars."""
    b = cfg["burn"]
    if b["preset"]:
        params = preset(b["preset"])
    else:
        params = BurnParams(**{name: b[name] for name in BurnParams._fields})
    return jax.tree.map(lambda a: jnp.asarray(a, dtype), params)


def init_cloud(cfg, x_gas, rho_gas, u_gas, model, dtype):
    """Place the cloud: M particles at cell centres of [x0, x1], m_j = theta_d rho_mat dx, at rest
    at the local gas temperature (or cloud.T0). Returns (dust, theta_g at the gas, model, params)."""
    c, n = cfg["cloud"], cfg["numerics"]
    M = n["cloud_particles"]
    dx = (c["x1"] - c["x0"]) / M
    xd = c["x0"] + (np.arange(M) + 0.5) * dx
    md = np.full(M, c["theta_d"] * c["rho_material"] * dx)
    T_gas = np.interp(xd, x_gas, u_gas) / model.gas.cv
    Td = np.full(M, c["T0"]) if c["T0"] > 0 else T_gas
    ker = get_kernel(n["kernel"])
    W = n["window"] or auto_window(x_gas, model.gas.eta, ker.support, c["x0"], c["x1"])
    W = min(W, len(x_gas))
    burn = burn_settings(cfg)
    params = None if burn is None else burn_params(cfg, dtype)
    model = dataclasses.replace(model, dust=dust_model(cfg, W), burn=burn)
    cast = lambda a: jnp.asarray(a, dtype)
    dust = Dust(cast(xd), cast(np.full(M, c["u0"])), cast(Td), cast(md), cast(md), cast(np.zeros(M)),
                jnp.arange(M, dtype=jnp.int32))
    # initial void fraction at the gas particles from the same kernel the run uses
    vol = md / c["rho_material"]
    V = np.concatenate([[x_gas[1] - x_gas[0]], 0.5 * (x_gas[2:] - x_gas[:-2]), [x_gas[-1] - x_gas[-2]]])
    h = model.gas.eta * V
    theta_d = np.zeros_like(x_gas)
    for j in range(M):
        sel = np.abs(x_gas - xd[j]) < ker.support * h
        theta_d[sel] += vol[j] * np.asarray(ker.w(x_gas[sel] - xd[j], h[sel]))
    if np.any(theta_d >= 1):
        raise ConfigError("cloud.theta_d is so large that the gas void fraction reaches zero")
    return dust, 1.0 - theta_d, model, params
