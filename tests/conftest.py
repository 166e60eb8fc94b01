"""Shared test fixtures."""
from __future__ import annotations

import gc

import jax
import pytest


@pytest.fixture(scope="module")
def x64():
    """float64 for a whole test module (the fitting tests compare to 1e-8 and finer), restored after."""
    old = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield
    jax.config.update("jax_enable_x64", old)


@pytest.fixture(autouse=True, scope="module")
def release_compiled_code():
    """Free every compiled XLA executable after each test module (``jax.clear_caches``).

    A CPU executable holds about 20 memory maps (measured: 300 small jitted functions took a process from
    425 to 5956 maps; ``jax.clear_caches`` brought it back to 522). A whole-suite session compiles
    thousands of them; past the kernel's ``vm.max_map_count`` (65530 here) LLVM's next mmap fails and the
    compiler segfaults: CI's exit 139 after ~65 min, reproduced here in
    ``test_twophase_stability.py`` at the end of a full run, while the same module alone passes."""
    yield
    jax.clear_caches()
    gc.collect()
