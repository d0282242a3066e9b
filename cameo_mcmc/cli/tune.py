"""``cameo-mcmc tune``: choose N from the sd of log U_N."""

from __future__ import annotations

import argparse

from cameo_mcmc.diagnostics import model_from_idata
from cameo_mcmc.episodes.tuning import tune_num_episodes

from .common import CLIError, get_model, load_run, sample_model


def tune_command(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    if args.run:
        _, idata = load_run(args.run)

        model = model_from_idata(idata)
        if model is None or model.name != args.model:
            raise CLIError(f"--run {args.run} is not a run of {args.model}")
        where = f"retained policies of {args.run}"
    else:
        model = get_model(args.model, args.preset, args.prior, args.pit)
        print(f"a short MCwM run ({args.chains} chains x {args.steps} steps, the model's defaults) "
              f"for representative theta", flush=True)
        idata = sample_model(model, "mcwm", {}, args.chains, args.steps, args.seed, False)
        where = "the second half of that run"
    theta = idata.posterior["theta"].values
    half = theta[:, theta.shape[1] // 2:].reshape(-1, theta.shape[-1])
    thetas = half[np.linspace(0, len(half) - 1, min(args.thetas, len(half))).astype(int)]
    temperature = args.temperature if args.temperature is not None else model.defaults["temperature"]
    try:
        choice = tune_num_episodes(model, thetas, rng_key=jax.random.key(args.seed), candidates=args.candidates,
                                   num_repeats=args.repeats, temperature=temperature, utility=args.utility)
    except ValueError as e:
        raise CLIError(str(e)) from None
    lo, hi = choice.target_sd
    print(f"sd of log U_N over {args.repeats} independent estimates at {len(thetas)} theta from {where} "
          f"(T = {temperature:g}, {args.utility or model.defaults.get('utility', 'mean-exp')} utility); "
          f"efficient range {lo:g}-{hi:g} (Doucet et al. 2015)")
    print(choice.table().to_string(float_format=lambda v: f"{v:.3g}"))
    if choice.reached:
        print(f"chosen N = {choice.num_episodes}: the smallest with median sd <= {hi:g} "
              f"(the model's default is {model.defaults['num_episodes']})")
    else:
        print(f"no candidate reaches sd <= {hi:g}: the returns spread over many units of T, so the "
              f"log-estimate tracks the best of N episodes and more episodes do not calm it; raise T, "
              f"or score theta and theta' with common random numbers (--kernel pm --correlation RHO). "
              f"Largest candidate: N = {choice.num_episodes}")
    return 0
