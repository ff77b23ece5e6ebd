"""Replace pulley-routed spatial tendons by the equivalent fixed tendons (a faster step).

A spatial tendon that crosses each joint over a cylinder centred on the joint axis has
a constant moment arm (the radius) while it stays on the cylinder, which the finger's
routing guarantees over every joint range (``docs/model.md``).  Its length is then
exactly affine in the joint angles, ``L(q) = c0 + sum_j J_j q_j``, which is what a MuJoCo
*fixed* tendon computes (``sum_j coef_j q_j``) without wrapping a path around 2-3
cylinders every step.  In MJX that wrapping is a large share of the step: the 1 s grasp
CTRNN gradient (``jacobian`` rule) costs 125.9 ms with FS, IO and FP spatial and 86.6 ms
with them fixed on one core, the GPU forward 1.8-1.9x less (``docs/benchmarks.md``).
The ED, whose T-strings make its DIP arm depend on the PIP angle, stays spatial.

Which tendons are converted is *measured*, not assumed: the compiled model's tendon
Jacobian is sampled over a grid of the finger's joint ranges and a tendon is converted
only if its Jacobian is constant there to ``tol_m``.  So a rerouted or scaled tendon
(``load_model(surgery=..., moment_arm_scale=...)``) is handled: its new arms are read off
the model; one whose arm now varies stays spatial.

What changes for the user: lengths of converted tendons are ``L(q) - c0``, i.e. measured
from a constant offset (their ``springlength`` and ``range`` are shifted by the same
``c0``, so springs and limits act as before); fixed tendons are not drawn by the renderer
(render with the spatial model).  Dynamics, forces and moment arms are unchanged
(``tests/test_model.py``: the 1 s grasp to 1e-15 rad in C MuJoCo, 1e-10 rad in MJX).
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from mjx_finger import constants as C

ARM_TOLERANCE_M = 1e-9
"""A tendon is converted only if every entry of its Jacobian (m/rad) stays within this of
its value at the first grid pose."""

GRID_POINTS_PER_JOINT = 9
"""Poses per finger joint range (limits included) at which the Jacobian is sampled."""

_COPIED_ATTRIBUTES = ("actfrclimited", "actfrcrange", "armature", "damping", "frictionloss", "group",
                      "limited", "margin", "material", "range", "rgba", "solimp_friction", "solimp_limit",
                      "solref_friction", "solref_limit", "springlength", "springyield", "stiffness", "width")
"""The tendon attributes carried over when a tendon is rebuilt (``userdata`` too)."""


def _grid(m: mujoco.MjModel) -> np.ndarray:
    """``[P, nq]`` poses: the finger joints over their ranges, everything else at qpos0."""
    axes = []
    for name in C.JOINTS:
        lo, hi = m.joint(name).range
        axes.append(np.linspace(lo, hi, GRID_POINTS_PER_JOINT))
    qadr = [m.joint(name).qposadr[0] for name in C.JOINTS]
    poses = np.tile(m.qpos0, (GRID_POINTS_PER_JOINT ** len(axes), 1))
    poses[:, qadr] = np.array(list(itertools.product(*axes)))
    return poses


def tendon_affine_fits(m: mujoco.MjModel) -> dict[str, tuple[np.ndarray, float, float]]:
    """Per spatial tendon: ``(J [nv], c0, worst)``: its Jacobian ``dL/dq`` at the first
    grid pose, the offset ``c0 = L - J . q`` and the largest deviation of the Jacobian
    (m/rad) over the grid.  A tendon with ``worst <= ARM_TOLERANCE_M`` is affine in ``q``."""
    if m.nq != m.nv:
        from mjx_finger.spec_edit import ModelError

        raise ModelError(f"fixed_tendons=True needs hinge and slide joints only (nq == nv), got nq = {m.nq}, "
                         f"nv = {m.nv}; load the model with fixed_tendons=False")
    d = mujoco.MjData(m)
    jac = np.zeros((m.ntendon, m.nv))
    spatial = [i for i in range(m.ntendon) if m.tendon_num[i] and
               m.wrap_type[m.tendon_adr[i]] != mujoco.mjtWrap.mjWRAP_JOINT]
    first, worst, offset = {}, dict.fromkeys(spatial, 0.0), {}
    for qpos in _grid(m):
        d.qpos[:] = qpos
        mujoco.mj_fwdPosition(m, d)
        mujoco.mju_sparse2dense(jac, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        for i in spatial:
            if i not in first:
                first[i] = jac[i].copy()
                # q . J with the velocity-space Jacobian: every finger dof is a hinge (nq = nv)
                offset[i] = float(d.ten_length[i] - jac[i] @ qpos)
            worst[i] = max(worst[i], float(np.abs(jac[i] - first[i]).max()))
    return {m.tendon(i).name: (first[i], offset[i], worst[i]) for i in spatial}


def _shifted(values, by: float) -> list[float]:
    """A length pair shifted by ``-by``; MuJoCo's -1 (computed at qpos0) stays."""
    return [float(v) if v == -1.0 else float(v) - by for v in values]


def _rebuild(spec: mujoco.MjSpec, tendon, fixed_coefs: dict[str, float] | None, offset_m: float) -> None:
    """Delete ``tendon`` and add it again at the end of the tendon list: as a fixed tendon
    with ``fixed_coefs`` (joint name -> coef, lengths shifted by ``offset_m``), or, with
    None, as the same spatial tendon (its path copied)."""
    attrs = {a: getattr(tendon, a) for a in _COPIED_ATTRIBUTES}
    attrs = {a: v.copy() if hasattr(v, "copy") else v for a, v in attrs.items()}  # arrays: own copies
    userdata = list(tendon.userdata)
    path = [(w.type, None if w.target is None else w.target.name,
             None if w.sidesite is None else w.sidesite.name, w.divisor, w.coef) for w in tendon.path]
    name = tendon.name
    spec.delete(tendon)
    new = spec.add_tendon(name=name)
    if fixed_coefs is not None:
        attrs["springlength"] = _shifted(attrs["springlength"], offset_m)
        if any(attrs["range"]):
            attrs["range"] = _shifted(attrs["range"], offset_m)
        for a in ("width", "rgba", "material"):  # drawing only: fixed tendons are not drawn
            attrs.pop(a)
    for a, v in attrs.items():
        setattr(new, a, v)
    if userdata:
        new.userdata = userdata
    if fixed_coefs is not None:
        for joint, coef in fixed_coefs.items():
            new.wrap_joint(joint, coef)
        return
    for typ, target, side, divisor, coef in path:
        if typ == mujoco.mjtWrap.mjWRAP_SITE:
            new.wrap_site(target)
        elif typ == mujoco.mjtWrap.mjWRAP_PULLEY:
            new.wrap_pulley(divisor)
        elif typ == mujoco.mjtWrap.mjWRAP_JOINT:
            new.wrap_joint(target, coef)
        else:
            new.wrap_geom(target, side or "")


def fix_affine_tendons(spec: mujoco.MjSpec, tol_m: float = ARM_TOLERANCE_M
                       ) -> tuple[mujoco.MjSpec, list[str]]:
    """Turn ``spec``'s affine spatial tendons into fixed tendons (in place); returns
    ``(spec, converted names)``.

    Tendon order, names and the actuators on them are kept (the tendons from the first
    converted one on are rebuilt in their order); every number is carried over at full
    precision (MjSpec edits, no XML round trip).
    """
    from mjx_finger.spec_edit import compile_spec

    m = compile_spec(spec.copy())
    fits = {name: fit for name, fit in tendon_affine_fits(m).items() if fit[2] <= tol_m}
    tendons = list(spec.tendons)
    names = [t.name for t in tendons]
    converted = [n for n in names if n in fits]
    if not converted:
        return spec, []
    for tendon in tendons[names.index(converted[0]):]:
        if tendon.name in fits:
            jac, c0, _ = fits[tendon.name]
            coefs = {m.joint(j).name: float(jac[m.jnt_dofadr[j]]) for j in range(m.njnt)
                     if jac[m.jnt_dofadr[j]] != 0.0}
            _rebuild(spec, tendon, coefs, c0)
        else:
            _rebuild(spec, tendon, None, 0.0)
    return spec, converted
