"""Shared test setup: float64, JAX's persistent compilation cache, shared models."""

import os
import pathlib

import jax
import pytest

import mjx_finger  # noqa: F401  (turns on float64)

REPO = pathlib.Path(__file__).resolve().parents[1]
jax.config.update("jax_compilation_cache_dir", os.environ.get("MJX_FINGER_JAX_CACHE", str(REPO / ".jax_cache")))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

SHARED = REPO.parent / "shared"


@pytest.fixture(scope="session")
def finger_model():
    from mjx_finger.model import load_model

    return load_model()


@pytest.fixture(scope="session")
def finger_mjx(finger_model):
    from mjx_finger.sim import to_mjx

    return to_mjx(finger_model)
