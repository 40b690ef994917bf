"""Only shooting: the shooter acts alone, the keeper ignored (Table 1's first row)."""

from __future__ import annotations

import numpy as np

from modsoccer.coordination.base import Coordinator


class OnlyShooting(Coordinator):
    """The shooter alone: ``Q(s, a) = Q_shoot(s1, a)``, the keeper ignored.

    Its greedy policy still sets aside the actions that left the *composite* state unchanged
    (it acts in ``shoot_avoid``, whose macro-actions end when any part of the state changes).
    """

    name = "only_shooting"

    def table(self) -> np.ndarray:  # noqa: D102
        return self.modules.shoot_rows()
