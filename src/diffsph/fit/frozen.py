r"""``frozen`` fidelity: the burn equations integrated along the particle histories of one inert run.

One inert two-phase run per experiment (the burn model switched off) is recorded every ``n_sub``
steps (``history_dt``, default 5 us) with, for every cloud parcel (ordered by its identity ``pid``,
since the cloud is re-sorted along x each step):

* ``Td``  particle temperature [K] (drives the ignition switch),
* ``Tg``  gas temperature interpolated at the parcel [K] (O&H burn time, eq. 14),
* ``Re``  particle Reynolds number with the initial diameter d0 [-] (eq. 9's enhancement),
* ``theta_d`` cloud volume fraction at the parcel [-] (only for ``theta_factor="volume_fraction"``).

The burn ODE of each parcel is then integrated along those histories with ``lax.scan``:

.. math:: \frac{dm}{dt} = -m\,k(T_d, T_g, \mathrm{Re}\,x^{1/3}, g; \theta),\qquad x = m/m_0,
          \qquad g_{n+1} = \max(g_n, s(T_{d,n+1}))

(:func:`diffsph.burn.rates.specific_burn_rate`, the latched or smooth switch of
:mod:`diffsph.burn.ignition`; the Reynolds number follows the shrinking diameter as in the
coupled stepper).  One interval uses an exponential Heun step,
``m_{n+1} = m_n exp(-(k_n + k*_{n+1}) dt/2)`` with the predictor ``k*`` at the end-point inputs and
the predicted mass, so the mass stays in ``[0, m_0]`` and the scheme is second order; a parcel below
1e-15 of its initial mass counts as burnt out (m = 0; its exponential tail would otherwise reach the
subnormal range, where forward-mode tangents overflow).  The model
intensity is the cloud's total burn rate ``sum_j m_j k_j`` on the record grid (``burn_rate``;
``burn_rate_rad`` weights it by ``(T_d/1000 K)^4``), the same definitions as the simulator's
records (:mod:`diffsph.burn.observable`).

What it neglects: the burn's feedback on the flow and on the particles (mass moved to the gas,
smaller particles heating and accelerating faster).  ``coupled`` mode (:mod:`diffsph.fit.experiment`, its coupled section)
keeps it; the difference between the two on the same data is reported by the driver.

The histories come from :mod:`.history`.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from ..base.errors import ConfigError
from ..burn.observable import OBSERVABLES, parcel_intensity
from ..burn.rates import specific_burn_rate
from ..core.numerics import safe_div, safe_pow

__all__ = ["frozen_parcels", "frozen_rates", "frozen_curve_fn", "OBSERVABLES"]


# ----------------------------------------------------------------------------
# burn ODE along the histories
# ----------------------------------------------------------------------------

def frozen_parcels(hist_arrays, params, settings, d0, rho_m, dt_rec):
    """Per-parcel burn rates and masses along frozen histories (traceable).

    ``hist_arrays`` = ((Td, Tg, Re, theta_d) each (n, M), m0 (M,)); ``params`` a
    :class:`~diffsph.burn.rates.BurnParams` (leaves may be traced), ``settings`` its static
    :class:`~diffsph.burn.rates.BurnSettings`.  Returns ``(rate (n, M) = -dm/dt, m (n, M))``; the
    parcels start unburnt (m = m0, g = 0 before the first record).
    """
    (Td, Tg, Re, thd), m0 = hist_arrays
    bs = settings

    def switch(g_old, T):
        return bs.ignition(g_old, T, params.T_ign)  # the simulator's own latch

    def k_of(m, g, T_d, T_g, Re0, th0):
        x = safe_div(m, m0)
        return specific_burn_rate(m, m0, d0, rho_m, T_d, T_g, Re0 * safe_pow(x, 1.0 / 3.0), th0 * x, g, params, bs)

    g0 = switch(jnp.zeros_like(m0), Td[0])
    k0 = k_of(m0, g0, Td[0], Tg[0], Re[0], thd[0])

    def body(carry, inp):
        m, g, k = carry
        g1 = switch(g, inp[0])
        k_pred = k_of(m * jnp.exp(-k * dt_rec), g1, *inp)
        m1 = m * jnp.exp(-0.5 * (k + k_pred) * dt_rec)
        # a parcel below 1e-15 of its mass has burnt out: set it to 0 (exactly handled by the rate
        # laws) instead of letting it decay through the subnormal range, where the tangents overflow
        m1 = jnp.where(m1 > 1e-15 * m0, m1, 0.0)
        k1 = k_of(m1, g1, *inp)
        return (m1, g1, k1), (m1 * k1, m1)

    _, (R, M) = jax.lax.scan(body, (m0, g0, k0), (Td[1:], Tg[1:], Re[1:], thd[1:]))
    return jnp.concatenate([(m0 * k0)[None], R]), jnp.concatenate([m0[None], M])


def frozen_rates(hist_arrays, params, settings, d0, rho_m, dt_rec, observable="burn_rate"):
    """``(intensity (n,), burnt mass fraction (n,))`` on the record grid: the cloud's total burn
    rate (``burn_rate``) or its (T_d/1000 K)^4-weighted sum (``burn_rate_rad``)."""
    R, M = frozen_parcels(hist_arrays, params, settings, d0, rho_m, dt_rec)
    R = parcel_intensity(R, hist_arrays[0][0], observable)
    m0 = hist_arrays[1]
    return jnp.sum(R, axis=1), 1.0 - jnp.sum(M, axis=1) / jnp.sum(m0)


def frozen_curve_fn(settings, d0, rho_m, dt_rec, observable="burn_rate"):
    """``(params, hist_arrays) -> intensity on the record grid`` (jit/vmap/jacfwd-able)."""
    if observable not in OBSERVABLES:
        raise ConfigError(f"observable must be one of {', '.join(OBSERVABLES)}, got {observable!r}")

    def f(params, hist_arrays):
        return frozen_rates(hist_arrays, params, settings, d0, rho_m, dt_rec, observable)[0]

    return f
