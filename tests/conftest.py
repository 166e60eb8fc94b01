"""Shared test fixtures."""
from __future__ import annotations

import jax
import pytest


@pytest.fixture(scope="module")
def x64():
    """float64 for a whole test module (the fitting tests compare to 1e-8 and finer), restored after."""
    old = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield
    jax.config.update("jax_enable_x64", old)
