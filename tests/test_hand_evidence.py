"""The hand's committed evidence folders (``docs/hand_*``, :mod:`mjx_finger.hand.evidence`):
each press replays with plain C MuJoCo and meets the whole task, the variant (the shared belly
and its split, the moved key) is in its ``model.xml``, that file is what the code writes, and
tensions scaled down fail."""

import json
import shutil

import mujoco
import numpy as np
import pytest

from conftest import REPO
from experiments.hand_reach import shared_surgery
from mjx_finger.hand import evidence, tasks

DOCS = REPO / "docs"
STILL = tasks.PressTask(neighbour_still_deg=5.0)


def _rows(folder):
    return json.loads((folder / "verdicts.json").read_text())


def _scale_forces(folder, factor: float) -> None:
    """Scale every tension of ``folder``'s ``applied_forces.csv`` (the time column kept)."""
    path = folder / "applied_forces.csv"
    head, *lines = path.read_text().splitlines()
    rows = [[c[0], *(repr(factor * float(x)) for x in c[1:])] for c in (line.split(",") for line in lines)]
    path.write_text("\n".join([head, *(",".join(r) for r in rows)]) + "\n")


@pytest.mark.parametrize("name, count", [("hand_shared_flexor_sweep", 6), ("hand_reach", 2), ("hand_controllers", 3)])
def test_committed_hand_evidence_replays_and_weakened_tensions_fail(name, count, tmp_path, capsys):
    folder = DOCS / name
    rows = _rows(folder)
    assert len(rows) == count and all(r["verdict"] == "presses" for r in rows)
    assert evidence.check(folder) == 0
    assert f"{count} of {count} variants decided and verified" in capsys.readouterr().out
    copy = tmp_path / name
    shutil.copytree(folder, copy)
    for r in rows:
        _scale_forces(copy / r["folder"], 0.3)
    assert evidence.check(copy) == count  # every press falls short at 0.3 x its tensions


def test_committed_models_are_the_variants_the_code_writes():
    sf = DOCS / "hand_shared_flexor_sweep" / "shared_flexor_100000" / "model.xml"
    m = mujoco.MjModel.from_xml_path(str(sf))
    assert m.tendon_stiffness[m.tendon("FP_split").id] == 1e5
    assert m.actuator_gainprm[m.actuator("index_FP").id, 0] == 0.0  # the two FP actuators cut, one belly
    assert m.actuator_ctrlrange[m.actuator("FP_shared").id, 1] == 80.0
    assert sf.read_text() == evidence.evidence_spec(0.0, STILL, surgery=shared_surgery(1e5)).to_xml()
    reach = DOCS / "hand_reach" / "reach_still" / "model.xml"
    m = mujoco.MjModel.from_xml_path(str(reach))
    offset_m = m.body("index_key").pos[1] - m.body("index_base").pos[1]
    assert offset_m == pytest.approx(tasks.REACH_OFFSETS_M["index"], abs=1e-12)
    assert reach.read_text() == evidence.evidence_spec(0.0, STILL, key_offsets_m=tasks.REACH_OFFSETS_M).to_xml()
    junc = DOCS / "hand_juncturae_sweep" / "juncturae_1000" / "model.xml"
    assert junc.read_text() == evidence.evidence_spec(1000.0, STILL).to_xml()  # the juncturae sweep's, unchanged


def test_write_press_refuses_tensions_of_the_wrong_width(tmp_path):
    with pytest.raises(evidence.EvidenceError, match=r"ctrl_n must be \[steps, 10\]"):
        evidence.write_press(tmp_path / "v", 0.0, STILL, np.zeros((500, 9)), {"name": "v", "verdict": "presses"})
