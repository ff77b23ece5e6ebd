"""A video of the hand: C-MuJoCo states rendered offscreen (the finger renderer's GL backend
choice and video writer, :mod:`mjx_finger.viz.render`), tendons coloured by tension (white 0 N to
red at the maximum) and the keys' depths written in the corner."""

from __future__ import annotations

import mujoco
import numpy as np

from mjx_finger.viz import render as finger_render


def hand_frames(m: mujoco.MjModel, qpos: np.ndarray, ctrl_n: np.ndarray, *, fps: float = 50.0, slowmo: float = 2.0,
                width: int = 800, height: int = 600, label: str = ""):
    """RGB frames ``[H, W, 3]`` of ``qpos [T, nq]`` (sample k at k dt) under ``ctrl_n [T, nu]``."""
    dt = m.opt.timestep
    n = int(len(qpos) * dt * fps * slowmo)
    d = mujoco.MjData(m)
    keys = [m.joint(j).name for j in range(m.njnt) if m.joint(j).name.endswith("_key")]
    opt = mujoco.MjvOption()
    opt.geomgroup[3] = 0  # the pulleys
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [0.08, 0.5 * float(m.body(m.nbody - 1).pos[1]) if keys else 0.07, -0.06]
    cam.distance, cam.azimuth, cam.elevation = 0.6, -130.0, -28.0  # from the radial (+y) side
    upper = np.maximum(m.actuator_ctrlrange[:, 1], 1e-9)
    rgba = m.tendon_rgba.copy()
    with finger_render.patched_gl_context():
        renderer = mujoco.Renderer(m, height=height, width=width)
        try:
            for i in range(n):
                k = min(len(qpos) - 1, int(round(i / (fps * slowmo) / dt)))
                d.qpos[:] = qpos[k]
                mujoco.mj_forward(m, d)
                for a in range(m.nu):  # tendon colour by tension (before the scene is built)
                    if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_TENDON:
                        continue
                    u = float(np.clip(ctrl_n[min(k, len(ctrl_n) - 1), a] / upper[a], 0, 1))
                    m.tendon_rgba[m.actuator_trnid[a, 0]] = [1.0, 1.0 - u, 1.0 - u, 1.0]
                renderer.update_scene(d, camera=cam, scene_option=opt)
                frame = renderer.render().copy()
                text = f"t {k * dt:.2f} s  " + "  ".join(
                    f"{j[:-4]} key {-1e3 * qpos[k, m.joint(j).qposadr[0]]:.1f} mm" for j in keys)
                finger_render.draw_text(frame, (label + "  " + text).strip(), 10, 10, 16)
                yield frame
        finally:
            renderer.close()
            m.tendon_rgba[:] = rgba


def write_hand_video(m: mujoco.MjModel, qpos, ctrl_n, path, *, fps: float = 50.0, **opts) -> int:
    """Write the frames of :func:`hand_frames` to ``path`` (.mp4 or .gif); the frame count."""
    return finger_render.write_video(hand_frames(m, qpos, ctrl_n, fps=fps, **opts), path, fps)
