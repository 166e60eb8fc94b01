r"""The least-squares problem of a fit: its experiments, parameter space and residual functions.

A :class:`Problem` stacks the residuals of every experiment for a parameter vector z (unconstrained
coordinates, :mod:`.transforms`): theta = theta(z), each experiment's model curve at its share of
theta (:meth:`~diffsph.fit.experiment.Experiment.curve_fn`), the closed-form scale and optional
baseline per curve (:func:`diffsph.fit.loss.scaled_fit`) and the weights 1/sigma when every curve
carries sigma (else each curve divided by its maximum, so the experiments weigh alike).
"""
from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from ..base.errors import ConfigError
from .experiment import Experiment
from .loss import scaled_fit, weights_from_sigma
from .optimize.evaluators import batch_map, host
from .transforms import dtheta_dz, from_unconstrained

__all__ = ["Problem"]


#: how the perturbed runs of a finite-difference Jacobian are batched, per mode. ``vmap`` for the frozen
#: curves (cheap, vectorised arithmetic, traced into each Jacobian's program); ``loop`` for coupled runs:
#: the SPH step on ~800 particles does not gain from batching, and the batched gathers and scatters of the
#: cloud windows cost more than a loop (the 4-run central batch of exp6: 3.7x one run looped, 4.4x
#: vmapped, benchmarks/results/step_cost.json; 3.8x and 4.6x in an in-process A/B). A host loop over one
#: compiled run per experiment (:meth:`Problem.residual_fn`) rather than ``lax.map`` inside each Jacobian:
#: then the residual, the forward- and central-difference Jacobians, the stopping test, the model-error
#: term, the screen and the profiles all run the *same* compiled program, where each of them compiled
#: the run anew (~3-4 s each on 2 cores; benchmarks/results/main_job.json)
FD_BATCH = {"frozen": "vmap", "coupled": "loop"}


#: the smallest step variance along a principal axis of a block, relative to the block's largest: a step
#: covariance with a condition number above 1e6 (step lengths 1e3 apart) is floored there
_AXIS_FLOOR = 1e-6


def _block_steps(S, c):
    """The step vectors (rows, (n_c, n_c), in the coordinates ``c``) of one block for a step covariance
    ``S`` (p, p): its principal axes, ``e_j = sqrt(lambda_j) q_j`` with ``S[c, c] = Q diag(lambda) Q^T``
    (eigenvalues floored at :data:`_AXIS_FLOOR` times the largest)."""
    lam, Q = jnp.linalg.eigh(S[np.ix_(c, c)])
    lam = jnp.maximum(lam, _AXIS_FLOOR * jnp.max(lam))
    return (Q * jnp.sqrt(lam)[None, :]).T


def _central(parts, cols, z, data, h_all, batch: str = "vmap"):
    r"""Central-difference Jacobian (m, p) of the stacked residual blocks ``parts[k](z, data[k])``; block k
    only in its columns ``cols[k]``, its 2 p_k runs as one batch (``batch``: ``"vmap"``, ``"map"`` or
    ``"loop"``, :data:`FD_BATCH`).

    ``h_all`` (p,): steps along the coordinate axes of z. ``h_all`` (p, p): a step *covariance* S; block k
    differences along the principal axes of its marginal ``S[c, c]`` (:func:`_block_steps`), each with
    its own length, and maps back to coordinates: with the step vectors as the rows of E and
    ``D_j = (r(z + e_j) - r(z - e_j)) / 2 ~ J_c e_j``, ``J_c = (E^{-1} D)^T``. Where two parameters are
    strongly correlated (a valley of the loss along a combination of them), axis steps of one marginal
    standard error sample the valley's direction only through the small difference of two nearly
    parallel columns; steps along the axes of S sample it at its own scale."""
    p = z.shape[0]
    blocks = []
    for k, r in enumerate(parts):
        c = cols[k]
        if jnp.ndim(h_all) == 1:
            h = h_all[c]
            E = jnp.eye(p, dtype=z.dtype)[c] * h[:, None]
        else:
            Ec = _block_steps(h_all, c)
            E = jnp.zeros((len(c), p), z.dtype).at[:, c].set(Ec)
        Z = jnp.concatenate([z[None, :] + E, z[None, :] - E])
        R = batch_map(lambda zz, k=k, r=r: r(zz, data[k]), Z, batch)
        if jnp.ndim(h_all) == 1:
            Jk = ((R[: len(c)] - R[len(c):]) / (2.0 * h[:, None])).T
        else:
            Jk = jnp.linalg.solve(Ec, 0.5 * (R[: len(c)] - R[len(c):])).T
        blocks.append(jnp.zeros((Jk.shape[0], p), z.dtype).at[:, c].set(Jk))
    return jnp.concatenate(blocks, axis=0)


def _z_steps(space, z, fd_step: float):
    """Finite-difference steps in z for a step ``fd_step |theta_i|`` in each physical parameter (mapped
    through the transform's derivative)."""
    theta = from_unconstrained(space, z)
    D = dtheta_dz(space, z)
    return fd_step * jnp.maximum(jnp.abs(theta), 1e-300) / jnp.where(D > 0, D, 1.0)


class Problem:
    """Experiments + parameter space + residual functions of both modes.

    ``curves``: optional list of pre-loaded :class:`~diffsph.fit.data.Curve` (one per experiment)
    to use instead of the files named in the config (notebooks, tests, synthetic twins).
    """

    def __init__(self, fc, curves=None):
        self.fc = fc
        self.space = fc.param_space()
        self.names = fc.names
        f = fc.fit
        self.experiments = [
            Experiment(spec, fc.scene_overrides(), f["window"], history_dt=f["history_dt"],
                       observable=f["observable"], chunk_dt=f["chunk_dt"], use_cache=f["cache"],
                       curve=None if curves is None else curves[k])
            for k, spec in enumerate(fc.experiments)]
        for e in self.experiments:
            e.step_schedule = f["step_schedule"]
        self.fit_baseline = bool(f["fit_baseline"])
        self.sigma_known = all(e.curve.sigma is not None for e in self.experiments)
        self.n_linear = len(self.experiments) * (2 if self.fit_baseline else 1)
        # data weights: sigma when every curve has one, else unit weights on max-normalised curves
        self.ynorm = [1.0 if self.sigma_known else float(np.max(np.abs(e.curve.y))) or 1.0
                      for e in self.experiments]
        self._res = {}
        self._core = {}  # the compiled single runs of host-looped modes (_cores), kept across set_model_sigma
        self.model_sigma = None  # per experiment, the model-error term added to sigma (diffsph.fit.model_error)
        self.prepared = False

    def prepare(self, progress=None) -> "Problem":
        T_low = self.fc.T_low()
        for e in self.experiments:
            cb = None if progress is None else (lambda t, n=e.name: progress(n, t))
            e.prepare(T_low, progress=cb)
        self.prepared = True
        return self

    @property
    def n_points(self) -> int:
        return sum(e.curve.n for e in self.experiments)

    def data(self, mode: str):
        return tuple(e.data(mode) for e in self.experiments)

    def set_model_sigma(self, sigmas):
        """Add a model-error term to every curve's sigma in quadrature (one (n,) array per experiment, data
        units), or remove it (``None``); the residual functions are rebuilt (their caches cleared)."""
        if sigmas is not None:
            if not self.sigma_known:
                raise ValueError("a model-error term needs curves with sigma")
            sigmas = [np.asarray(s, float) for s in sigmas]
            for e, s in zip(self.experiments, sigmas):
                if s.shape != np.shape(e.curve.sigma):
                    raise ValueError(f"experiment {e.name}: model sigma of shape {s.shape}, curve {np.shape(e.curve.sigma)}")
        self.model_sigma = sigmas
        self._res = {}

    def sigma(self, k: int):
        """The sigma experiment k is weighted with: the curve's, with the model-error term if one is set."""
        s = self.experiments[k].curve.sigma
        if s is None or self.model_sigma is None:
            return s
        return np.sqrt(np.asarray(s, float) ** 2 + self.model_sigma[k] ** 2)

    def _targets(self):
        """Per experiment: the measured curve divided by its norm, and its weights (1/sigma or 1)."""
        ys = [jnp.asarray(e.curve.y / n) for e, n in zip(self.experiments, self.ynorm)]
        return ys, list(self._weights())

    def model_fns(self, mode: str, remat: str = "step"):
        return [e.curve_fn(mode, self.names, remat) for e in self.experiments]

    def _remat(self, mode: str, remat: Optional[str]) -> str:
        """The rematerialisation a residual of ``mode`` is built with: as asked, else the config's for a
        traced mode, ``"none"`` for a host-looped one (evaluated, not reverse-differentiated: the driver asks
        for the config's explicitly when a stage's Jacobian is ``fwd``/``rev``)."""
        if remat:
            return remat
        return "none" if FD_BATCH[mode] == "loop" else self.fc.fit["remat"]

    def _weights(self):
        """Per experiment the weights 1/sigma^2 (with the model-error term), or None (unit weights)."""
        return tuple(weights_from_sigma(self.sigma(k)) for k in range(len(self.experiments)))

    def _cores(self, mode: str, remat: str):
        """Per experiment the jitted single run ``(z, data_k, w_k) -> (r_k, aux_k)`` of a host-looped mode
        (:data:`FD_BATCH`); the weights are an argument, so a model-error term does not recompile it. Cached
        for the problem's life (:meth:`set_model_sigma` keeps them)."""
        key = (mode, remat)
        if key in self._core:
            return self._core[key]
        fns = self.model_fns(mode, remat)
        space, base = self.space, self.fit_baseline
        ys = self._targets()[0]

        def core(k):
            def run(z, d, w):
                theta = from_unconstrained(space, z)
                s = fns[k](space.select(theta, k), d)
                ft = scaled_fit(s, ys[k], w, base)
                return ft.residuals, {"degenerate": ft.degenerate, "scale": ft.scale, "baseline": ft.baseline,
                                      "curve": ft.scale * s + ft.baseline}
            return jax.jit(run)

        self._core[key] = [core(k) for k in range(len(fns))]
        return self._core[key]

    def residual_fn(self, mode: str, remat: Optional[str] = None):
        """``(z, data) -> (r, aux)``; aux: degenerate, scale, baseline (data units), curves.

        A traced function for a ``vmap`` mode; for a ``loop`` mode (:data:`FD_BATCH`, coupled) a
        :func:`~diffsph.fit.optimize.evaluators.host` function over the experiments' compiled single runs
        (:meth:`_cores`), which every evaluation of the fit shares."""
        remat = self._remat(mode, remat)
        key = (mode, remat)
        if key in self._res:
            return self._res[key]
        norms = jnp.asarray(self.ynorm)
        if FD_BATCH[mode] == "loop":
            cores, ws = self._cores(mode, remat), self._weights()

            def residual(z, data):
                outs = [c(z, data[k], ws[k]) for k, c in enumerate(cores)]
                return jnp.concatenate([o[0] for o in outs]), {
                    "degenerate": jnp.any(jnp.stack([o[1]["degenerate"] for o in outs])),
                    "scale": jnp.stack([o[1]["scale"] for o in outs]) * norms,
                    "baseline": jnp.stack([o[1]["baseline"] for o in outs]) * norms,
                    "curves": tuple(o[1]["curve"] * norms[k] for k, o in enumerate(outs)),
                }

            self._res[key] = host(residual)
            return residual
        fns = self.model_fns(mode, remat)
        space, base = self.space, self.fit_baseline
        ys, ws = self._targets()

        def residual(z, data):
            theta = from_unconstrained(space, z)
            fits, curves = [], []
            for k, fn in enumerate(fns):
                s = fn(space.select(theta, k), data[k])
                fit = scaled_fit(s, ys[k], ws[k], base)
                fits.append(fit)
                curves.append((fit.scale * s + fit.baseline) * norms[k])
            return jnp.concatenate([ft.residuals for ft in fits]), {
                "degenerate": jnp.any(jnp.stack([ft.degenerate for ft in fits])),
                "scale": jnp.stack([ft.scale for ft in fits]) * norms,
                "baseline": jnp.stack([ft.baseline for ft in fits]) * norms,
                "curves": tuple(curves),
            }

        self._res[key] = residual
        return residual

    def residual_parts(self, mode: str, remat: Optional[str] = None):
        """Per-experiment residuals ``[r_k(z, data_k) -> (n_k,)]`` (the blocks of :meth:`residual_fn`; host
        functions over the same compiled runs for a ``loop`` mode)."""
        remat = self._remat(mode, remat)
        key = ("parts", mode, remat)
        if key in self._res:
            return self._res[key]
        if FD_BATCH[mode] == "loop":
            cores, ws = self._cores(mode, remat), self._weights()
            out = [host(lambda z, d, k=k: cores[k](z, d, ws[k])[0]) for k in range(len(cores))]
            self._res[key] = out
            return out
        fns = self.model_fns(mode, remat)
        space, base = self.space, self.fit_baseline
        ys, ws = self._targets()

        def part(k):
            def r(z, d):
                theta = from_unconstrained(space, z)
                return scaled_fit(fns[k](space.select(theta, k), d), ys[k], ws[k], base).residuals
            return r

        out = [part(k) for k in range(len(fns))]
        self._res[key] = out
        return out

    def jac_arg(self, mode: str, kind: str, fd_step: float = 1e-3):
        """What ``minimize(jac=...)`` gets for a Jacobian ``kind``: "fwd"/"rev" as they are; "jvp" and
        "fd" as jitted callables ``(z, data) -> J`` (cached, so their compiled code is reused); "fd_forward"
        as ``(z, data) -> (J, (r, aux))`` (:meth:`_forward_jac`).

        Both use the block structure of a joint fit: experiment k's residuals depend only on the shared
        coordinates and its own, so only those columns are computed.

        * ``jvp``: one ``jax.jvp`` per relevant parameter in one jitted call, each with its own primal
          pass (an alternative to ``fwd``, whose ``vmap``-batched tangents share one primal pass and,
          since the stepper's fusion boundaries (:mod:`diffsph.core.materialise`), cost less:
          docs/fitting.md);
        * ``fd``: central differences with step ``fd_step * |theta_i|`` in each physical parameter
          (mapped to z through the transform), the 2 p_k perturbed runs of experiment k as one
          ``vmap`` batch.  The step sets the scale of the slope: the coupled loss is piecewise smooth
          with structure below ~1e-4 relative in T_ign (docs/fitting.md), which a 1e-3 step averages.
        """
        if kind in ("fwd", "rev"):
            return kind
        key = ("jac", mode, kind, float(fd_step))
        if key in self._res:
            return self._res[key]
        if kind not in ("jvp", "fd", "fd_forward"):
            raise ConfigError(f"unknown Jacobian kind {kind!r} (fwd, jvp, rev, fd, fd_forward)")
        space = self.space
        if kind == "fd_forward":
            f = self._forward_jac(mode, fd_step)
            self._res[key] = f
            return f
        if kind == "fd":
            # the resolution Jacobian's compiled batch with the steps fd_step |theta_i| mapped to z: one
            # compilation of the batched runs serves both
            central = self.resolution_jac(mode)

            steps = jax.jit(lambda z: _z_steps(space, z, fd_step))

            def f(z, data):
                return central(z, data, steps(z))

            self._res[key] = f
            return f
        parts = self.residual_parts(mode, "none")
        p = space.size
        cols = self._columns(len(parts))

        def J(z, data):
            blocks = []
            for k, r in enumerate(parts):
                eye = jnp.eye(p, dtype=z.dtype)[cols[k]]
                jc = [jax.jvp(lambda zz: r(zz, data[k]), (z,), (eye[i],))[1] for i in range(len(cols[k]))]
                Jk = jnp.stack(jc, axis=1)
                blocks.append(jnp.zeros((Jk.shape[0], p), z.dtype).at[:, cols[k]].set(Jk))
            return jnp.concatenate(blocks, axis=0)

        f = jax.jit(J)
        self._res[key] = f
        return f

    def _forward_jac(self, mode: str, fd_step: float):
        r"""``(z, data) -> (J, (r, aux))``: forward differences with step ``fd_step |theta_i|`` (in z through
        the transform), J_i = (r(z + h_i e_i) - r(z)) / h_i, the p + 1 runs -- the centre first -- as one batch
        (:data:`FD_BATCH`). The centre *is* the residual LM needs at z, so a Jacobian costs p + 1 runs where
        central differences cost 2p and a separate residual (exp6, p = 2: 3 runs against 5). The first-order
        error, h/2 |d^2 r/dtheta^2|, only steers LM: its stopping test recomputes the Jacobian by central
        differences at 0.3 standard errors before it declares convergence, and the reported errors come
        from that one (:mod:`diffsph.fit.optimize.stopping`). The callable carries ``with_residual = True``
        (:mod:`diffsph.fit.optimize.evaluators`). No block structure: every perturbed run evaluates every
        experiment, so for a joint fit central ``fd`` (per-experiment columns) may cost fewer runs."""
        space = self.space
        res = self.residual_fn(mode, "none")
        batch = FD_BATCH[mode]

        def jr(z, data):
            h = _z_steps(space, z, fd_step)
            Z = jnp.concatenate([z[None, :], z[None, :] + jnp.diag(h)])
            R, aux = batch_map(lambda zz: res(zz, data), Z, batch)
            J = ((R[1:] - R[0][None, :]) / h[:, None]).T
            return J, (R[0], jax.tree.map(lambda a: a[0], aux))

        # a host loop runs the residual's compiled program p + 1 times; a traced batch compiles its own
        jitted = jr if batch == "loop" else jax.jit(jr)

        def f(z, data):
            return jitted(z, data)

        f.with_residual = True
        return f

    def _columns(self, n_parts):
        space = self.space
        return [np.nonzero((space.experiment < 0) | (space.experiment == k))[0] for k in range(n_parts)]

    def resolution_jac(self, mode: str):
        """``(z, data, h_z) -> J``: central differences with steps ``h_z`` in z, (p,) along the axes or (p, p) a
        step covariance, along its principal axes (:func:`_central`; the statistical stopping
        test's Jacobian at the loss's resolution, :mod:`diffsph.fit.optimize.stopping`), the 2 p_k runs of
        experiment k in one batch of :data:`FD_BATCH` (block structure as in :meth:`jac_arg`); jitted (a
        host loop over the compiled runs for a ``loop`` mode) and cached."""
        key = ("resolution", mode)
        if key not in self._res:
            parts = self.residual_parts(mode, "none")
            cols = self._columns(len(parts))
            batch = FD_BATCH[mode]
            J = lambda z, data, h: _central(parts, cols, z, data, h, batch)  # noqa: E731
            self._res[key] = J if batch == "loop" else jax.jit(J)
        return self._res[key]

    def loss_batch(self, mode: str):
        """``(Z (B, p), data) -> (B,)``: the loss at a batch of points in z, one jitted ``vmap`` (a host loop
        over the compiled runs for a ``loop`` mode; cached)."""
        key = ("loss_batch", mode)
        if key not in self._res:
            r = self.residual_fn(mode, "none")
            if FD_BATCH[mode] == "loop":
                self._res[key] = lambda Z, d: batch_map(lambda z: 0.5 * jnp.sum(r(z, d)[0] ** 2), Z, "loop")
            else:
                self._res[key] = jax.jit(jax.vmap(lambda z, d: 0.5 * jnp.sum(r(z, d)[0] ** 2), in_axes=(0, None)))
        return self._res[key]

    def theta_loss_fn(self, mode: str, names=None, remat: Optional[str] = None):
        """``(values (len(names),) per experiment stacked (n_exp, len(names)), data) -> (loss, curves)``
        in *physical* parameters (no transform) -- the grid evaluator."""
        names = tuple(names or self.names)
        remat = remat or self.fc.fit["remat"]
        fns = [e.curve_fn(mode, names, remat) for e in self.experiments]
        ys, ws = self._targets()
        base, norms = self.fit_baseline, self.ynorm

        def f(values, data):
            L, curves = 0.0, []
            for k, fn in enumerate(fns):
                s = fn(values[k], data[k])
                ft = scaled_fit(s, ys[k], ws[k], base)
                L = L + ft.loss
                curves.append((ft.scale * s + ft.baseline) * norms[k])
            return L, tuple(curves)

        return f
