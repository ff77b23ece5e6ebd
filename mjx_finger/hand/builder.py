"""Build the hand: fingers side by side on a palm, each from :mod:`finger_geometry`.

``python -m mjx_finger.hand.builder`` writes ``models/hand.xml`` (four fingers, each MCP with
flexion and ab/adduction, the interosseous split into radial and ulnar slips: 5 tendons a
finger).  The index is the thesis' finger (:meth:`FingerGeometry.thesis_index`); the middle,
ring and little fingers scale its phalanges by the ratios of their segment lengths to the
index's in Buchholz, Armstrong & Goldstein (1992), "Anthropometric data for describing the
kinematics of the human hand", Ergonomics 35(3) 993-1000 (:data:`BUCHHOLZ_1992_SEGMENT_RATIOS`;
``docs/hand.md``).  Element names are the finger's with the finger's name as a prefix
(``index_MCP``, ``middle_FP``, ...).
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys

import mujoco

from mjx_finger.model import constants as C
from mjx_finger.hand import finger_geometry as G

BUCHHOLZ_1992_SEGMENT_RATIOS: dict[str, tuple[float, float, float]] = {
    # proximal, middle, distal phalanx length as a fraction of hand length (Buchholz et al. 1992)
    "index": (0.245, 0.143, 0.097),
    "middle": (0.266, 0.170, 0.108),
    "ring": (0.244, 0.165, 0.107),
    "little": (0.204, 0.117, 0.093),
}
FINGERS: tuple[str, ...] = ("index", "middle", "ring", "little")
FINGER_SPACING_M = 0.047
"""Distance between neighbouring MCPs (m): one white key's width (23.5 mm) on the 2:1 replica."""
ABDUCTION_MODES = ("free", "locked", "none")
"""``free``: the second MCP hinge moves; ``locked``: it is held at 0 by a joint equality;
``none``: no second hinge (the planar finger)."""


def finger_geometry(name: str) -> G.FingerGeometry:
    """The geometry of finger ``name``: the thesis' index, the others scaled from it."""
    if name not in BUCHHOLZ_1992_SEGMENT_RATIOS:
        raise ValueError(f"unknown finger {name!r}; choose from {list(BUCHHOLZ_1992_SEGMENT_RATIOS)}")
    index = BUCHHOLZ_1992_SEGMENT_RATIOS["index"]
    ratios = tuple(r / i for r, i in zip(BUCHHOLZ_1992_SEGMENT_RATIOS[name], index))
    base = G.FingerGeometry.thesis_index()
    return base if name == "index" else base.scaled(ratios)


@dataclasses.dataclass(frozen=True)
class HandLayout:
    """Which fingers and how they sit (the builder's options)."""

    fingers: tuple[str, ...] = FINGERS
    spacing_m: float = FINGER_SPACING_M
    abduction: str = "free"
    split_io: bool = True

    def __post_init__(self):
        if not self.fingers or len(set(self.fingers)) != len(self.fingers):
            raise ValueError(f"fingers must be distinct names, got {self.fingers!r}")
        for f in self.fingers:
            finger_geometry(f)
        if self.abduction not in ABDUCTION_MODES:
            raise ValueError(f"abduction must be one of {ABDUCTION_MODES}, got {self.abduction!r}")
        if not self.spacing_m > 0:
            raise ValueError(f"spacing_m must be > 0, got {self.spacing_m}")


def finger_y_m(layout: HandLayout, i: int) -> float:
    """Sideways position (m) of finger ``i``'s MCP: the index at y = 0, the others at -y (a right
    hand, palm down, fingers along +x: the thumb's side, radial, is +y for every finger)."""
    return -i * layout.spacing_m


def build_hand_spec(layout: HandLayout = HandLayout()) -> mujoco.MjSpec:
    """The hand as an ``MjSpec`` (no keys, no couplings: :func:`mjx_finger.hand.model.load_hand`
    adds those)."""
    spec = G.new_spec("mjx_hand", timestep_s=0.001)
    world = spec.worldbody
    last_y = finger_y_m(layout, len(layout.fingers) - 1)  # the last finger's y (<= 0)
    # light and cameras on the index's (radial, +y) side, looking across the hand
    world.add_light(name="key_light", pos=[0.1, 0.6, 0.5], dir=[0, -1, -0.8], diffuse=[0.8, 0.8, 0.8])
    world.add_camera(name="side", pos=[0.07, 0.62, -0.04], xyaxes=[-1, 0, 0, 0, 0, 1], fovy=45.0)
    world.add_camera(name="oblique", pos=[0.45, 0.35 + last_y / 2, 0.25], xyaxes=[-0.6, 0.8, 0, -0.35, -0.26, 0.9],
                     fovy=45.0)
    palm = world.add_body(name="palm")
    palm.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[-0.045, last_y / 2, 0],
                  size=[0.03, abs(last_y) / 2 + 0.015, 0.009], material="bone", contype=0, conaffinity=0)
    for i, name in enumerate(layout.fingers):
        base = palm.add_body(name=f"{name}_base", pos=[0.0, finger_y_m(layout, i), 0.0])
        base.add_geom(name=f"{name}_metacarpal", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[-0.07, 0, 0, -0.012, 0, 0], size=[G.BONE_RADIUS_M * 1.1, 0, 0], material="bone",
                      contype=0, conaffinity=0)
        G.add_finger(spec, base, finger_geometry(name), prefix=f"{name}_",
                     abduction=layout.abduction != "none", split_io=layout.split_io)
        if layout.abduction == "locked":
            spec.add_equality(name=f"{name}_abd_lock", type=mujoco.mjtEq.mjEQ_JOINT, name1=f"{name}_MCP_abd",
                              objtype=mujoco.mjtObj.mjOBJ_JOINT)
    return spec


def phalanx_bodies(layout: HandLayout) -> tuple[str, ...]:
    return tuple(f"{f}_{b}" for f in layout.fingers for b in C.BODIES)


def write_hand_xml(out: pathlib.Path, layout: HandLayout = HandLayout()) -> pathlib.Path:
    """Write the hand's MJCF (full float precision) to ``out`` via a temporary file."""
    spec = build_hand_spec(layout)
    spec.compile()
    xml = G.full_precision_xml(spec, phalanx_bodies(layout))
    tmp = out.with_suffix(".xml.tmp")
    tmp.write_text(xml)
    tmp.replace(out)
    return out


def main(argv=None) -> int:
    import argparse

    root = pathlib.Path(__file__).resolve().parents[2]
    p = argparse.ArgumentParser(prog="python -m mjx_finger.hand.builder", description=__doc__.split("\n")[0])
    p.add_argument("--out", type=pathlib.Path, default=root / "models" / "hand.xml")
    args = p.parse_args(argv)
    print(f"wrote {write_hand_xml(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
