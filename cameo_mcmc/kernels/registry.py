"""The model kernels by name: what the CLI's choices read (``KERNELS``, ``EVALUATIONS``),
each built from its spec (``kernels.specs``; ``build`` is ``specs.build``)."""

from __future__ import annotations

from .base import KERNELS, TEMPERABLE
from .cameo import EVALUATIONS
from .specs import SPECS, build

__all__ = ["EVALUATIONS", "KERNELS", "SPECS", "TEMPERABLE", "build"]
