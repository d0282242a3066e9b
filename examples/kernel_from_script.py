"""Call the model's default kernel from your own MCMC loop, BlackJAX style.

    python examples/kernel_from_script.py [--steps K] [--model cartpole] [--kernel mcwm]

The kernel is a ``blackjax.base.SamplingAlgorithm``: ``init(position, rng_key)`` and
``step(rng_key, state) -> (state, info)``; keys are split explicitly, one per step. On
cartpole the default is the exact pseudo-marginal chain on the exp-mean utility (N = 5,
T = 2, K = 1000: about the paper's 1.4M env steps); ``--kernel mcwm --preset paper`` is the
paper's Algorithm 1 (N = 20, T = 1, K = 200), which mostly ends short of solved at that
budget (docs/status.md, "Search").
"""

import argparse

import jax

from cameo_mcmc import models
from cameo_mcmc.kernels.base import KERNELS


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", default="cartpole", choices=models.NAMES)
    ap.add_argument("--kernel", default=None, choices=KERNELS, help="default: the model's")
    ap.add_argument("--preset", default="default", choices=models.PRESETS)
    ap.add_argument("--steps", type=int, default=None, help="default: the model's K")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    model = models.get(args.model, preset=args.preset)
    algorithm = model.algorithm(args.kernel)  # the kernel with the model's defaults
    steps = args.steps or model.defaults["num_steps"]
    print(f"{algorithm.kernel_name} on {model.name}: {algorithm.hyperparameters}")
    step = jax.jit(algorithm.step)

    key = jax.random.key(args.seed)
    key, k_theta, k_init = jax.random.split(key, 3)
    state = algorithm.init(model.policy.init(k_theta), k_init)
    accepted = 0
    for i in range(steps):
        key, k_step = jax.random.split(key)
        state, info = step(k_step, state)
        accepted += int(info.is_accepted)
        if (i + 1) % max(1, steps // 10) == 0:
            print(f"step {i + 1:5d}  accepted {accepted:4d}  "
                  f"mean return of the current policy {float(state.aux.mean_return):8.2f}")
    returns = model.evaluate(state.position, jax.random.key(123), 100)
    print(f"final policy: mean return over 100 fresh episodes {float(returns.mean()):.1f}, "
          f"solved: {bool(model.solved(returns))}")
    return state


if __name__ == "__main__":
    main()
