"""The probes behind the grids' parallel-tempering defaults (``models/__init__.py``).

    python benchmarks/tempering_probe.py pt REFERENCE LEVELS STEPS T [POWER]  # NRPT over exact PM
    python benchmarks/tempering_probe.py pm T BUDGET                    # single-temperature PM

Cliff, 8 chains, tuning seeds 1 and 2; REFERENCE "-" for none (the flat prior at every level,
beta_1 = 1e-3). ``pm`` runs the exact PM chain at one temperature for BUDGET env steps per
chain (the NRPT run's budget, adaptation included). Prints each chain's final policy's mean
return over 100 fresh episodes and the count solved at the model's threshold.
"""

import sys
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels import tempering as pt
from cameo_mcmc.diagnostics.inference_data import env_steps


def finals(model, positions):
    th = positions[:, -1]
    return np.array([np.mean(np.asarray(model.evaluate(th[c], jax.random.key(100 + c))))
                     for c in range(th.shape[0])])


def main(argv):
    model = models.get("cliff")
    for seed in (1, 2):
        t = time.time()
        if argv[0] == "pt":
            ref, K, steps, T = argv[1], int(argv[2]), int(argv[3]), float(argv[4])
            ref = None if ref == "-" else ref
            power = float(argv[5]) if len(argv) > 5 else 1.0
            r = pt.sample_tempered(model, jax.random.key(seed), kernel="pm", num_chains=8, num_steps=steps,
                                   num_levels=K, reference=ref, temperature=T, reference_power=power)
            spent = (env_steps(r.infos).sum() + r.metadata["adaptation_env_steps"]) / 8
            extra = (f"swap {np.asarray(r.infos.swap_rate).mean((0, 1)).round(2).tolist()} "
                     f"round trips {np.asarray(r.infos.round_trips)[:, -1].tolist()}")
        else:
            T, budget = float(argv[1]), int(float(argv[2]))
            r = cm.sample_budget(model.algorithm("pm", temperature=T), jax.random.key(seed), num_chains=8,
                                 budget=budget * 8, segment=500)
            spent, extra = env_steps(r.infos).sum() / 8, f"steps {r.positions.shape[1]}"
        ret = finals(model, r.positions)
        print(f"{' '.join(argv)} seed {seed}: {time.time() - t:.0f} s, {spent / 1e6:.1f}M env steps/chain, "
              f"{extra}\n  final {ret.round(1).tolist()} solved {(ret >= model.solved_threshold).sum()}/8",
              flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
