"""Load the hand (``models/hand.xml`` or a built variant) with options, as the finger's
:func:`mjx_finger.model.finger.load_model` loads the finger: every option an argument, every variant an
``MjSpec`` edit."""

from __future__ import annotations

import math
import pathlib
from collections.abc import Mapping, Sequence

import mujoco

from mjx_finger.model import constants as C
from mjx_finger.hand import builder
from mjx_finger.hand.couplings import apply_hand_surgery
from mjx_finger.model.finger import (KEY_CONTACT_SOLREF, KEY_DAMPING_NS_M, KEY_FRICTION, KEY_HEIGHT_M, KEY_LENGTH_M,
                              KEY_MASS_KG, KEY_STOP_SOLREF, KEY_STROKE_M, MODELS_DIR, parse_spec)
from mjx_finger.model.spec_edit import ModelError, compile_spec

def _hand_xml() -> pathlib.Path:
    source = pathlib.Path(__file__).resolve().parents[2] / "models" / "hand.xml"
    return source if source.is_file() else MODELS_DIR / "hand.xml"


HAND_XML = _hand_xml()
"""``models/hand.xml``: the source checkout's beside this package when there is one, else the
installed package data."""
KEY_HALF_WIDTH_M = 0.021
"""Half the width of a key (m): 42 mm keys on the 47 mm pitch leave a 5 mm gap."""


def hand_fingers(spec_or_model) -> tuple[str, ...]:
    """The finger names of a hand spec or model, in order (``<name>_base`` bodies)."""
    if isinstance(spec_or_model, mujoco.MjModel):
        names = [spec_or_model.body(i).name for i in range(spec_or_model.nbody)]
    else:
        names = [b.name for b in spec_or_model.bodies]
    return tuple(n[: -len("_base")] for n in names if n.endswith("_base"))


def key_y_m(spec: mujoco.MjSpec, fingers: Sequence[str], offsets_m: Mapping[str, float] | None = None) -> dict[str, float]:
    """``{finger: y}`` of the keys under ``fingers`` (m, the hand's sideways axis): each finger's
    MCP position plus its offset in ``offsets_m`` (m along y; the fingers sit at -y of the index,
    so the index's key one key pitch away from the middle finger, radially, is ``{"index": 0.047}``).

    Raises :class:`ModelError` for an offset of a finger without a key, a non-finite offset, or
    two keys overlapping (centres closer than a key's width)."""
    offsets_m = dict(offsets_m or {})
    for f in fingers:
        if spec.body(f"{f}_base") is None:
            raise ModelError(f"the hand has no finger {f!r}; fingers: {list(hand_fingers(spec))}")
    for f, off in offsets_m.items():
        if f not in fingers:
            raise ModelError(f"key offset for {f!r}, which has no key; keys under {list(fingers)}")
        if isinstance(off, bool) or not (isinstance(off, (int, float)) and math.isfinite(off)):
            raise ModelError(f"key offset of {f!r} must be a finite number of metres, got {off!r}")
    ys = {f: float(spec.body(f"{f}_base").pos[1]) + float(offsets_m.get(f, 0.0)) for f in fingers}
    for a in fingers:
        for b in fingers:
            if a < b and abs(ys[a] - ys[b]) < 2 * KEY_HALF_WIDTH_M:
                raise ModelError(f"keys of {a!r} and {b!r} overlap: centres {1e3 * abs(ys[a] - ys[b]):.1f} mm apart, "
                                 f"a key is {2e3 * KEY_HALF_WIDTH_M:.0f} mm wide")
    return ys


def add_keys(spec: mujoco.MjSpec, fingers: Sequence[str], *, stroke_m: float = KEY_STROKE_M,
             mass_kg: float = KEY_MASS_KG, full_press_force_n: float = C.KEY_FULL_PRESS_FORCE_N,
             offsets_m: Mapping[str, float] | None = None) -> None:
    """A piano key under each of ``fingers`` (``<finger>_key``): the finger's key
    (:func:`mjx_finger.model.finger.add_piano_key`: the thesis' placement, a spring of 10 N at the bottom
    of the stroke, gravity-compensated, the same contact) at that finger's sideways position, moved
    sideways by ``offsets_m[finger]`` (m along y, :func:`key_y_m`)."""
    for name, value in (("stroke_m", stroke_m), ("mass_kg", mass_kg), ("full_press_force_n", full_press_force_n)):
        if not (value > 0 and math.isfinite(value)):
            raise ModelError(f"piano key {name} must be > 0, got {value}")
    half_h = KEY_HEIGHT_M / 2
    ys = key_y_m(spec, fingers, offsets_m)
    for f in fingers:
        y = ys[f]
        key = spec.worldbody.add_body(name=f"{f}_key", pos=[C.KEY_FRONT_X_M, y, C.KEY_TOP_Z_M], gravcomp=1.0)
        key.add_joint(name=f"{f}_key", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[-stroke_m, 0.0],
                      limited=mujoco.mjtLimited.mjLIMITED_TRUE, stiffness=[full_press_force_n / stroke_m, 0, 0],
                      springref=0.0, damping=[KEY_DAMPING_NS_M, 0, 0], solref_limit=list(KEY_STOP_SOLREF))
        key.add_geom(name=f"{f}_key_top", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[KEY_LENGTH_M / 2, 0.0, -half_h],
                     size=[KEY_LENGTH_M / 2, KEY_HALF_WIDTH_M, half_h], mass=mass_kg, rgba=[0.97, 0.97, 0.95, 1.0],
                     contype=0, conaffinity=1, condim=3, friction=[KEY_FRICTION, 0.005, 0.0001],
                     solref=list(KEY_CONTACT_SOLREF))
        pad = spec.geom(f"{f}_fingertip_pad")
        pad.contype, pad.conaffinity, pad.condim = 1, 0, 3
        pad.friction = [KEY_FRICTION, 0.005, 0.0001]
        pad.solref = list(KEY_CONTACT_SOLREF)


def load_hand_spec(path: str | pathlib.Path | None = None, *, fingers: Sequence[str] | None = None,
                   abduction: str | None = None, split_io: bool = True, piano_keys: bool | Sequence[str] = False,
                   key_stroke_m: float = KEY_STROKE_M, key_offsets_m: Mapping[str, float] | None = None,
                   juncturae_n_m: float = 0.0, surgery: Sequence[Mapping] = (),
                   timestep_s: float | None = None) -> mujoco.MjSpec:
    """The hand as an ``MjSpec`` with the options of :func:`load_hand` applied."""
    if fingers is None and abduction is None and split_io and path is None:
        spec = parse_spec(HAND_XML)
    elif path is not None:
        if fingers is not None or abduction is not None or not split_io:
            raise ModelError("give either a hand MJCF `path` or the builder's options (fingers, abduction, "
                             "split_io), not both")
        spec = parse_spec(pathlib.Path(path))
    else:
        layout = builder.HandLayout(fingers=tuple(fingers) if fingers is not None else builder.FINGERS,
                                    abduction=abduction or "free", split_io=split_io)
        spec = builder.build_hand_spec(layout)
    names = hand_fingers(spec)
    if not names:
        raise ModelError("the model has no `<finger>_base` bodies: it is not a hand (mjx_finger.hand.builder)")
    if timestep_s is not None:
        if not (timestep_s > 0 and math.isfinite(timestep_s)):
            raise ModelError(f"timestep_s must be > 0, got {timestep_s}")
        spec.option.timestep = timestep_s
    if piano_keys:
        add_keys(spec, names if piano_keys is True else list(piano_keys), stroke_m=key_stroke_m,
                 offsets_m=key_offsets_m)
    elif key_offsets_m:
        raise ModelError("key_offsets_m needs keys: load_hand(piano_keys=True, key_offsets_m=...)")
    mods = list(surgery)
    if juncturae_n_m:
        mods.insert(0, {"op": "juncturae", "stiffness_n_m": juncturae_n_m})
    apply_hand_surgery(spec, mods, names)
    return spec


def load_hand(path: str | pathlib.Path | None = None, **options) -> mujoco.MjModel:
    """Load the hand as a compiled ``mujoco.MjModel``.

    Args:
      path: a hand MJCF; default ``models/hand.xml`` (four fingers, ab/adduction free, the
        interosseous split).  Instead of a path, the builder's options build a variant:
      fingers: e.g. ``("index", "middle")`` (:data:`builder.FINGERS`, in this order sideways).
      abduction: ``"free"``, ``"locked"`` (a joint equality holds it at 0) or ``"none"``.
      split_io: the interosseous as radial and ulnar slips (default) or one IO.
      piano_keys: True (a key under every finger) or finger names; ``key_stroke_m`` its travel.
      key_offsets_m: ``{finger: offset}`` moves that finger's key sideways (m along y, the
        hand's sideways axis; the other fingers sit at -y of the index): ``{"index": 0.047}``
        is the key one pitch away from the middle finger (:func:`key_y_m`).
      juncturae_n_m: the juncturae's stiffness between neighbouring EDs (N/m; 0: none).
      surgery: hand ops (:mod:`mjx_finger.hand.couplings`), after the juncturae.
      timestep_s: the step (s), default 0.001.
    """
    return compile_spec(load_hand_spec(path, **options))


def finger_joints(m: mujoco.MjModel, finger: str) -> tuple[str, ...]:
    """The joints of ``finger`` in ``m``: MCP, (MCP_abd,) PIP, DIP."""
    names = [f"{finger}_{j}" for j in ("MCP", "MCP_abd", "PIP", "DIP")]
    return tuple(n for n in names if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0)


def key_qpos_index(m: mujoco.MjModel, finger: str) -> int:
    """Index into ``qpos`` of ``finger``'s key joint (its depth is ``-qpos``)."""
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{finger}_key")
    if j < 0:
        raise ModelError(f"the model has no key under {finger!r}: load_hand(piano_keys=True)")
    return int(m.jnt_qposadr[j])
