"""The burn-pulse toy the fitting-library tests share: a smooth ignition step at the time the gas
heats a particle to T_ign (Newtonian heating, time constant TAU_H), then an exponential burn-out with
time constant tau. theta = (T_ign [K], tau [s])."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from diffsph.fit.transforms import ParamSpace, ParamSpec

T_GAS, T_0, TAU_H, W = 1500.0, 300.0, 0.5e-3, 0.05e-3
T = np.linspace(0.0, 4e-3, 200)
TRUTH = np.array([718.0, 0.8e-3])
SCALE = 3.7
SPACE = ParamSpace([ParamSpec("T_ign", 900.0, 400.0, 1400.0),
                    ParamSpec("tau", 2e-3, 1e-5, 1e-1, "log")])


def pulse(theta):
    """Model curve on T for theta = (T_ign, tau): sigmoid ignition times exponential burn-out."""
    td = -TAU_H * jnp.log((T_GAS - theta[0]) / (T_GAS - T_0))
    x = T - td
    return jax.nn.sigmoid(x / W) * jnp.exp(-x / theta[1])
