"""``composer.Environment`` with a lean physics substep.

Composer steps physics one substep at a time through several layers of Python (hooks, the
physics wrapper's per-step warning check, its legacy step). modsoccer's tasks hook nothing
before a substep and one cheap event check after it, so :class:`SoccerEnvironment` makes each
substep the two MuJoCo calls composer's legacy step makes (``mj_step2`` then ``mj_step1``,
which keeps mjData in sync for observations) plus the task's ``after_substep``, and checks for
an invalid physics state once per control step instead of once per substep. The calls into
MuJoCo are the same, in the same order: results are bit for bit those of composer's step.
Any configuration that needs more (an entity's substep hooks, RK4, non-legacy stepping) falls
back to composer's own substep.
"""

from __future__ import annotations

import mujoco
from dm_control import composer


class SoccerEnvironment(composer.Environment):
    """A composer environment whose substeps skip composer's per-substep layers."""

    def _recompile_physics_and_update_observables(self) -> None:
        super()._recompile_physics_and_update_observables()
        physics = self._physics
        hooks = self._hooks
        trivial_task_hook = type(self._task).before_substep is composer.Task.before_substep
        self._lean = (
            physics.legacy_step
            and physics.model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
            and trivial_task_hook
            and not hooks._before_substep.entity_hooks
            and not hooks._before_substep.extra_hooks
            and not hooks._after_substep.entity_hooks
            and not hooks._after_substep.extra_hooks
        )
        self._raw = (physics.model.ptr, physics.data.ptr)

    def _substep(self, action) -> None:
        if not self._lean:
            super()._substep(action)
            return
        model, data = self._raw
        mujoco.mj_step2(model, data)
        mujoco.mj_step1(model, data)
        self._task.after_substep(self._physics_proxy, self._random_state)

    def step(self, action):  # noqa: D102
        if not self._lean:
            return super().step(action)
        with self._physics.check_invalid_state():
            return super().step(action)
