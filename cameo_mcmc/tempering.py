"""Non-reversible parallel tempering: the kernel (``kernels.tempering``) and its driver with
the ladder adaptation (``sampling.tempering``), under one name."""

from .kernels.tempering import (
                                Replica,
                                TemperingInfo,
                                TemperingState,
                                as_top_level_api,
                                build_kernel,
                                cameo_replica,
                                check_betas,
                                communication_barrier,
                                equalise,
                                init,
                                ladder,
                                pseudo_marginal_replica,
                                rescale,
                                retemper,
                                tempered,
)
from .sampling.tempering import Adaptation, adapt, sample_tempered

__all__ = [
    "Adaptation", "Replica", "TemperingInfo", "TemperingState", "adapt", "as_top_level_api", "build_kernel",
    "cameo_replica", "check_betas", "communication_barrier", "equalise", "init", "ladder",
    "pseudo_marginal_replica", "rescale", "retemper", "sample_tempered", "tempered",
]
