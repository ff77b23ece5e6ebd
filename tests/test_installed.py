"""The package as a user gets it: a wheel installed into a fresh virtual environment, used
from another folder (load, roll out, one training step, a video), quietly.

The fresh environment gets the wheel itself with ``--no-deps``; its dependencies come from
the development environment through a ``.pth`` line (a site folder added to ``sys.path``,
whose own ``.pth`` files, the editable install among them, are *not* run), so the test
checks what the wheel carries, not what the registry serves.  (The full install from the
registry, dependencies included, is the README's first command.)
"""

import json
import pathlib
import subprocess
import sys
import sysconfig
import zipfile

import numpy as np
import pytest

from conftest import JAX_CACHE_DIR, REPO

NOISE = ("Failed to import warp", "Failed to import mujoco_warp", "os.fork() was called", "Traceback")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(python, bin_dir, elsewhere)``: the fresh environment's interpreter and scripts, and a
    folder outside the repo to run them from."""
    tmp = tmp_path_factory.mktemp("installed")
    wheels = tmp / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(wheels), str(REPO)], check=True, capture_output=True)
    (wheel,) = wheels.glob("mjx_finger-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
                    str(wheel)], check=True, capture_output=True)
    site = pathlib.Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                       check=True, capture_output=True, text=True).stdout.strip())
    (site / "_dev_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return python, venv / "bin", elsewhere, wheel


def test_the_wheel_holds_only_the_package_with_its_model_files(installed):
    *_, wheel = installed
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names}
    assert top == {"mjx_finger", wheel.name.split("-")[0] + "-" + wheel.name.split("-")[1] + ".dist-info"}
    for f in ("mjx_finger/models/finger.xml", "mjx_finger/models/finger_identified.xml",
              "mjx_finger/models/identified_params.json", "mjx_finger/train/loop.py"):
        assert f in names, f
    assert not any(n.startswith("train/") for n in names)


def test_installed_package_loads_and_rolls_out_from_another_folder(installed):
    python, _, elsewhere, _ = installed
    code = ("import mjx_finger, numpy as np\n"
            "from mjx_finger.model.finger import load_model, MODELS_DIR\n"
            "from mjx_finger.sim.rollout import rollout_c\n"
            "m = load_model(); tr = rollout_c(m, np.tile([0, 0, 10.0, 0], (200, 1)))\n"
            "print(MODELS_DIR); print(tr.tip_xz_m[-1].tolist())\n")
    out = subprocess.run([str(python), "-c", code], cwd=elsewhere, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    models_dir, tip = out.stdout.strip().splitlines()[-2:]
    assert "site-packages" in models_dir and str(REPO) not in models_dir
    # the installed package simulates what the checkout does, not only something finite
    from mjx_finger.model.finger import load_model
    from mjx_finger.sim.rollout import rollout_c

    here = rollout_c(load_model(), np.tile([0, 0, 10.0, 0], (200, 1))).tip_xz_m[-1]
    np.testing.assert_allclose(json.loads(tip), np.asarray(here), rtol=0, atol=1e-12)
    assert not any(n in out.stdout + out.stderr for n in NOISE), out.stdout + out.stderr


@pytest.mark.xdist_group("tests/test_train.py")  # test_train's program (its XLA compile; the installed source traces anew)
def test_installed_command_trains_one_step_and_writes_a_video(installed, tmp_path):
    python, bin_dir, elsewhere, _ = installed
    reference = elsewhere / "flex.csv"  # tests/test_train.py's small reference (the same content)
    t = np.linspace(0, 0.15, 16)
    reference.write_text("time,mcp,pip,dip\n" + "\n".join(
        f"{ti},{20 * ti / 0.15},{30 * ti / 0.15},{10 * ti / 0.15}" for ti in t) + "\n")
    run = tmp_path / "run"
    out = subprocess.run([str(bin_dir / "mjx-finger"), "train", "custom", "--reference", str(reference),
                          "--steps", "1", "--out", str(run), "--cache-dir", JAX_CACHE_DIR, "--quiet"],
                         cwd=elsewhere, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["steps"] == 1
    # the installed command trains what the checkout trains (the same command, in this process):
    # the same losses and fingertip RMSE (measured: equal to the last bit; a finger.xml with one
    # joint's damping 1e-6 relative off moves the RMSE by 8.8e-7 relative)
    from mjx_finger.cli import main as checkout_cli

    here_run = tmp_path / "checkout"
    assert checkout_cli(["train", "custom", "--reference", str(reference), "--steps", "1", "--out", str(here_run),
                         "--cache-dir", JAX_CACHE_DIR, "--quiet", "--no-video"]) == 0
    here = json.loads((here_run / "metrics.json").read_text())
    print(f"\nfingertip RMSE after one step: installed {metrics['fingertip_rmse_m']!r} m, checkout "
          f"{here['fingertip_rmse_m']!r} m")
    assert metrics["fingertip_rmse_m"] == pytest.approx(here["fingertip_rmse_m"], rel=1e-11, abs=0), (
        metrics["fingertip_rmse_m"], here["fingertip_rmse_m"])
    losses = json.loads((run / "losses.json").read_text())
    assert losses == pytest.approx(json.loads((here_run / "losses.json").read_text()), rel=1e-11, abs=0), losses
    assert "video.mp4" in metrics["files"] and (run / "video.mp4").stat().st_size > 1000
    import imageio.v3 as iio

    frames = iio.imread(run / "video.mp4")
    assert frames.ndim == 4 and frames.shape[0] >= 2 and frames.std() > 1.0  # frames that show something
    assert not any(n in out.stdout + out.stderr for n in NOISE), out.stdout + out.stderr
    help_ = subprocess.run([str(bin_dir / "mjx-finger"), "--help"], cwd=elsewhere, capture_output=True, text=True)
    assert help_.returncode == 0 and all(c in help_.stdout for c in ("train", "replay", "sysid", "study", "render"))
    # the surgery study from the installed package: a variant the certificate decides (C MuJoCo, seconds)
    study = tmp_path / "study.json"
    study.write_text(json.dumps({"name": "one", "variants": [
        {"name": "FS FP cut", "surgery": [{"op": "cut", "tendon": "FS"}, {"op": "cut", "tendon": "FP"}]}]}))
    decided = subprocess.run([str(bin_dir / "mjx-finger"), "study", str(study), "--out", str(tmp_path / "study"),
                              "--no-video", "--quiet"], cwd=elsewhere, capture_output=True, text=True, timeout=600)
    assert decided.returncode == 0, decided.stderr
    assert json.loads((tmp_path / "study" / "verdicts.json").read_text())[0]["verdict"] == "cannot"
