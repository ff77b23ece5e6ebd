"""Load the finger MJCF and build variants of it through ``mujoco.MjSpec``.

Every option is an argument of :func:`load_model`; nothing is a module global.
Variants are MjSpec edits of the one ``models/finger.xml``, never copies of it.
"""

from __future__ import annotations

import importlib.resources
import math
import pathlib
import warnings
from collections.abc import Mapping, Sequence

import mujoco

from mjx_finger.model import constants as C
from mjx_finger.model.spec_edit import ModelError, check_keys, compile_spec, require_element, scale_moment_arm

def _models_dir() -> pathlib.Path:
    checkout = pathlib.Path(__file__).resolve().parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / "models" / "finger.xml").is_file():
        return checkout / "models"  # a source checkout: its own models/ (not another checkout's editable install)
    try:  # installed (wheel or editable): the package data
        return pathlib.Path(str(importlib.resources.files("mjx_finger.models")))
    except ModuleNotFoundError:  # a source checkout on PYTHONPATH, not installed: models/ beside
        source_models = pathlib.Path(__file__).resolve().parents[2] / "models"
        if (source_models / "finger.xml").is_file():
            return source_models
        raise ModuleNotFoundError(
            "mjx_finger's model files are missing: install the package (`pip install .` or the "
            "wheel) or run from a checkout that has models/finger.xml") from None


MODELS_DIR = _models_dir()
"""The model files (package data ``mjx_finger.models``: the repo's ``models/`` folder,
mapped into the package by ``pyproject.toml``; from a source checkout that is on
``PYTHONPATH`` but not installed, that ``models/`` folder itself): ``finger.xml``, the
identified sets."""
FINGER_XML = MODELS_DIR / "finger.xml"


def parse_spec(path: pathlib.Path) -> mujoco.MjSpec:
    if not path.exists():
        raise FileNotFoundError(
            f"MJCF file not found: {path}. Pass an existing file, or omit `path` to use the "
            f"bundled finger ({FINGER_XML})."
        )
    if not path.is_file():  # (MuJoCo would print a decoder warning, then fail)
        raise ModelError(f"{path} is not a file; --model takes an MJCF (.xml) file")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as err:  # MuJoCo's XML/compile errors
        raise ModelError(f"cannot parse MJCF {path}: {err}. Fix the XML (or regenerate it with "
                         f"`python models/build_finger.py`).") from err


KEY_STROKE_M = 0.02
"""Default key travel (m): a real key travels ~10 mm and the finger is a 2:1 replica."""
KEY_LENGTH_M = 0.12
"""Length of the key top along +x from its front edge (m)."""
KEY_HEIGHT_M = 0.04
"""Height of the key's box (m; a real key is about 2.5 cm, the finger is 2:1).  A thin box
lets a hard-pressed fingertip tunnel through it, once its pad is past the box's middle."""
KEY_MASS_KG = 0.05
KEY_DAMPING_NS_M = 10.0
"""The key's damping (N s/m): about critical for 50 g on a 500 N/m spring (2 sqrt(k m) = 10),
as a real key's felt makes it; lightly damped, key, contact and finger ring."""
KEY_CONTACT_SOLREF = (0.01, 1.0)
"""Key-fingertip contact softness: 10 ms time constant, critically damped.  The pad sinks
0.9 mm into the key at 10 N, so the contact force (and its gradient) grows smoothly over
about a millimetre.  5 ms rang: the light distal phalanx, the contact and the reflex's
one-step delay oscillated with a 6 ms period at the 2 ms keystroke step, and the
keystroke's loss jumped between runs that differed by 1e-15 N."""
KEY_FRICTION = 1.0
"""Sliding friction between the fingertip pad and the key top (skin on a key: about 0.5-1).
Frictionless, the finger slides off the key while it presses (the push has to be exactly
vertical), which no pianist's finger does."""
KEY_STOP_SOLREF = (0.002, 1.0)
"""The key's bottom (and top) stop: as stiff as the finger's joint limits (2 ms, the
shortest time constant MuJoCo keeps stable at a 1 ms step), so pressing harder than
the spring's 10 N barely moves the key past its stroke."""


def add_piano_key(spec: mujoco.MjSpec, *, stroke_m: float = KEY_STROKE_M, mass_kg: float = KEY_MASS_KG,
                  full_press_force_n: float = C.KEY_FULL_PRESS_FORCE_N, damping_ns_m: float = KEY_DAMPING_NS_M) -> None:
    """Add the piano key: a body on a vertical slide joint ``key`` with a spring.

    Placement (thesis): key top at z = -0.075 m, front edge at x = 0.075 m, extending
    in +x.  The spring stiffness is ``full_press_force_n / stroke_m`` (10 N at the
    bottom of the stroke), the joint range ``[-stroke_m, 0]`` is the key's travel
    (bottom and top stops).  The key is gravity-compensated, so it rests at its top
    stop without preload.  Only the fingertip pad collides with it (sliding friction ``KEY_FRICTION``).
    """
    for name, value in (("stroke_m", stroke_m), ("mass_kg", mass_kg), ("full_press_force_n", full_press_force_n)):
        if not (value > 0 and math.isfinite(value)):
            raise ModelError(f"piano key {name} must be > 0, got {value}")
    length, half_h = KEY_LENGTH_M, KEY_HEIGHT_M / 2
    key = spec.worldbody.add_body(name="key", pos=[C.KEY_FRONT_X_M, 0.0, C.KEY_TOP_Z_M], gravcomp=1.0)
    key.add_joint(name="key", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                  range=[-stroke_m, 0.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                  stiffness=[full_press_force_n / stroke_m, 0, 0], springref=0.0,
                  damping=[damping_ns_m, 0, 0], solref_limit=list(KEY_STOP_SOLREF))
    key.add_geom(name="key_top", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[length / 2, 0.0, -half_h],
                 size=[length / 2, 0.015, half_h], mass=mass_kg, rgba=[0.97, 0.97, 0.95, 1.0],
                 contype=0, conaffinity=1, condim=3, friction=[KEY_FRICTION, 0.005, 0.0001],
                 solref=list(KEY_CONTACT_SOLREF))
    key.add_site(name="key_top", pos=[length / 2, 0.0, 0.0], size=[0.002, 0, 0])
    pad = spec.geom("fingertip_pad")
    if pad is None:
        raise ModelError("the model has no geom 'fingertip_pad' to press the key with")
    pad.contype = 1
    pad.conaffinity = 0
    pad.condim = 3
    pad.friction = [KEY_FRICTION, 0.005, 0.0001]
    pad.solref = list(KEY_CONTACT_SOLREF)


FIRM_CONTACT_IMPRATIO = 10.0
"""The ratio of frictional to normal constraint impedance of a firm contact (:func:`firm_contact`)."""
FIRM_CONTACT_ITERATIONS = 50
"""The constraint solver's iterations (and line-search iterations) with a firm contact: the
elliptic cone's Newton solve does not converge in the finger model's 4, and an unconverged
solve can blow up (a weak finger's press reached a key 150 mm down).  The solver stops at its
tolerance, so most steps take a few."""
FIRM_CONTACT_NOSLIP_ITERATIONS = 10
"""Iterations of MuJoCo's no-slip pass with a firm contact: after the main solve it takes out the
friction constraints' residual slip (the soft model's creep), within the friction cone."""


def firm_contact(spec: mujoco.MjSpec, *, impratio: float = FIRM_CONTACT_IMPRATIO,
                 iterations: int = FIRM_CONTACT_ITERATIONS,
                 noslip_iterations: int = FIRM_CONTACT_NOSLIP_ITERATIONS) -> None:
    """Make the contacts' friction hold still: MuJoCo's elliptic friction cone with frictional
    impedance ``impratio`` times the normal one and ``noslip_iterations`` of its no-slip pass (the
    settings MuJoCo's documentation gives for contacts that must not slip, as in grasping).

    With the default pyramidal cone and ratio 1, MuJoCo's soft friction lets a pad under a steady
    sideways load creep, so a posture that holds the key only with the help of friction slowly
    slides off it.  A real fingertip on a key holds by static friction up to its coefficient,
    which is what the static bound (:mod:`mjx_finger.surgery.certificate`) assumes.  The options
    are global (``<option cone="elliptic" impratio=... iterations=... noslip_iterations=...>``);
    the joint limits and the key's stops are not friction constraints and do not change.  C
    MuJoCo only: MJX has no no-slip pass.
    """
    if not (impratio >= 1 and math.isfinite(impratio)):
        raise ModelError(f"firm contact impratio must be a finite number >= 1, got {impratio}")
    for name, value, least in (("iterations", iterations, 1), ("noslip_iterations", noslip_iterations, 0)):
        if not (isinstance(value, int) and value >= least):
            raise ModelError(f"firm contact {name} must be an integer >= {least}, got {value!r}")
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = float(impratio)
    spec.option.iterations = max(int(spec.option.iterations), iterations)
    spec.option.ls_iterations = max(int(spec.option.ls_iterations), iterations)
    spec.option.noslip_iterations = int(noslip_iterations)


def _set_damping(spec: mujoco.MjSpec, joint: str, damping_nms: float) -> None:
    old = spec.joint(joint).damping
    spec.joint(joint).damping = [damping_nms, *old[1:]]


def _set_mass(body, mass_kg: float) -> None:
    """A phalanx's mass; its inertia scales along (a rod's m*l^2/12)."""
    ratio = mass_kg / body.mass
    body.mass = mass_kg
    body.inertia = [i * ratio for i in body.inertia]


def load_spec(
    path: str | pathlib.Path | None = None,
    *,
    piano_key: bool = False,
    key_stroke_m: float = KEY_STROKE_M,
    key_mass_kg: float = KEY_MASS_KG,
    damping_nms: Mapping[str, float] | None = None,
    masses_kg: Mapping[str, float] | None = None,
    damping_scale: float = 1.0,
    mass_scale: float = 1.0,
    joint_range_deg: Mapping[str, tuple[float, float]] | None = None,
    moment_arm_scale: Mapping[str | tuple[str, str], float] | None = None,
    max_force_n: Mapping[str, float] | None = None,
    timestep_s: float | None = None,
    refsafe: bool = True,
    surgery: Sequence[Mapping] = (),
    fixed_tendons: bool = False,
    split_ed: bool = True,
) -> mujoco.MjSpec:
    """The finger as an editable ``MjSpec``, with the options of :func:`load_model` applied."""
    spec = parse_spec(pathlib.Path(path) if path is not None else FINGER_XML)
    for name in C.TENDONS:
        require_element(spec, "tendon", name)
        require_element(spec, "actuator", name)
    for name in C.JOINTS:
        require_element(spec, "joint", name)

    if timestep_s is not None:
        if not (timestep_s > 0 and math.isfinite(timestep_s)):
            raise ModelError(f"timestep_s must be > 0, got {timestep_s}")
        spec.option.timestep = timestep_s
    if not refsafe:
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)
        step = spec.option.timestep
        soft = {j.name: float(j.solref_limit[0]) for j in spec.joints if 0 < j.solref_limit[0] < step}
        if soft:
            warnings.warn(f"refsafe=False with joint-limit time constants {soft} (s) below the timestep {step} s: "
                          "the limits may go unstable (a 5 ms grasp: 21.8 mm RMSE off a 0.1 ms run, 11.9 mm with "
                          "refsafe); use a timestep no longer than the time constant or keep refsafe=True",
                          stacklevel=3)
    if damping_nms:
        check_keys("joint(s) in damping_nms", damping_nms, C.JOINTS)
        for joint, value in damping_nms.items():
            if not (value >= 0 and math.isfinite(value)):
                raise ModelError(f"damping for {joint} must be >= 0 N*m*s/rad, got {value}")
            _set_damping(spec, joint, float(value))
    if masses_kg:
        check_keys("body(ies) in masses_kg", masses_kg, C.BODIES)
        for body_name, mass in masses_kg.items():
            if not (mass > 0 and math.isfinite(mass)):
                raise ModelError(f"mass of {body_name} must be > 0 kg, got {mass}")
            _set_mass(spec.body(body_name), float(mass))
    for name, factor in (("damping_scale", damping_scale), ("mass_scale", mass_scale)):
        if not (factor > 0 and math.isfinite(factor)):
            raise ModelError(f"{name} must be a factor > 0, got {factor}")
    if damping_scale != 1.0:
        for joint in C.JOINTS:
            _set_damping(spec, joint, float(spec.joint(joint).damping[0]) * damping_scale)
    if mass_scale != 1.0:
        for body_name in C.BODIES:
            body = spec.body(body_name)
            _set_mass(body, float(body.mass) * mass_scale)
    if joint_range_deg:
        check_keys("joint(s) in joint_range_deg", joint_range_deg, C.JOINTS)
        for joint, (lo, hi) in joint_range_deg.items():
            if not lo < hi:
                raise ModelError(f"joint range of {joint} must have lower < upper, got ({lo}, {hi})")
            spec.joint(joint).range = [math.radians(lo), math.radians(hi)]
    if moment_arm_scale:
        for key, scale in moment_arm_scale.items():
            if isinstance(key, str) and key in C.TENDONS:
                for joint in C.JOINTS:
                    if key in C.MOMENT_ARMS_M[joint] or (key == "ED" and joint == "DIP"):
                        scale_moment_arm(spec, key, joint, scale)
            elif isinstance(key, tuple) and len(key) == 2:
                scale_moment_arm(spec, key[0], key[1], scale)
            else:
                raise ModelError(f"moment_arm_scale key {key!r}: use a tendon name {C.TENDONS} "
                                 f"or a (tendon, joint) pair such as ('FP', 'MCP')")
    if max_force_n:
        check_keys("tendon(s) in max_force_n", max_force_n, C.TENDONS)
        for tendon, value in max_force_n.items():
            if not (value > 0 and math.isfinite(value)):
                raise ModelError(f"max force of {tendon} must be > 0 N, got {value}")
            spec.actuator(tendon).ctrlrange = [0.0, float(value)]
    if piano_key:
        add_piano_key(spec, stroke_m=key_stroke_m, mass_kg=key_mass_kg)
    if surgery:
        from mjx_finger.model.surgery_ops import apply_surgery

        apply_surgery(spec, surgery)
    if fixed_tendons:
        from mjx_finger.model.fixed_tendons import fix_affine_tendons

        spec, _ = fix_affine_tendons(spec, split=split_ed)
    return spec


def load_model(path: str | pathlib.Path | None = None, **options) -> mujoco.MjModel:
    """Load the finger as a compiled ``mujoco.MjModel``.

    Args:
      path: an MJCF file; default ``models/finger.xml``.
      piano_key: add the piano key (see :func:`add_piano_key`); ``key_stroke_m``
        (default 0.02 m) and ``key_mass_kg`` (0.05 kg) set its travel and mass.
      damping_nms: ``{"MCP": 0.1, ...}`` joint damping overrides (N*m*s/rad).
      masses_kg: ``{"proximal": 0.15, ...}`` phalanx masses (kg); inertia scales along.
      damping_scale, mass_scale: factors on every joint's damping and every phalanx's
        mass (and inertia), after the overrides above (default 1: the nominal finger;
        1.2: the heavier, more damped finger of the policy's robustness test).
      joint_range_deg: ``{"PIP": (-40, 120), ...}`` flexion limits (degrees).
      moment_arm_scale: ``{"FP": 1.2}`` (every joint of a tendon) or
        ``{("FP", "MCP"): 0.5}`` (one crossing): multiplies the pulley radius.
      max_force_n: ``{"FS": 20.0}`` upper actuator limits (N).
      timestep_s: the simulation/control step (s), default 0.001.
      refsafe: MuJoCo's integrator safety (default True): every constraint's solref
        time constant is raised to at least 2 timesteps.  The joint limits' is 2 ms
        (``solreflimit``), so from a 1 ms step on the limits get softer than the
        MJCF says (at 2 ms: 4 ms).  False keeps the MJCF's time constants: a 2 ms
        step is then 0.37 mm RMSE off the 0.1 ms trajectory instead of 1.45 mm
        (grasp, the CTRNN's forces; ``docs/benchmarks.md``).  A step longer than a
        time constant (5 ms) makes it worse (21.8 vs 11.9 mm) and warns.
        Under tendons pressing a joint hard into its limit (the thesis CTRNN's 40 N
        start) a 2 ms step without the clamp is chaotic (1e-13 rad at the start ->
        0.013 rad): its gradients depend on rounding there.
      surgery: tendon modifications, applied last, e.g. ``[{"op": "cut", "tendon": "FS"}]``
        (``mjx_finger.model.surgery_ops`` lists the operations).
      fixed_tendons: replace every spatial tendon whose moment arms are constant over
        the joint ranges (the pulley-routed FS, IO, FP; measured on the model as built,
        after the other options) by the equivalent MuJoCo fixed tendon
        (:mod:`mjx_finger.model.fixed_tendons`): the same dynamics, a cheaper step (``docs/benchmarks.md``).
        Their lengths then carry a constant offset and the renderer does not draw them.
        The ED is split first (``split_ed``, default True;
        :func:`mjx_finger.model.fixed_tendons.split_ed`): its M-string becomes a fixed tendon, its
        T-strings the spatial tendon ``ED_T`` with an actuator ``ED_T`` of its own, so the
        model has 5 actuators; every function of the package takes the four tensions and
        maps them (``fixed_tendons.ctrl_from_forces``).  Another 1.3x on the gradient.

    Raises:
      FileNotFoundError: ``path`` does not exist.
      ModelError: malformed MJCF, missing finger elements, or an invalid option.
    """
    return compile_spec(load_spec(path, **options))
