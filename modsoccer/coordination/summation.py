"""Simple summation of the modules' action values (paper section 2.2(a), eq. 2)."""

from __future__ import annotations

import numpy as np

from modsoccer.coordination.base import Coordinator


class Summation(Coordinator):
    """Simple summation of the modules' values (paper eq. 2).

    ``Q_ss(s, a) = sum_i Q_i(s_i, a) = Q_shoot(s1, a) + Q_avoid(s2, a)``.
    """

    name = "summation"

    def table(self) -> np.ndarray:  # noqa: D102
        return self.modules.summed()
