"""The MLS weight function in numpy, for orchestration code (kernels use ``_kernels.weight``)."""

from __future__ import annotations

import numpy as np

__all__ = ["weight"]


def weight(r: np.ndarray) -> np.ndarray:
    """ω(r) = 1 − 6r² + 8r³ − 3r⁴ for r ≤ 1, else 0 (Pauly et al. 2005, §2)."""
    r = np.clip(np.asarray(r, float), 0.0, 1.0)
    return 1.0 - 6.0 * r**2 + 8.0 * r**3 - 3.0 * r**4
