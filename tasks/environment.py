"""``composer.Environment`` with a lean control step.

Composer steps physics one substep at a time through several layers of Python (hooks, the
physics wrapper's per-step warning check, its legacy step, an observation update after every
substep). modsoccer's tasks hook nothing before a substep and one cheap event check after it,
and their observables are read once, at the end of the control step. So the control step of
:class:`SoccerEnvironment` makes each substep the two MuJoCo calls composer's legacy step
makes (``mj_step2`` then ``mj_step1``, which keeps mjData in sync for observations) plus the
task's ``after_substep``, checks for an invalid physics state once per control step instead
of once per substep, and takes the end-of-step observation samples itself instead of running
composer's observation updater after every substep. The calls into MuJoCo are the same, in
the same order, and every observation is taken when composer takes it: results are bit for
bit those of composer's step (a test holds it to that). Any configuration that needs more (an
entity's step or substep hooks, RK4, non-legacy stepping, an observable updated, delayed,
buffered or aggregated within a control step) is stepped by composer itself.
"""

from __future__ import annotations

import dm_env
import mujoco
import numpy as np
from absl import logging
from dm_control import composer
from dm_control.composer.observation import updater as observation_updater
from dm_control.rl import control


class SoccerEnvironment(composer.Environment):
    """A composer environment whose control steps skip composer's per-substep layers."""

    def _recompile_physics_and_update_observables(self) -> None:
        super()._recompile_physics_and_update_observables()
        physics = self._physics
        hooks = self._hooks
        trivial_task_hook = type(self._task).before_substep is composer.Task.before_substep
        self._lean = (
            physics.legacy_step
            and physics.model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
            and trivial_task_hook
            and not any(
                getattr(hooks, "_" + name).entity_hooks or getattr(hooks, "_" + name).extra_hooks
                for name in ("before_substep", "after_substep", "before_step", "after_step")
            )
        )
        self._raw = (physics.model.ptr, physics.data.ptr)
        self._direct = None  # until a reset has enabled the observables

    def reset(self):  # noqa: D102
        timestep = super().reset()
        self._direct = self._direct_observables()
        return timestep

    def _direct_observables(self):
        """``(type of dict, [(name, callable)])`` when composer would deliver each enabled
        observable as one fresh sample taken at the end of the control step, else ``None``.

        That is so for an observable sampled every substep with no delay, a one-entry buffer
        without a buffer dimension, and no aggregator: the updates between substeps have
        nothing scheduled, and the observation is ``np.array`` of the last sample (which is
        what composer's buffer hands out), so it can be taken directly.
        """
        updater = self._observation_updater
        structure = updater._enabled_structure
        if updater._is_nested or not self._lean:
            return None
        for enabled in structure.values():
            if not (
                enabled.update_interval == observation_updater.DEFAULT_UPDATE_INTERVAL
                and enabled.delay == observation_updater.DEFAULT_DELAY
                and enabled.buffer_size == 1
                and not enabled.buffer._has_buffer_dim
                and enabled.observable.aggregator is None
            ):
                return None
        return type(structure), [(k, e.observation_callable) for k, e in structure.items()]

    def step(self, action):  # noqa: D102
        if self._direct is None:
            return super().step(action)
        if self._reset_next_step:
            self._reset_next_step = False
            return self.reset()
        task, proxy, random_state = self._task, self._physics_proxy, self._random_state
        hooks = self._hooks
        hooks.before_step(proxy, action, random_state)
        model, data = self._raw
        divergent = False
        try:
            with self._physics.check_invalid_state():
                for _ in range(self._n_sub_steps):
                    mujoco.mj_step2(model, data)
                    mujoco.mj_step1(model, data)
                    task.after_substep(proxy, random_state)
        except control.PhysicsError as error:
            if self._raise_exception_on_physics_error:
                raise
            logging.warning(error)
            divergent = True
        hooks.after_step(proxy, random_state)
        kind, sources = self._direct
        observation = kind((name, np.array(sample())) for name, sample in sources)
        if divergent:
            reward, discount, terminating = 0.0, 0.0, True
        else:
            reward = task.get_reward(proxy)
            discount = task.get_discount(proxy)
            terminating = (
                task.should_terminate_episode(proxy) or self._physics.time() >= self._time_limit
            )
        if not terminating:
            return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, observation)
        self._reset_next_step = True
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, observation)
