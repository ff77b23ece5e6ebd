"""Scratch (stop 18): what the batched float64 MJX forward spends its time on (GPU):
model options changed one at a time, the trajectory change each costs against the default."""
import copy, json, sys, pathlib
ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT)); sys.path.insert(0, str(ROOT / "bench"))
import forward_rollout as F
import gradient_iteration as G
import jax, jax.numpy as jnp, mujoco
from mjx_finger.model import load_model
from mjx_finger.sim import rollout, to_mjx

n = int(sys.argv[1]); out_path = sys.argv[2]
base = load_model()
def opt(**kw):
    m = copy.copy(base)
    for k, v in kw.items():
        if k == "disable":
            m.opt.disableflags |= v
        else:
            setattr(m.opt, k, v)
    return m
variants = {"default": base, "ls_iterations2": opt(ls_iterations=2), "ls_iterations1": opt(ls_iterations=1),
            "no_eulerdamp": opt(disable=mujoco.mjtDisableBit.mjDSBL_EULERDAMP),
            "no_constraint (attribution only)": opt(disable=mujoco.mjtDisableBit.mjDSBL_CONSTRAINT),
            "no_spring_damper (attribution only)": opt(disable=mujoco.mjtDisableBit.mjDSBL_SPRING | mujoco.mjtDisableBit.mjDSBL_DAMPER)}
f = jnp.asarray(F.force_batch(n))
res = {"n": n, "devices": [str(d) for d in jax.devices()]}
ref = None
for name, m in variants.items():
    mx = to_mjx(m)
    fn = jax.jit(jax.vmap(lambda f, mx=mx: rollout(mx, f).tip_xz_m))
    t = G.time_calls({"b": lambda: fn(f)}, repeats=3)["b"]
    tip = fn(f)
    if ref is None:
        ref = tip
    err = float(jnp.sqrt(jnp.mean((tip - ref) ** 2)) * 1e3)
    res[name] = {"median_s": t["median_s"], "first_s": t["first_s"], "steps_per_s": n * 1000 / t["median_s"], "tip_rmse_vs_default_mm": err}
    print(f"{name}: {n * 1000 / t['median_s']:.3g} steps/s ({t['median_s']:.2f} s), tip RMSE vs default {err:.3g} mm", flush=True)
pathlib.Path(out_path).write_text(json.dumps(res, indent=1))
