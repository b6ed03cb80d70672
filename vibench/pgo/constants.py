"""Default standard deviations of the factors and the solver's thresholds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Array = np.ndarray


SIGMA_ABS_T = 1.0
SIGMA_ABS_R = 0.1
SIGMA_REL_T = 0.05
SIGMA_REL_R = 0.02

MAX_BANDED_GAP = 16  # banded Cholesky if no pair spans more nodes than this ...
MAX_BANDED_ENTRIES = 4_000_000  # ... or if the band storage is this small; else sparse LU
TRIL_A, TRIL_B = np.tril_indices(6)


@dataclass(frozen=True)
class PGOResult:
    """Optimised poses and solver summary.

    ``p`` (N, 3) and ``q`` (N, 4, xyzw, ``w >= 0``) are the optimised poses; ``cost_initial`` and
    ``cost_final`` are ``0.5 Σ ||r/σ||²`` at the initial estimate and at the result (for
    :func:`optimize_windows`, summed over all windows); ``iterations`` counts linearisations;
    ``converged`` is False when ``max_iter`` was reached first.
    """

    p: Array
    q: Array
    cost_initial: float
    cost_final: float
    iterations: int
    converged: bool
