"""Several processes through jax.distributed (mjx_finger.distributed, local_cluster): the flags,
a killed process, and two processes' study and policy losses against one process's."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import JAX_CACHE_DIR, REPO

PROBE = REPO / "tests" / "distributed_probe.py"
RUN_TIMEOUT_S = 420
"""Most seconds a two-process run of a test may take (then it and its processes are killed)."""


def _launch(args, timeout_s=RUN_TIMEOUT_S, cwd=None, tmpdir=None):
    """Run ``args`` (a launcher: its processes die with it) with a timeout; the completed process."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if tmpdir is not None:  # where the processes other than 0 keep their scratch folders
        tmpdir.mkdir(parents=True, exist_ok=True)
        env["TMPDIR"] = str(tmpdir)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=cwd)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()  # the launcher's processes get SIGKILL with it (PR_SET_PDEATHSIG)
        out, err = proc.communicate()
        pytest.fail(f"{' '.join(map(str, args))} ran past {timeout_s} s\n{out[-2000:]}\n{err[-4000:]}")
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def _probe(*args, n=2, timeout_s=90):
    code = ("import sys; from mjx_finger.local_cluster import run_local; "
            f"sys.exit(run_local(sys.argv[1], sys.argv[2:], {n}, program=[sys.executable, {str(PROBE)!r}]))")
    return _launch([sys.executable, "-c", code, *args], timeout_s=timeout_s)


# --------------------------------------------------------------------------- the flags


def test_flags_and_environment_and_their_errors():
    import argparse

    from mjx_finger import distributed as D

    ap = argparse.ArgumentParser()
    D.add_arguments(ap)
    parse = lambda argv, env=None: D.config_from_args(ap.parse_args(argv), environ=env or {})  # noqa: E731
    assert not parse([]).enabled
    c = parse(["--coordinator", "h:1234", "--num-processes", "4", "--process-id", "3"])
    assert (c.coordinator, c.num_processes, c.process_id) == ("h:1234", 4, 3)
    env = {D.ENV_COORDINATOR: "node0:999", D.ENV_NUM_PROCESSES: "2", D.ENV_PROCESS_ID: "1"}
    assert (parse([], env).coordinator, parse([], env).process_id) == ("node0:999", 1)
    assert parse(["--process-id", "0"], env).process_id == 0  # the flag wins
    assert parse(["--coordinator", "auto"]).coordinator == "auto"
    assert not parse(["--local-processes", "2"], env).enabled  # its own coordinator, not the environment's
    for argv, env_, message in [
            (["--coordinator", "nohost"], {}, "HOST:PORT"),
            (["--coordinator", "h:1"], {}, "needs --num-processes"),
            (["--coordinator", "h:1", "--num-processes", "2", "--process-id", "2"], {}, "0..1"),
            (["--num-processes", "2"], {}, "need --coordinator"),
            (["--local-processes", "0"], {}, ">= 1"),
            (["--local-processes", "2", "--coordinator", "h:1"], {}, "leave out --coordinator"),
            ([], {D.ENV_COORDINATOR: "h:1", D.ENV_NUM_PROCESSES: "two", D.ENV_PROCESS_ID: "0"}, "integer")]:
        with pytest.raises(D.DistributedError, match=message):
            parse(argv, env_)


def test_bad_flags_are_one_line_errors_before_anything_runs(tmp_path, capsys):
    from mjx_finger.policy.training_cli import main_policy
    from mjx_finger.surgery.study import main as study_main

    assert main_policy(["--out", str(tmp_path / "p"), "--coordinator", "h:x"]) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0
    study = REPO / "studies" / "keystroke_surgery.json"
    assert study_main([str(study), "--out", str(tmp_path / "s"), "--local-processes", "2"]) == 2  # press mode
    err = capsys.readouterr().err
    assert "like-before" in err and err.strip().count("\n") == 0
    assert not (tmp_path / "p").exists() and not (tmp_path / "s").exists()


def test_child_commands_replace_the_local_flag():
    from mjx_finger.local_cluster import child_commands

    cmds = child_commands("policy", ["--out", "o", "--local-processes", "2", "--steps", "3"], 2, 5555)
    assert [c[3:] for c in cmds] == [
        ["policy", "--out", "o", "--steps", "3", "--coordinator", "127.0.0.1:5555", "--num-processes", "2",
         "--process-id", str(i)] for i in range(2)]


# --------------------------------------------------------------------------- a killed process


@pytest.mark.parametrize("mode", ["collective", "sleep"])
def test_a_killed_process_is_one_line_on_the_others(mode):
    """Process 1 SIGKILLs itself: in a collective the survivor fails at once, without one only
    the heartbeat tells (--peer-timeout 3); either way one ``error:`` line, exit code 75, and
    the launcher names the dead process."""
    from mjx_finger.distributed import PEER_LOST_EXIT_CODE

    r = _probe(mode, "--steps", "200", "--die", "1", "--at", "3", "--peer-timeout", "3")
    assert r.returncode != 0
    assert "error: process 1 of 2 was killed by SIGKILL" in r.stderr, r.stderr[-3000:]
    ours = [line for line in r.stderr.splitlines() if line.startswith("error: process 0:")]
    assert len(ours) == 1, r.stderr[-3000:]
    assert ("heartbeat" in ours[0]) if mode == "sleep" else ("another process is gone" in ours[0])
    assert f"(0: exited with code {PEER_LOST_EXIT_CODE})" in r.stderr  # it left through that line
    assert "Check failure stack trace" not in r.stderr  # left before JAX's shutdown barrier aborted


# --------------------------------------------------------------------------- the same numbers


STUDY = {"name": "four", "variants": [
    {"name": "intact", "surgery": []},
    {"name": "FS cut", "surgery": [{"op": "cut", "tendon": "FS"}]},
    {"name": "FS weak", "surgery": [{"op": "weaken", "tendon": "FS", "scale": 0.02}]},
    {"name": "FP weak", "surgery": [{"op": "weaken", "tendon": "FP", "scale": 0.5}]}]}
STUDY_ARGS = ["--mode", "like-before", "--task", "grasp", "--dt", "0.02", "--steps", "3", "--optimizer", "adam",
              "--gradient", "inline", "--quiet", "--cache-dir", JAX_CACHE_DIR]
"""The variants share one structure (one vmapped batch, 2 lanes a process); Adam and the inline
gradient keep the compile short (an L-BFGS study: docs/benchmarks.md, "Several processes")."""


def test_a_four_variant_study_on_two_processes_equals_one_process(tmp_path):
    """The 4 variants (one structure: one vmapped batch, 2 lanes per process) trained by two
    processes: every variant's losses equal one process's to 1e-9; only process 0 wrote."""
    from mjx_finger.surgery import study as S

    path = tmp_path / "four.json"
    path.write_text(json.dumps(STUDY))
    one = S.run_study(S.load_study(path), tmp_path / "one", task="grasp", dt_s=0.02, steps=3, vmap=True,
                      optimizer="adam", gradient="inline", progress=False, cache_dir=JAX_CACHE_DIR)
    r = _launch([sys.executable, "-m", "mjx_finger.cli", "study", str(path), "--out", str(tmp_path / "two"),
                 *STUDY_ARGS, "--local-processes", "2"], tmpdir=tmp_path / "tmp")
    assert r.returncode == 0, r.stderr[-4000:]
    two = json.loads((tmp_path / "two" / "study.json").read_text())
    assert len(two["groups"]) == 1 and len(two["groups"][0]) == 4  # one batch over both processes
    for a, b in zip(one["variants"], two["variants"]):
        la, lb = (json.loads((d / a["slug"] / "losses.json").read_text()) for d in (tmp_path / "one", tmp_path / "two"))
        assert len(la) == len(lb) >= 3
        np.testing.assert_allclose(lb, la, rtol=0, atol=1e-9)
        assert abs(a["final_loss"] - b["final_loss"]) <= 1e-9
    curves = [json.loads((tmp_path / "one" / v["slug"] / "losses.json").read_text()) for v in one["variants"]]
    assert curves[0] != curves[1]  # the lanes differ (FS cut is not intact): a mixed-up gather would show
    assert not list((tmp_path / "two").glob("checkpoint-*"))  # removed once the variants were written
    assert not list((tmp_path / "tmp").iterdir())  # process 1 wrote into a scratch folder, then removed it


POLICY = dict(n_train=4, n_test=2, hidden=4, bc_steps=0, steps=3, batch=2, window_steps=30, gradient="inline")
"""Small and quick to compile (the inline rule: about half the jacobian rule's compile time); no
behaviour cloning (each process would clone alike: nothing of it is split)."""


def test_three_policy_steps_on_two_processes_equal_one_process_and_resume(tmp_path):
    """3 policy-gradient steps, the batch split over two processes, stopped after step 2 and
    resumed (process 1 gets the checkpoint through the coordinator): the losses equal one
    process's to 1e-9, and so does the held-out evaluation process 0 wrote."""
    from mjx_finger.policy.training import PolicyConfig, train_policy

    one = train_policy(PolicyConfig(out=str(tmp_path / "one"), cache_dir=JAX_CACHE_DIR, **POLICY), progress=False)
    flags = [x for k, v in POLICY.items() for x in (f"--{k.replace('_', '-')}", str(v))]
    base = [sys.executable, "-m", "mjx_finger.cli", "policy", *flags, "--quiet", "--cache-dir", JAX_CACHE_DIR,
            "--out", str(tmp_path / "two"), "--local-processes", "2"]
    r = _launch([*base, "--stop-after-steps", "2"])
    assert r.returncode == 0 and "continue with --resume" in r.stdout, r.stderr[-4000:]
    saved = json.loads((tmp_path / "two" / "checkpoint.json").read_text())["state"]["state"]
    assert saved["step"] == 2 and not (tmp_path / "two" / "metrics.json").exists()
    r = _launch([*base, "--resume"])
    assert r.returncode == 0, r.stderr[-4000:]
    two = json.loads((tmp_path / "two" / "metrics.json").read_text())
    assert len(one["apg_losses"]) == len(two["apg_losses"]) == 3
    np.testing.assert_allclose(two["apg_losses"], one["apg_losses"], rtol=0, atol=1e-9)
    assert r.stdout.count("policy-gradient losses:") == 1  # process 0 reports, the other is silent
    np.testing.assert_allclose(two["heldout_rmse_mm"], one["heldout_rmse_mm"], rtol=0, atol=1e-6)


def test_the_launcher_reports_the_cause_not_its_consequence():
    """A peer killed by a signal is the cause; the others' PEER_LOST exits follow from it, in
    whichever order the launcher sees them end."""
    from mjx_finger.distributed import PEER_LOST_EXIT_CODE
    from mjx_finger.local_cluster import first_cause

    assert first_cause([(0, PEER_LOST_EXIT_CODE), (1, -9)]) == (1, -9)
    assert first_cause([(0, PEER_LOST_EXIT_CODE), (1, 2), (2, None)]) == (1, 2)
    assert first_cause([(0, 0), (1, None)]) is None
