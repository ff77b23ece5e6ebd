"""The ``Trajectory`` pytree that every consumer reads (losses, plots, renderer, replay).

Shapes use ``T`` for the number of samples, one per control step: sample ``k``
is the state at ``time_s[k] = k * dt``, *before* force row ``k`` acts, so sample
0 is the initial state.  A run from 0 to ``t_end`` inclusive has
``round(t_end / dt) + 1`` samples (the thesis' ``arange(0, tmax + dt, dt)``).
Fields may carry leading batch axes from ``vmap``.
"""

from __future__ import annotations

import dataclasses
import pathlib
import zipfile

import jax
import numpy as np


class TrajectoryFileError(ValueError):
    """A file given as a trajectory is missing or is not one (:meth:`Trajectory.load_npz`)."""


_TRAILING_SHAPES = {"q_rad": (3,), "qdot_rad_s": (3,), "tip_xz_m": (2,), "joints_xz_m": (4, 2),
                    "tendon_length_m": (4,), "tendon_force_n": (4,), "key_depth_m": ()}
"""Each field's shape after the sample axis (``qpos``/``qvel``: any one axis)."""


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
        """Read a file :meth:`save_npz` wrote.  Raise :class:`TrajectoryFileError`, naming the
        file and what is wrong, for a missing file, a folder, a file that is not an ``.npz``
        of numeric arrays (no pickles are loaded), a missing field or a field of the wrong shape."""
        path = pathlib.Path(path)
        if not path.exists():
            raise TrajectoryFileError(f"trajectory file not found: {path}")
        if not path.is_file():
            raise TrajectoryFileError(f"{path} is not a file (a trajectory .npz written by Trajectory.save_npz)")
        with open(path, "rb") as f:
            magic = f.read(6)
        if magic == b"\x93NUMPY":
            raise TrajectoryFileError(f"{path} is a single .npy array, not a trajectory .npz")
        if not magic.startswith(b"PK\x03\x04"):  # every .npz is a zip archive
            raise TrajectoryFileError(f"{path} is not a trajectory: not an .npz file")
        try:
            with np.load(path, allow_pickle=False) as data:
                fields = {f.name: data[f.name] for f in dataclasses.fields(cls) if f.name in data}
        except ValueError as err:  # allow_pickle=False refuses object arrays
            why = "it holds object (pickled) arrays" if "pickle" in str(err) else f"unreadable ({err})"
            raise TrajectoryFileError(f"{path} is not a trajectory: {why}") from None
        except (OSError, EOFError, zipfile.BadZipFile) as err:
            raise TrajectoryFileError(f"{path} is not a trajectory: unreadable .npz ({err})") from None
        optional = {"key_depth_m"}
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in fields and f.name not in optional]
        if missing:
            raise TrajectoryFileError(f"{path} is not a trajectory: missing {', '.join(missing)}")
        for name, a in fields.items():
            if not (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
                raise TrajectoryFileError(f"{path} is not a trajectory: {name} is not numeric ({a.dtype})")
        lead = fields["time_s"].shape
        if len(lead) < 1 or lead[-1] < 1:
            raise TrajectoryFileError(f"{path} is not a trajectory: time_s has shape {lead}, not [T >= 1]")
        for name, a in fields.items():
            tail = _TRAILING_SHAPES.get(name)
            ok = a.shape[:len(lead)] == lead and (a.shape[len(lead):] == tail if tail is not None
                                                  else name == "time_s" or a.ndim == len(lead) + 1)
            if not ok:
                want = "[" + ", ".join(["T"] + [str(d) for d in (tail if tail is not None else ("n",))]) + "]"
                raise TrajectoryFileError(f"{path} is not a trajectory: {name} has shape {a.shape}, want "
                                          f"{'[T]' if name == 'time_s' else want} with T = {lead[-1]}")
        return cls(**fields)
