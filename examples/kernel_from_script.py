"""Call the MCwM kernel from your own MCMC loop, BlackJAX style.

    python examples/kernel_from_script.py [--steps 200] [--model cartpole]

The kernel is a ``blackjax.base.SamplingAlgorithm``: ``init(position, rng_key)`` and
``step(rng_key, state) -> (state, info)``; keys are split explicitly, one per step.
"""

import argparse

import jax

import cameo_mcmc as cm
from cameo_mcmc import models


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", default="cartpole", choices=models.NAMES)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    model = models.get(args.model)
    algorithm = cm.mcwm(model)  # Algorithm 1 with the model's defaults
    step = jax.jit(algorithm.step)

    key = jax.random.key(args.seed)
    key, k_theta, k_init = jax.random.split(key, 3)
    state = algorithm.init(model.policy.init(k_theta), k_init)
    accepted = 0
    for i in range(args.steps):
        key, k_step = jax.random.split(key)
        state, info = step(k_step, state)
        accepted += int(info.is_accepted)
        if (i + 1) % max(1, args.steps // 10) == 0:
            print(f"step {i + 1:5d}  accepted {accepted:4d}  "
                  f"mean return of the current policy {float(state.aux.mean_return):8.2f}")
    returns = model.evaluate(state.position, jax.random.key(123), 100)
    print(f"final policy: mean return over 100 fresh episodes {float(returns.mean()):.1f}, "
          f"solved: {bool(model.solved(returns))}")
    return state


if __name__ == "__main__":
    main()
