"""mjx-finger: a differentiable MuJoCo/MJX model of the thesis' tendon-driven finger.

Importing the package sets two process-wide JAX defaults (both documented in
``docs/benchmarks.md``; each can be turned off by an environment variable set before
the import):

* float64 (``jax_enable_x64``): in float32, step Jacobians through the joint-limit rows
  came out NaN at a fraction of the states (see ``docs/model.md``).
  ``MJX_FINGER_X64=0`` keeps JAX's float32 default.
* ``--xla_cpu_use_fusion_emitters=false`` appended to ``XLA_FLAGS`` (unless
  ``XLA_FLAGS`` already sets it): XLA:CPU's older loop emitters compile the MJX
  gradients about a third faster (45-50 s -> 30-32 s for the grasp gradient on the
  2-core CPU) and run them as fast.  It takes effect only if no JAX computation ran
  before the import.  ``MJX_FINGER_XLA_DEFAULTS=0`` leaves ``XLA_FLAGS`` alone.
"""

import os as _os

CPU_COMPILE_FLAG = "--xla_cpu_use_fusion_emitters=false"
"""The XLA flag added to ``XLA_FLAGS`` on import (see the module docstring)."""

if (_os.environ.get("MJX_FINGER_XLA_DEFAULTS", "1") != "0"
        and "xla_cpu_use_fusion_emitters" not in _os.environ.get("XLA_FLAGS", "")):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + " " + CPU_COMPILE_FLAG).strip()

import jax as _jax  # noqa: E402  (after XLA_FLAGS: the backend reads it when it starts)

if _os.environ.get("MJX_FINGER_X64", "1") != "0":
    _jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"
