"""Call the model's default kernel from your own MCMC loop, BlackJAX style.

    python examples/kernel_from_script.py [--steps K] [--model cartpole] [--kernel mcwm]

The kernel is a ``blackjax.base.SamplingAlgorithm``: ``init(position, rng_key)`` and
``step(rng_key, state) -> (state, info)``; keys are split explicitly, one per step. On
cartpole the default is the exact pseudo-marginal chain on the exp-mean utility (N = 5,
T = 2, K = 1000: about the paper's 1.4M env steps); ``--kernel mcwm --preset paper`` is the
paper's Algorithm 1 (N = 20, T = 1, K = 200), which mostly ends short of solved at that
budget (docs/runs/status.md, "Search"). Population kernels (``de``, and the grids' default, CAMEO
with a novelty estimator shared by the chains) move all chains at once: their
``step(keys[chain], states[chain])`` takes a leading chain axis, so this loop runs a batch of
chains for them and prints the first.
"""

import argparse

import jax

from cameo_mcmc import models
from cameo_mcmc.kernels.base import is_population, min_chains
from cameo_mcmc.kernels.specs import KERNELS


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
    print(f"{algorithm.kernel_name} on {model.name}: {dict(algorithm.hyperparameters)}")
    population = is_population(algorithm)
    chains = min_chains(algorithm)
    step = jax.jit(algorithm.step if population else jax.vmap(algorithm.step))

    key = jax.random.key(args.seed)
    key, k_theta, k_init = jax.random.split(key, 3)
    thetas = jax.vmap(model.policy.init)(jax.random.split(k_theta, chains))
    state = jax.vmap(algorithm.init)(thetas, jax.random.split(k_init, chains))
    accepted = 0
    for i in range(steps):
        key, k_step = jax.random.split(key)
        state, info = step(jax.random.split(k_step, chains), state)
        accepted += int(info.is_accepted[0])
        current = info.proposal_aux if bool(info.is_accepted[0]) else info.current_aux
        if (i + 1) % max(1, steps // 10) == 0:
            print(f"step {i + 1:5d}  accepted {accepted:4d}  "
                  f"mean return of the current policy {float(current.mean_return[0]):8.2f}")
    state = jax.tree.map(lambda x: x[0], state)
    returns = model.evaluate(state.position, jax.random.key(123), 100)
    print(f"final policy: mean return over 100 fresh episodes {float(returns.mean()):.1f}, "
          f"solved: {bool(model.solved(returns))}")
    return state


if __name__ == "__main__":
    main()
