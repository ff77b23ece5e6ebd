"""The physical finger's recordings (the thesis' CSV format) and the replay metric.

A recording is a folder ``<name>/`` holding four headerless CSV files with the
same number of rows (``../shared/physical/README.md``):

* ``<name>_ED.csv``, ``<name>_FP.csv``, ``<name>_IO.csv``: ``time [s], force [N]``
  (load cells of the extensor, deep flexor and interosseus; FS is not actuated);
* ``<name>_xz.csv``: ``x [m], z [m]`` of the fingertip in the camera frame, z down.

Quirks handled here: the first row of every file is a dummy ``0., 0.`` (dropped);
values may carry a leading space; the time stamps were digitised from plots
(non-uniform, sometimes non-monotonic, different per file), so, like the thesis,
the loader ignores them for alignment: rows are index-aligned (force row ``k``
with path row ``k``) and spread evenly over 5 s.  Exactly as the thesis' code
did it (which counted the dummy row): ``dt = 5 / (N + 1)`` for ``N`` data rows,
the initial (rest) state at ``t = 0`` and data row ``j`` at ``t = (j + 1) dt``
(:attr:`Recording.dt_s`, :attr:`Recording.time_s`); this reproduces the data
README's 0.1145 / 0.0507 / 0.1208.  The raw time stamps are kept in
:attr:`Recording.force_time_s` for anyone who wants to resample instead.
Negative forces are clipped at 0 (:attr:`Recording.n_clipped` counts them).

Camera -> simulator frame (MCP at the origin, z up): ``x = x_cam - 0.0625``,
``z = -(z_cam - 0.05)``.

Metric (the data README's definition): ``rmse_m = sqrt(mean((ref - sim)**2))``
over both coordinates of the index-aligned samples, in metres, and
``mean_error_m`` = the mean Euclidean fingertip distance.
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib

import numpy as np

from mjx_finger import constants as C

DURATION_S = 5.0
"""The thesis spread every recording's rows evenly over 5 s."""
CAMERA_OFFSET_M = (0.0625, 0.05)
"""``x_sim = x_cam - 0.0625``, ``z_sim = -(z_cam - 0.05)``."""
MEASURED_TENDONS = ("ED", "FP", "IO")
TRAJECTORIES = ("grasp", "0PIP", "0MCP")
"""The three recordings with forces shipped in ``../shared/physical/``."""


class DataError(ValueError):
    """A recording folder or file is missing or malformed; the message names file and row."""


@dataclasses.dataclass(frozen=True)
class Recording:
    """One physical-finger recording, in simulator units and frame.

    Attributes:
      name: the folder name (``grasp``, ``0PIP`` ...).
      folder: where it was read from.
      forces_n: ``[N, 4]`` tendon tensions, columns FS, IO, FP, ED (FS = 0), clipped at 0.
      tip_xz_m: ``[N, 2]`` measured fingertip x, z in the simulator frame (m).
      force_time_s: the raw (digitised) time stamps of each force file, ``{tendon: [N]}``.
      n_clipped: how many negative force values were clipped to 0.
    """

    name: str
    folder: pathlib.Path
    forces_n: np.ndarray
    tip_xz_m: np.ndarray
    force_time_s: dict
    n_clipped: int = 0

    @property
    def n(self) -> int:
        return int(self.forces_n.shape[0])

    @property
    def dt_s(self) -> float:
        """The thesis' row spacing, ``5 s / (N + 1)`` (its files had the dummy row, N + 1 rows in 5 s)."""
        return DURATION_S / (self.n + 1)

    @property
    def time_s(self) -> np.ndarray:
        """``[N]`` time of each data row, ``(j + 1) dt`` (the rest state is at ``t = 0``)."""
        return (np.arange(self.n) + 1.0) * self.dt_s


def _read_rows(path: pathlib.Path, ncols: int, what: str) -> np.ndarray:
    """Parse a headerless numeric CSV; errors name the file, the row (1-based) and what was expected."""
    if not path.is_file():
        raise DataError(f"missing file {path}: a recording folder <name>/ must hold <name>_ED.csv, "
                        f"<name>_FP.csv, <name>_IO.csv and <name>_xz.csv")
    values = []
    with path.open(newline="") as f:
        for i, row in enumerate(csv.reader(f), start=1):
            if not row or all(not c.strip() for c in row):
                raise DataError(f"{path}, row {i}: empty row; expected {ncols} comma-separated numbers ({what})")
            if len(row) != ncols:
                raise DataError(f"{path}, row {i}: {len(row)} value(s) {row}; expected {ncols} "
                                f"comma-separated numbers ({what})")
            try:
                vals = [float(c) for c in row]
            except ValueError:
                raise DataError(f"{path}, row {i}: non-numeric value in {row}; expected {ncols} numbers "
                                f"({what})") from None
            if not all(np.isfinite(vals)):
                raise DataError(f"{path}, row {i}: NaN or inf in {row}; expected finite numbers ({what})")
            values.append(vals)
    if not values:
        raise DataError(f"{path}: empty file; expected a dummy row '0.,0.' then rows of {what}")
    return np.asarray(values, dtype=np.float64)


def _drop_dummy(path: pathlib.Path, table: np.ndarray, what: str) -> np.ndarray:
    if not np.all(table[0] == 0.0):
        raise DataError(f"{path}, row 1: {table[0].tolist()}; expected the dummy row '0., 0.' that "
                        f"the thesis' files start with (then rows of {what})")
    if len(table) < 3:
        raise DataError(f"{path}: {len(table) - 1} data row(s) after the dummy row; need at least 2")
    return table[1:]


def cam_to_sim(xz_cam_m) -> np.ndarray:
    """Camera frame (z down) -> simulator frame (MCP at the origin, z up)."""
    xz = np.asarray(xz_cam_m, dtype=np.float64)
    return np.stack([xz[..., 0] - CAMERA_OFFSET_M[0], -(xz[..., 1] - CAMERA_OFFSET_M[1])], axis=-1)


def load_recording(folder) -> Recording:
    """Read a recording folder ``<name>/`` (see the module docstring).

    Raises:
      DataError: a missing file, a malformed row (the message names file and row),
        no dummy first row, or files with different row counts.
    """
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise DataError(f"recording folder not found: {folder} (expected a folder <name>/ holding "
                        f"<name>_ED.csv, <name>_FP.csv, <name>_IO.csv, <name>_xz.csv)")
    name = folder.resolve().name
    tables = {}
    for t in MEASURED_TENDONS:
        path = folder / f"{name}_{t}.csv"
        tables[t] = (path, _drop_dummy(path, _read_rows(path, 2, "time [s], force [N]"), "time, force"))
    xz_path = folder / f"{name}_xz.csv"
    xz = _drop_dummy(xz_path, _read_rows(xz_path, 2, "x [m], z [m] in the camera frame"), "x, z")
    counts = {p.name: len(tab) for p, tab in tables.values()} | {xz_path.name: len(xz)}
    if len(set(counts.values())) != 1:
        raise DataError(f"{folder}: the files have different row counts {counts}; the rows are paired "
                        f"by index, so all four files must have the same number of rows")
    n = len(xz)
    forces = np.zeros((n, len(C.TENDONS)))
    n_clipped = 0
    for t, (_, tab) in tables.items():
        f = tab[:, 1]
        n_clipped += int(np.sum(f < 0))
        forces[:, C.TENDONS.index(t)] = np.clip(f, 0.0, None)
    return Recording(name=name, folder=folder, forces_n=forces, tip_xz_m=cam_to_sim(xz),
                     force_time_s={t: tab[:, 0].copy() for t, (_, tab) in tables.items()},
                     n_clipped=n_clipped)


def load_recordings(root, names=TRAJECTORIES) -> dict[str, Recording]:
    """``{name: Recording}`` for the folders ``root/<name>``."""
    root = pathlib.Path(root)
    return {n: load_recording(root / n) for n in names}


def load_ipj_coupling(path) -> np.ndarray:
    """``IPJ_coupling/ipj_coupling.csv`` -> ``[N, 2]`` (PIP, DIP) flexion in degrees.

    Accepts the CSV file or the folder holding it.  No dummy row in this file.
    """
    path = pathlib.Path(path)
    if path.is_dir():
        path = path / "ipj_coupling.csv"
    table = _read_rows(path, 2, "PIP flexion [deg], DIP flexion [deg]")
    if len(table) < 2:
        raise DataError(f"{path}: {len(table)} row(s); need at least 2 (PIP, DIP) pairs")
    return table


def tip_errors(sim_xz_m, ref_xz_m) -> dict:
    """RMSE (the data README's definition) and mean Euclidean error between index-aligned paths.

    Both ``[N, 2]`` in metres; returns ``{"rmse_m", "mean_error_m", "max_error_m"}``.
    """
    sim = np.asarray(sim_xz_m, dtype=np.float64)
    ref = np.asarray(ref_xz_m, dtype=np.float64)
    if sim.shape != ref.shape or sim.ndim != 2 or sim.shape[1] != 2:
        raise DataError(f"paths must both be [N, 2] (x, z); got {sim.shape} and {ref.shape}")
    d = ref - sim
    dist = np.linalg.norm(d, axis=1)
    return {"rmse_m": float(np.sqrt(np.mean(d**2))), "mean_error_m": float(np.mean(dist)),
            "max_error_m": float(np.max(dist))}


def tip_rmse_m(sim_xz_m, ref_xz_m) -> float:
    """``sqrt(mean((ref - sim)**2))`` over both coordinates (m)."""
    return tip_errors(sim_xz_m, ref_xz_m)["rmse_m"]
