"""The ``Trajectory`` pytree that every consumer reads (losses, plots, renderer, replay).

Shapes use ``T`` for the number of samples, one per control step: sample ``k``
is the state at ``time_s[k] = k * dt``, *before* force row ``k`` acts, so sample
0 is the initial state.  A run from 0 to ``t_end`` inclusive has
``round(t_end / dt) + 1`` samples (the thesis' ``arange(0, tmax + dt, dt)``).
Fields may carry leading batch axes from ``vmap``.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Trajectory:
    """One rollout.  All fields are arrays; units in the names.

    Attributes:
      time_s: ``[T]`` simulation time of each sample (s), ``k * dt``.
      qpos: ``[T, nq]`` full MuJoCo position vector (finger joints first, then the key, if any).
      qvel: ``[T, nv]`` full MuJoCo velocity vector.
      q_rad: ``[T, 3]`` finger joint angles MCP, PIP, DIP (rad, flexion positive).
      qdot_rad_s: ``[T, 3]`` finger joint velocities (rad/s).
      tip_xz_m: ``[T, 2]`` fingertip position in the x-z plane (m).
      joints_xz_m: ``[T, 4, 2]`` MCP, PIP, DIP and fingertip positions (m).
      tendon_length_m: ``[T, 4]`` tendon lengths FS, IO, FP, ED (m).
      tendon_force_n: ``[T, 4]`` tendon tensions applied by the actuators (N, >= 0).
      key_depth_m: ``[T]`` how far the piano key is pressed down (m, >= 0 pressed),
        or None when the model has no key.
    """

    time_s: jax.Array
    qpos: jax.Array
    qvel: jax.Array
    q_rad: jax.Array
    qdot_rad_s: jax.Array
    tip_xz_m: jax.Array
    joints_xz_m: jax.Array
    tendon_length_m: jax.Array
    tendon_force_n: jax.Array
    key_depth_m: jax.Array | None = None

    def to_numpy(self) -> "Trajectory":
        """A copy with every field as a numpy array (for plotting and saving)."""
        return jax.tree_util.tree_map(np.asarray, self)

    def save_npz(self, path) -> None:
        """Write all fields to an ``.npz`` (atomically: temp file, then rename)."""
        from mjx_finger.io_utils import atomic_path

        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **{k: np.asarray(v) for k, v in dataclasses.asdict(self).items() if v is not None})

    @classmethod
    def load_npz(cls, path) -> "Trajectory":
        with np.load(path) as data:
            return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls) if f.name in data})
