"""The model's mechanism options: each a few parameters added to the base free set.

A model is the base set (:data:`BASE`: viscous damping and Coulomb friction per joint, the
cross-validated set of the identification) plus any of :data:`MECHANISMS`; every parameter
outside the model stays at its thesis value, which switches its mechanism off.  The options:

* ``sheath``: constant tendon-sheath (capstan) friction per cell tendon, ``sheath_mu``;
* ``wrap``: capstan friction growing with the wrap angle over the finger's joints, one
  coefficient for the three tendons (``sheath_wrap_mu``); like every frictionloss it reverses
  with the sliding direction;
* ``fs``: an unmeasured constant FS tension (``fs_pretension_n``);
* ``stiffness``: passive joint stiffness toward straight, per joint (``stiffness_nm_rad``);
* ``mcp_arm``: FP's and ED's MCP moment arm changing linearly with the MCP angle (``mcp_arm_slope``);
* ``frame``: the capture system's frame, offset (2), rotation and scale, a parameter of the
  measurement, not of the finger;
* ``cells``: a constant offset per load cell (``offset_n``: the tension the cell does not see,
  e.g. friction or preload between the cell and the finger's first sheath);
* ``gains``: a gain per load cell (``gain``);
* ``mcp_arms``: a constant scale on each tendon's MCP moment arm (``arm_scale`` of IO, FP and ED
  at the MCP: the torque balance that holds the MCP extended).

Tendon compliance is not an option: the recordings drive the model with the measured
tensions, and a massless series spring passes its tension on unchanged, so it has no effect
on the replay by construction.
"""

from __future__ import annotations

from mjx_finger.real.identified import CROSSINGS, PARAM_SPECS, SysidError
from mjx_finger.sysid.freeset import CANDIDATES, FreeSet


def _each(k: str) -> tuple:
    return tuple((k, (i,)) for i in range(len(PARAM_SPECS[k].thesis)))


BASE = CANDIDATES["b_per_joint"]
"""Damping and Coulomb friction per joint (6 values)."""

MECHANISMS: dict[str, tuple] = {
    "sheath": _each("sheath_mu"),
    "wrap": _each("sheath_wrap_mu"),
    "fs": _each("fs_pretension_n"),
    "stiffness": _each("stiffness_nm_rad"),
    "mcp_arm": _each("mcp_arm_slope"),
    "frame": _each("frame_offset_mm") + _each("frame_rot_deg") + _each("frame_scale"),
    "cells": _each("offset_n"),
    "gains": _each("gain"),
    "mcp_arms": tuple(("arm_scale", (i,)) for i, (_, joint) in enumerate(CROSSINGS) if joint == "MCP"),
}
"""Mechanism option -> its parameter groups (one free value each)."""

STATE_DEPENDENT = ("wrap", "mcp_arm")
"""Options that act inside the step loop (:class:`mjx_finger.real.tendon_drive.DriveHookC`)."""


def parse_options(text: str) -> tuple[str, ...]:
    """``"sheath+frame"`` (or ``""``, ``"base"``) -> ``("sheath", "frame")``; unknown names raise."""
    opts = tuple(o for o in text.replace(",", "+").split("+") if o and o != "base")
    bad = [o for o in opts if o not in MECHANISMS]
    if bad:
        raise SysidError(f"unknown mechanism option(s) {bad}; choose from {'+'.join(MECHANISMS)}")
    return opts


def model_free_set(options=(), base: FreeSet = BASE) -> FreeSet:
    """The free set of the base plus the mechanism ``options`` (names of :data:`MECHANISMS`)."""
    opts = parse_options("+".join(options)) if not isinstance(options, str) else parse_options(options)
    name = "+".join((base.name,) + opts)
    groups = base.groups + tuple(g for o in opts for g in MECHANISMS[o])
    doc = base.doc + "".join(f"; {o}" for o in opts)
    return FreeSet(name, groups, doc)


def model_name(options) -> str:
    return "+".join(("base",) + tuple(options))
