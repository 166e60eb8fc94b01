"""The jitted evaluators of a residual function (residual, Jacobian, value and gradient), compiled once
per residual function and reused by every call of :func:`~diffsph.fit.optimize.minimize`,
:func:`~diffsph.fit.uncertainty.fit_uncertainty` and the profile likelihood.

Module state, documented: :data:`_PROBLEMS` maps a residual function (weakly: the entry dies with the
function) and the evaluation settings to its :class:`_Problem`, so a fit's stages, its uncertainty and
its profile share one compilation. A residual function that cannot be weakly referenced is not cached.
:func:`_pool` is the thread pool of ``"loop"`` batches (made on first use, :data:`LOOP_THREADS` workers).
"""
from __future__ import annotations

import os
import threading
import weakref
from concurrent.futures import ThreadPoolExecutor

import jax
import jax.numpy as jnp

try:  # whether no trace is active (private API; without it, loops stay on the calling thread)
    from jax._src.core import trace_state_clean as _trace_state_clean
except ImportError:  # pragma: no cover
    def _trace_state_clean():
        return False

__all__ = ["evaluators", "batch_map", "BATCHES", "host", "is_host", "LOOP_THREADS"]


#: how a batch of points is evaluated (:func:`batch_map`)
BATCHES = ("vmap", "map", "loop")


def _loop_threads() -> int:
    env = os.environ.get("DIFFSPH_LOOP_THREADS", "").strip()
    if not env:
        return min(os.cpu_count() or 1, 4)
    if not env.isdigit() or int(env) < 1:
        raise ValueError(f"DIFFSPH_LOOP_THREADS must be a positive integer, got {env!r}")
    return int(env)


#: threads a ``"loop"`` batch runs its rows on outside a trace (``DIFFSPH_LOOP_THREADS``, default the
#: machine's cores, at most 4). One coupled SPH run on ~800 particles keeps ~1.6 of 2 cores busy, yet two
#: concurrent runs overlap: the cold main job's coupled stage took 14.7 s on two threads against 21.5 s
#: one run after another (medians of 3 alternated rounds, 2 cores,
#: benchmarks/results/main_job_threads_ab.json). Each row is the same compiled program on its own inputs,
#: so the results do not depend on the threads (tests/test_fit_modes.py).
LOOP_THREADS = _loop_threads()
_POOL = []


def _pool():
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(LOOP_THREADS, thread_name_prefix="diffsph-loop"))
    return _POOL[0]


def host(fn):
    """Mark ``fn`` as a *host* function: a Python function whose evaluation calls already-compiled programs
    (for a coupled fit, the one jitted single-run residual of :meth:`diffsph.fit.problem.Problem.residual_fn`).
    Wrapping it in ``jax.jit`` would compile the whole run again, so :func:`evaluators` calls it as it is, and
    the finite-difference Jacobians built on it (``batch = "loop"``) loop over its calls on the host. It stays
    traceable: ``jax.jacfwd`` or ``jax.jit`` of it still work (and compile). Returns ``fn``."""
    fn.host = True
    return fn


def is_host(fn) -> bool:
    """Was ``fn`` marked by :func:`host`?"""
    return bool(getattr(fn, "host", False))


def batch_map(fn, Z, batch: str):
    """``fn`` at each row of ``Z``, stacked: ``"vmap"`` (one vectorised program), ``"map"`` (``lax.map``: one
    compiled evaluation, looped inside the program) or ``"loop"`` (a Python loop over the rows: with a
    :func:`host` ``fn`` outside any trace, every row runs the same compiled program, so nothing new is
    compiled, and the rows run on :data:`LOOP_THREADS` threads; under a trace the loop unrolls on the
    calling thread and stays correct). For coupled SPH runs on CPU a loop is
    faster than ``vmap`` (:data:`diffsph.fit.problem.FD_BATCH`)."""
    if batch == "vmap":
        return jax.vmap(fn)(Z)
    if batch == "map":
        return jax.lax.map(fn, Z)
    if batch == "loop":
        n = Z.shape[0]
        if (n > 1 and LOOP_THREADS > 1 and not isinstance(Z, jax.core.Tracer) and _trace_state_clean()
                and not threading.current_thread().name.startswith("diffsph-loop")):
            # outside any trace (and not nested in a pool thread): the rows' runs on the pool's threads
            outs = list(_pool().map(lambda i: jax.block_until_ready(fn(Z[i])), range(n)))
        else:
            outs = [fn(Z[i]) for i in range(n)]
        return jax.tree.map(lambda *xs: jnp.stack(xs), *outs)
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
        # a host residual already runs compiled programs: jitting it would compile the run once more
        self.residual = f if is_host(residual_fn) else jax.jit(f)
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
