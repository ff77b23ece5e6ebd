"""mjx-finger: a differentiable MuJoCo/MJX model of the thesis' tendon-driven finger.

Importing the package turns on JAX's float64 (``jax_enable_x64``): in float32,
step Jacobians through the joint-limit rows came out NaN at a fraction of the
states (see ``docs/model.md``).  Set the environment variable
``MJX_FINGER_X64=0`` before importing to keep JAX's float32 default.
"""

import os as _os

import jax as _jax

if _os.environ.get("MJX_FINGER_X64", "1") != "0":
    _jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"
