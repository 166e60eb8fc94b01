"""The jitted evaluators of a residual function (residual, Jacobian, value and gradient), compiled once
per residual function and reused by every call of :func:`~diffsph.fit.optimize.minimize`,
:func:`~diffsph.fit.uncertainty.fit_uncertainty` and the profile likelihood.

Module state, documented: :data:`_PROBLEMS` maps a residual function (weakly: the entry dies with the
function) and the evaluation settings to its :class:`_Problem`, so a fit's stages, its uncertainty and
its profile share one compilation. A residual function that cannot be weakly referenced is not cached.
"""
from __future__ import annotations

import weakref

import jax
import jax.numpy as jnp

__all__ = ["evaluators", "batch_map", "BATCHES"]


#: how a batch of points is evaluated (:func:`batch_map`)
BATCHES = ("vmap", "map")


def batch_map(fn, Z, batch: str):
    """``fn`` at each row of ``Z``, stacked: ``"vmap"`` (one vectorised program) or ``"map"`` (``lax.map``: one
    compiled evaluation, looped -- faster than ``vmap`` for coupled SPH runs on CPU,
    :data:`diffsph.fit.problem.FD_BATCH`)."""
    if batch == "vmap":
        return jax.vmap(fn)(Z)
    if batch == "map":
        return jax.lax.map(fn, Z)
    raise ValueError(f"batch must be one of {BATCHES}, got {batch!r}")


class _Problem:
    def __init__(self, residual_fn, has_aux, jac, with_args, weak=False):
        # the cache below is keyed weakly by residual_fn: do not keep it alive
        ref = weakref.ref(residual_fn) if weak else (lambda: residual_fn)

        def f(z, args):
            fn = ref()
            if fn is None:  # pragma: no cover - only if called after the fn died
                raise RuntimeError("the residual function no longer exists")
            out = fn(z, args) if with_args else fn(z)
            r, aux = out if has_aux else (out, None)
            return jnp.asarray(r), aux

        def r_twice(z, args):
            r, aux = f(z, args)
            return r, (r, aux)

        def value_aux(z, args):
            r, aux = f(z, args)
            return 0.5 * jnp.sum(r * r), aux

        self.f = f
        self.residual = jax.jit(f)
        self.value_and_grad = jax.jit(jax.value_and_grad(value_aux, has_aux=True))
        self.loss = lambda z, args: value_aux(z, args)[0]
        if jac == "fwd":
            self.jac_kind = "fwd"
            self.res_jac = jax.jit(jax.jacfwd(r_twice, has_aux=True))
        elif jac == "rev":
            self.jac_kind = "rev"
            self.res_jac = jax.jit(jax.jacrev(r_twice, has_aux=True))
        elif callable(jac) and getattr(jac, "with_residual", False):
            # a Jacobian that computes the residual at z on the way (forward differences): (J, (r, aux))
            self.jac_kind = "user"
            self.res_jac = (lambda z, args: jac(z, args)) if with_args else (lambda z, args: jac(z))
        elif callable(jac):
            self.jac_kind = "user"

            def res_jac(z, args):
                J = jac(z, args) if with_args else jac(z)
                return J, self.residual(z, args)

            self.res_jac = res_jac
        else:
            raise ValueError(f"jac must be 'fwd', 'rev' or a callable, got {jac!r}")
        self.cache = {}


_PROBLEMS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def evaluators(residual_fn, has_aux, jac, with_args) -> _Problem:
    """The cached :class:`_Problem` of ``residual_fn`` under these settings (module docstring)."""
    key = (bool(has_aux), jac if callable(jac) else str(jac), bool(with_args))
    try:
        per_fn = _PROBLEMS.setdefault(residual_fn, {})
    except TypeError:  # not weak-referenceable: no caching
        return _Problem(residual_fn, has_aux, jac, with_args)
    if key not in per_fn:
        per_fn[key] = _Problem(residual_fn, has_aux, jac, with_args, weak=True)
    return per_fn[key]
