"""One optimiser step for a batch of independent problems (``jax.vmap`` over lanes).

Shared by the multi-start trainer (``train.multistart``: one model, K starts) and the
study (``train.study``: one start per tendon-surgery variant).  Each lane is its own
optimisation: its own parameters, optimiser state and line search; the batch only
shares the compiled step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax


def batched_optimizer_step(loss_one, optimizer, lbfgs: bool):
    """``update(params[B], opt_state[B], lanes, weight) -> (params, opt_state, loss[B], grad_norm[B])``.

    ``loss_one(params, lane, weight) -> scalar`` is one lane's loss; ``lanes`` is a pytree
    whose leaves carry the lane axis (``lane`` is one lane's slice of it: ``()`` when the
    lanes differ only in their parameters); ``weight [T]`` is shared.  ``optimizer`` is an
    optax transformation; with ``lbfgs`` (``optax.lbfgs``) every lane runs its own line
    search (lanes that finished theirs wait for the slowest under ``vmap``) and the value
    and gradient the line search left in the state are reused, as
    ``optax.value_and_grad_from_state`` does for one problem.  Not jitted.
    """
    batched_vg = jax.vmap(jax.value_and_grad(loss_one), in_axes=(0, 0, None))

    if lbfgs:

        def update(params, opt_state, lanes, weight):
            stored = (optax.tree.get(opt_state, "value"), optax.tree.get(opt_state, "grad"))
            finite = jnp.isfinite(stored[0])

            def recompute():  # only where the state holds none yet (the first step): all lanes, once
                fresh = batched_vg(params, lanes, weight)
                pick = lambda a, b: jnp.where(finite.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
                return jax.tree_util.tree_map(pick, stored, fresh)

            value, grad = jax.lax.cond(jnp.all(finite), lambda: stored, recompute)

            def one(p, s, g, v, lane):
                value_fn = lambda q: loss_one(q, lane, weight)  # noqa: E731
                upd, s = optimizer.update(g, s, p, value=v, grad=g, value_fn=value_fn)
                return optax.apply_updates(p, upd), s

            params, opt_state = jax.vmap(one)(params, opt_state, grad, value, lanes)
            return params, opt_state, value, jax.vmap(optax.tree.norm)(grad)

        return update

    def update(params, opt_state, lanes, weight):
        value, grad = batched_vg(params, lanes, weight)

        def one(p, s, g):
            upd, s = optimizer.update(g, s, p)
            return optax.apply_updates(p, upd), s

        params, opt_state = jax.vmap(one)(params, opt_state, grad)
        return params, opt_state, value, jax.vmap(optax.tree.norm)(grad)

    return update


class Lockstep:
    """Per-lane host-side optimiser steps whose loss evaluations are batched.

    ``step(params_list, states, weight)`` runs ``host.step(vg_i, params_i, state_i)`` (for
    instance :class:`train.lbfgs.HostLBFGS`, whose line search asks for a varying number
    of trial points) for every lane, each in its own thread; every time each running lane
    waits for a value and gradient, the requests are stacked and answered by ONE call of
    ``batched_vg(params[B], weight) -> (loss[B], grads[B])`` (lanes with no request are
    padded with their current point).  So the lanes keep their own line searches and the
    device sees one batched evaluation per round: as many rounds per step as the slowest
    lane's trials.  Only the calling thread touches JAX.
    """

    def __init__(self, host, batched_vg, place=lambda tree: tree):
        self.host, self.batched_vg, self.place = host, batched_vg, place
        self.rounds = 0

    def step(self, params_list, states, weight):
        import threading

        n = len(params_list)
        cond = threading.Condition()
        requests: dict[int, object] = {}
        answers: dict[int, tuple] = {}
        done = [False] * n
        results = [None] * n
        errors = []

        def lane(i):
            def vg(p):
                with cond:
                    requests[i] = p
                    cond.notify_all()
                    while i not in answers:
                        cond.wait()
                    return answers.pop(i)

            try:
                results[i] = self.host.step(vg, params_list[i], states[i])
            except BaseException as err:  # noqa: BLE001 - re-raised in the calling thread
                errors.append(err)
            finally:
                with cond:
                    done[i] = True
                    cond.notify_all()

        threads = [threading.Thread(target=lane, args=(i,), daemon=True) for i in range(n)]
        for t in threads:
            t.start()
        while True:
            with cond:
                while not all(done[i] or i in requests for i in range(n)):
                    cond.wait()
                if all(done):
                    break
                pending = dict(requests)
                requests.clear()
            batch = [pending.get(i, params_list[i]) for i in range(n)]
            stacked = jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *batch)
            loss, grads = self.batched_vg(self.place(stacked), weight)
            loss = jax.device_get(loss)
            grads = jax.device_get(grads)
            self.rounds += 1
            with cond:
                for i in pending:
                    answers[i] = (loss[i], jax.tree_util.tree_map(lambda g: g[i], grads))
                cond.notify_all()
        for t in threads:
            t.join()
        if errors:
            raise errors[0]
        return results
