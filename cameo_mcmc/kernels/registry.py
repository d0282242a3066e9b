"""The model kernels by name: what the CLI's choices read (``KERNELS``, ``EVALUATIONS``),
each built from its spec (``kernels.specs``; ``build`` is ``specs.build``)."""

from __future__ import annotations

from .base import TEMPERABLE
from .cameo import EVALUATIONS
from .specs import KERNELS, SPECS, build

__all__ = ["EVALUATIONS", "KERNELS", "SPECS", "TEMPERABLE", "build"]
