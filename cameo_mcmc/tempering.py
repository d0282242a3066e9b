"""Non-reversible parallel tempering: the kernel (``kernels.parallel_tempering``) and its driver with
the ladder adaptation (``sampling.ladder_adaptation``), under one name."""

from .kernels.parallel_tempering import (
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
)
from .kernels.tempered_model import tempered
from .sampling.ladder_adaptation import Adaptation, adapt, sample_tempered

__all__ = [
    "Adaptation", "Replica", "TemperingInfo", "TemperingState", "adapt", "as_top_level_api", "build_kernel",
    "cameo_replica", "check_betas", "communication_barrier", "equalise", "init", "ladder",
    "pseudo_marginal_replica", "rescale", "retemper", "sample_tempered", "tempered",
]
