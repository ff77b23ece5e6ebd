"""One optimiser step for a batch of independent problems (``jax.vmap`` over lanes).

Shared by the multi-start trainer (``train.multistart``: one model, K starts) and the
study (``train.study``: one start per tendon-surgery variant).  Each lane is its own
optimisation: its own parameters, optimiser state and line search; the batch only
shares the compiled step.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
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


def record_lane_losses(loss, grad_norm, step: int, active, losses, best, failure, params_of) -> None:
    """One step's bookkeeping for every ``active`` lane ``i`` (updated in place): a
    non-finite ``loss[i]`` or ``grad_norm[i]`` ends the lane (``failure[i]`` says why,
    ``active[i] = False``); otherwise the loss is appended to ``losses[i]`` and, where it
    improves on ``best[i] = (loss, params)``, ``best[i]`` becomes ``(loss, params_of(i))``:
    the parameters the loss was computed at (before this step's update)."""
    for i in np.nonzero(active)[0]:
        if not (math.isfinite(loss[i]) and math.isfinite(grad_norm[i])):
            failure[i] = f"non-finite {'loss' if not math.isfinite(loss[i]) else 'gradient'} at step {step}"
            active[i] = False
            continue
        losses[i].append(float(loss[i]))
        if loss[i] < best[i][0]:
            best[i] = (float(loss[i]), params_of(i))


def lane_lbfgs_step(host, vg_lane, weight, params, state, step: int, lane: int, losses, best, failure):
    """One host L-BFGS step (:class:`mjx_finger.train.lbfgs.HostLBFGS`) of lane ``lane`` from
    ``params``, its values and gradients ``vg_lane(params, weight)`` (a :class:`LanePool`
    request), with the lane's bookkeeping (updated in place): the loss appended to
    ``losses[lane]`` and, where it improves on ``best[lane] = (loss, params)``, ``best[lane]``
    becomes ``(loss, params)``: the parameters the loss was computed at.  Returns ``(new_params,
    state, loss)``, or None where the loss or gradient is non-finite (``failure[lane]`` says which)."""
    new_params, state, loss, gnorm = host.step(lambda q: vg_lane(q, weight), params, state)
    loss, gnorm = float(loss), float(gnorm)
    if not (math.isfinite(loss) and math.isfinite(gnorm)):
        failure[lane] = f"non-finite {'loss' if not math.isfinite(loss) else 'gradient'} at step {step}"
        return None
    losses[lane].append(loss)
    if loss < best[lane][0]:
        best[lane] = (loss, params)
    return new_params, state, loss


def where_lanes(keep, new_tree, old_tree):
    """``new_tree`` on the lanes where ``keep [B]`` is true, ``old_tree`` elsewhere (leading axis)."""
    keep = jnp.asarray(keep)
    return jax.tree_util.tree_map(
        lambda new, old: jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old), new_tree, old_tree)


class LanePool:
    """Lane programs in threads whose loss evaluations are batched as they come.

    ``run(programs)`` starts ``programs[i](vg)`` in its own thread; a program calls
    ``vg(params, weight) -> (loss, grads)`` whenever it needs a value and gradient (an
    L-BFGS step's line-search trials, step after step).  Each round, once every running
    program waits for one, all the waiting requests are stacked and answered by ONE call of
    ``batched_vg(params[B], weight[B, T])``; lanes with no request are padded with their
    last point.  A lane that needs few trials per step simply takes its next step in the
    next batched evaluation, so the device runs ``max over lanes of (the lane's evaluations)`` rounds,
    not ``sum over steps of (the slowest lane's trials)`` as a lockstep would.  The lanes'
    threads run only host code (the L-BFGS algebra in numpy); the batched evaluation runs in
    the calling thread, which calls ``on_round()`` after each round (progress).
    """

    def __init__(self, batched_vg, place=lambda tree: tree, on_round=lambda: None):
        self.batched_vg, self.place, self.on_round = batched_vg, place, on_round
        self.rounds = 0

    def run(self, programs, pads):
        """``pads[i]``: lane ``i``'s ``(params, weight)`` until it first asks."""
        import threading

        n = len(programs)
        cond = threading.Condition()
        requests: dict[int, tuple] = {}
        answers: dict[int, tuple] = {}
        done = [False] * n
        results = [None] * n
        errors = []
        last = list(pads)

        def lane(i):
            def vg(p, w):
                with cond:
                    requests[i] = (p, w)
                    cond.notify_all()
                    while i not in answers:
                        cond.wait()
                    return answers.pop(i)

            try:
                results[i] = programs[i](vg)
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
            for i, req in pending.items():
                last[i] = req
            stack = lambda trees: jax.tree_util.tree_map(  # noqa: E731
                lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *trees)
            params = stack([q for q, _ in last])
            weight = jnp.stack([jnp.asarray(w) for _, w in last])
            loss, grads = jax.device_get(self.batched_vg(self.place(params), self.place(weight)))
            self.rounds += 1
            with cond:
                for i in pending:
                    answers[i] = (loss[i], jax.tree_util.tree_map(lambda g: g[i], grads))
                cond.notify_all()
            self.on_round()
        for t in threads:
            t.join()
        if errors:
            raise errors[0]
        return results
