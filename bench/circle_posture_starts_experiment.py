"""Scratch experiment (stop 31, not wired into the package): multi-start training where each
random start (lanes 1..K-1) is a random network pretrained (``controllers.fit_to_forces``) on
the tensions of a random posture-seeking movement (``mjx_finger.movements``), not on the task:
starts drawn in behaviour space.  The command line is ``python -m train``'s:

    python bench/circle_posture_starts_experiment.py circle --controller neural --seeds 8 \
        --steps 200 --time-budget 270 --no-video --cache-dir "" --out DIR

(stop 31: 13.24 mm, the same posture branch as plain random starts; docs/controllers.md).
"""
import sys, numpy as np, jax, jax.numpy as jnp, time
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
import mjx_finger.train.multistart as MS
from mjx_finger.train import loop
from mjx_finger.movements import MovementDistribution, posture_seeking_rollout, random_joint_targets
from mjx_finger.controllers import fit_to_forces

def start_params(setup, n_starts):
    key = jax.random.PRNGKey(setup.config.seed)
    starts = [loop.initial_params(setup)]
    m = setup.model; n = setup.controller.n_steps
    dist = MovementDistribution(dt_s=m.opt.timestep)
    rng = np.random.default_rng(setup.config.seed + 17)
    t0 = time.time()
    targets = np.stack([random_joint_targets(rng, m, n, dist) for _ in range(1, n_starts)])
    _, _, forces = posture_seeking_rollout(m, targets, dist)
    for i in range(1, n_starts):
        p = setup.controller.random_init(jax.random.fold_in(key, i))
        starts.append(fit_to_forces(setup.controller, p, forces[i - 1]))
    print(f"posture starts in {time.time() - t0:.1f} s", flush=True)
    return jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *starts)

MS.start_params = start_params
from mjx_finger.train.__main__ import main
sys.exit(main(sys.argv[1:]))
