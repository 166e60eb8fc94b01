r"""Spreading vmapped parameter batches over every JAX device (``jax.sharding``).

:func:`map_batches` evaluates ``fn(x, *args)`` for every row ``x`` of a host array: rows go in
batches of ``batch_size`` through one compiled ``jax.jit(jax.vmap(fn))``; each batch is laid out
over a 1-D device mesh (axis ``"batch"``, :class:`jax.sharding.NamedSharding` with
``PartitionSpec("batch")``) and the shared ``args`` are replicated, so XLA runs one slice of the
batch per device with no communication.  On one device this is plain ``vmap`` in batches.

Devices
-------
* GPU/TPU: every local accelerator is used.
* CPU: XLA shows one CPU device unless told otherwise; set, *before* JAX is imported,
  ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` to split the host into N devices
  (each gets its own thread pool; useful when one batch does not saturate the cores).
* Clusters (several processes, one or more devices each): start JAX's multi-process runtime first
  (:func:`diffsph.fit.processes.start`; ``diffsph grid --coordinator HOST:PORT --num-processes N
  --process-id I`` or ``--distributed`` does it), in every process before anything else touches JAX;
  ``jax.devices()`` then lists the devices of all processes and :func:`map_batches` builds the mesh
  over all of them.  Every process must run the same program on the same rows: each one feeds only
  its addressable shards of a batch (``jax.make_array_from_callback``) and the results are gathered
  to every process (``jax.experimental.multihost_utils.process_allgather``). Measured on the frozen
  grid of the test resolution: the losses and curves of batches of 8 points are bitwise equal on one
  device, on two devices of one process and on two processes of one device each (the rows of a
  batch split 4 + 4); tests/test_grid_multiprocess.py checks the two processes over loopback.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Iterator, Optional, Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = ["batch_mesh", "batch_sharding", "replicated", "round_batch", "batch_rows", "iter_batches",
           "map_batches"]


def batch_mesh(devices: Optional[Sequence] = None) -> Mesh:
    """A 1-D mesh with axis ``"batch"`` over ``devices`` (default: all of ``jax.devices()``)."""
    devs = list(devices) if devices is not None else jax.devices()
    return Mesh(np.asarray(devs), ("batch",))


def batch_sharding(mesh: Mesh) -> NamedSharding:
    """Leading axis split over the mesh's ``"batch"`` axis."""
    return NamedSharding(mesh, PartitionSpec("batch"))


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, PartitionSpec())


def round_batch(batch_size: int, n_devices: int) -> int:
    """The batch size rounded up to a multiple of the device count."""
    b = max(1, int(batch_size))
    return int(math.ceil(b / n_devices) * n_devices)


def batch_rows(n_rows: int, batch_size: int, n_devices: int) -> int:
    """The rows per compiled call of :func:`map_batches` for ``n_rows`` rows: ``batch_size`` (at most
    ``n_rows``, at least one row per device) rounded up to a multiple of ``n_devices``."""
    return round_batch(min(batch_size, n_rows) if n_rows >= n_devices else n_devices, n_devices)


def _put(x: np.ndarray, sharding):
    if jax.process_count() == 1:
        return jax.device_put(x, sharding)
    return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])


def _get(tree):
    if jax.process_count() == 1:
        return jax.tree.map(np.asarray, tree)
    from jax.experimental import multihost_utils  # only in a multi-process run

    return jax.tree.map(np.asarray, multihost_utils.process_allgather(tree, tiled=True))


def iter_batches(fn: Callable, xs, *args, batch_size: int = 64, devices: Optional[Sequence] = None,
                 skip=(), timings: Optional[dict] = None) -> Iterator[tuple]:
    """``(k, start, outputs)`` for every batch ``k`` of ``xs`` not in ``skip``, in order: batch ``k``
    is the rows ``start = k * B`` to ``min(start + B, n)`` with ``B = batch_rows(n, batch_size,
    n_devices)``, ``outputs`` the pytree of ``fn(x, *args)`` over them (numpy, leading axis the batch's
    rows, the padding dropped). Arguments and ``timings`` as :func:`map_batches`; ``compile_s`` is
    filled at the first evaluated batch, ``run_s`` after every one."""
    xs = np.asarray(xs)
    n = xs.shape[0]
    if n == 0:
        raise ValueError("map_batches: no rows")
    mesh = batch_mesh(devices)
    nd = mesh.devices.size
    B = batch_rows(n, batch_size, nd)
    bs, rep = batch_sharding(mesh), replicated(mesh)
    args_d = jax.device_put(args, rep)
    f = jax.jit(jax.vmap(fn, in_axes=(0,) + (None,) * len(args)), out_shardings=bs)
    compiled = None
    if timings is not None:
        timings.setdefault("run_s", 0.0)
    skip = set(skip)
    for k, i0 in enumerate(range(0, n, B)):
        if k in skip:
            continue
        chunk = xs[i0:i0 + B]
        m = chunk.shape[0]
        if m < B:
            chunk = np.concatenate([chunk, np.repeat(chunk[-1:], B - m, axis=0)])
        xd = _put(chunk, bs)
        if compiled is None:
            tc = time.perf_counter()
            compiled = f.lower(xd, *args_d).compile()
            if timings is not None:
                timings["compile_s"] = time.perf_counter() - tc
        tr = time.perf_counter()
        out = _get(compiled(xd, *args_d))
        if timings is not None:
            timings["run_s"] += time.perf_counter() - tr
        yield k, i0, jax.tree.map(lambda a: a[:m], out)


def map_batches(fn: Callable, xs, *args, batch_size: int = 64, devices: Optional[Sequence] = None,
                progress: Optional[Callable] = None, timings: Optional[dict] = None):
    """``[fn(x, *args) for x in xs]`` stacked (a pytree of numpy arrays with leading ``len(xs)``).

    ``xs``: host array ``(n, ...)``; ``args``: pytrees shared by all rows (replicated on every
    device); ``batch_size``: rows per compiled call (:func:`batch_rows`: rounded up to a multiple of
    the device count; the last batch is padded with copies of its last row, which are dropped).
    ``progress(done, n)`` is called after every batch. ``timings``: a dict that receives ``compile_s``
    (the ahead-of-time ``lower().compile()`` of the batch function, timed on its own) and ``run_s``
    (every batch's evaluation after it), so a rate is points over ``run_s`` even when all points fit
    one batch.
    """
    n = np.shape(xs)[0]
    outs = []
    for _, i0, out in iter_batches(fn, xs, *args, batch_size=batch_size, devices=devices, timings=timings):
        outs.append(out)
        if progress is not None:
            progress(i0 + jax.tree.leaves(out)[0].shape[0], n)
    return jax.tree.map(lambda *a: np.concatenate(a), *outs)
