"""Scratch (stop 18): batched float64 MJX forward on the GPU with ``lax.scan(unroll=)``,
beside the bench's ``sim.rollout`` and C MuJoCo's single-thread rate on that host."""
import json, sys, time, pathlib, os
ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT)); sys.path.insert(0, str(ROOT / "bench"))
import forward_rollout as F
import gradient_iteration as G
import jax, jax.numpy as jnp
from mujoco import mjx
from mjx_finger.model import load_model
from mjx_finger.sim import rollout, to_mjx

sizes = [int(x) for x in sys.argv[1].split(",")]
unrolls = [int(x) for x in sys.argv[2].split(",")]
out_path = sys.argv[3]
m = load_model(); mx = to_mjx(m)
res = {"devices": [str(d) for d in jax.devices()], "xla_flags": os.environ.get("XLA_FLAGS", ""), "x64": jax.config.jax_enable_x64}
if "--c" in sys.argv:
    c = F.section_c([1], 5, 1)
    res["c_1thread_steps_per_s"] = c["rollout_1thread"]["1"]["steps_per_s"]
    print("C 1 thread", res["c_1thread_steps_per_s"], flush=True)

def lean(f, unroll):
    d0 = mjx.make_data(mx)
    def body(c, u):
        q, v, w = c
        d = mjx.step(mx, d0.replace(qpos=q, qvel=v, qacc_warmstart=w, ctrl=u))
        return (d.qpos, d.qvel, d.qacc_warmstart), q
    return jax.lax.scan(body, (d0.qpos, d0.qvel, d0.qacc_warmstart), f, unroll=unroll)[1]

variants = {"bench_rollout": jax.jit(jax.vmap(lambda f: rollout(mx, f).qpos))}
for u in unrolls:
    variants[f"unroll{u}"] = jax.jit(jax.vmap(lambda f, u=u: lean(f, u)))
for n in sizes:
    f = jnp.asarray(F.force_batch(n))
    for name, fn in variants.items():
        try:
            t = G.time_calls({"b": lambda: fn(f)}, repeats=3)["b"]
        except Exception as err:
            res[f"{name}_{n}"] = {"error": str(err)[:200]}; print(name, n, "error", str(err)[:200], flush=True); continue
        res[f"{name}_{n}"] = {"median_s": t["median_s"], "first_s": t["first_s"], "steps_per_s": n * 1000 / t["median_s"]}
        print(f"{name} N={n}: {n * 1000 / t['median_s']:.3g} steps/s ({t['median_s']:.2f} s, first {t['first_s']:.1f} s)", flush=True)
    a = variants["bench_rollout"](f); b = variants[f"unroll{unrolls[-1]}"](f)
    res[f"agree_{n}"] = float(jnp.max(jnp.abs(a - b)))
pathlib.Path(out_path).parent.mkdir(parents=True, exist_ok=True)
pathlib.Path(out_path).write_text(json.dumps(res, indent=1))
