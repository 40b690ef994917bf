"""Stable-Baselines3's DQN and PPO on the package's clock: primitives, not the algorithm's steps.

An algorithm's own step here is one macro-action, of a variable number of primitives; the
package budgets and plots every learner in primitives. Each class below keeps the run's
primitives (saved with the model, so a resumed run goes on counting) and drives SB3's
schedules (DQN's exploration, any learning-rate schedule) by the share of the budget in
primitives left, where SB3 would use its timesteps.
"""

from __future__ import annotations

try:
    from stable_baselines3 import DQN, PPO
except ModuleNotFoundError as error:
    if error.name not in ("stable_baselines3", "torch"):  # there, but broken: say what is
        raise
    raise ModuleNotFoundError(
        "modsoccer.baselines needs Stable-Baselines3 and torch, the optional extra: "
        "pip install 'modsoccer[baselines]' (or make baselines)",
        name=error.name,
    ) from None


class _PrimitiveClock:
    """Mixin: the run's budget and primitives spent, and SB3's progress measured by them."""

    primitive_budget: int = 1
    primitives_done: int = 0

    def _update_current_progress_remaining(self, num_timesteps: int, total_timesteps: int) -> None:
        done = self.primitives_done / max(self.primitive_budget, 1)
        self._current_progress_remaining = max(0.0, 1.0 - done)


class BudgetDQN(_PrimitiveClock, DQN):
    """:class:`stable_baselines3.DQN` whose schedules run on primitives."""


class BudgetPPO(_PrimitiveClock, PPO):
    """:class:`stable_baselines3.PPO` whose schedules run on primitives."""


ALGORITHM_CLASSES = {"dqn": BudgetDQN, "ppo": BudgetPPO}
