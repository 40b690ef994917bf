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
from dm_control.mujoco import engine
from dm_control.rl import control


class SoccerEnvironment(composer.Environment):
    """A composer environment whose control steps skip composer's per-substep layers.

    Args:
        *args: Those of ``composer.Environment``.
        native: Step a control step's substeps in one compiled call where the task offers
            it (:meth:`SoccerTask.native_step`); ``False`` keeps the Python loop (the two
            give the same results; tests compare them).
        **kwargs: Those of ``composer.Environment``.
    """

    def __init__(self, *args, native: bool = True, **kwargs) -> None:
        self._use_native = native  # read by the first compile, inside composer's __init__
        super().__init__(*args, **kwargs)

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
        # The whole control step's physics in one compiled call, where the task offers it.
        native_ready = getattr(self._task, "native_ready", lambda: False)
        self._native = self._use_native and self._lean and native_ready()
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
        sources = [(k, e.observation_callable) for k, e in structure.items()]
        return type(structure), sources, self._pose_observations(structure, sources)

    def _pose_observations(self, structure, sources):
        """A function that makes the whole observation at once, where every enabled
        observable is one of the task's own, uncorrupted (else ``None``).

        The task's pose and event observables are thin wrappers round its methods: calling
        those methods directly (:meth:`SoccerTask.pose_observations`) skips two Python layers
        and a copy per observable and gives the same arrays.
        """
        task = self._task
        own = getattr(task, "task_observables", {})
        if not hasattr(task, "pose_observations") or any(
            own.get(k) is not e.observable or e.observable.corruptor is not None
            for k, e in structure.items()
        ):
            return None
        names = [k for k in structure if k != "camera"]
        if names != [k for k in own if k != "camera"]:
            return None
        camera = [(i, k, sample) for i, (k, sample) in enumerate(sources) if k == "camera"]
        if not camera:
            return lambda: zip(names, task.pose_observations(), strict=True)
        at, name, sample = camera[0]

        def observe() -> list:
            pairs = list(zip(names, task.pose_observations(), strict=True))
            pairs.insert(at, (name, np.array(sample())))
            return pairs

        return observe

    def step(self, action):  # noqa: D102
        if self._direct is None:
            return super().step(action)
        if self._reset_next_step:
            self._reset_next_step = False
            return self.reset()
        task, proxy, random_state = self._task, self._physics_proxy, self._random_state
        hooks = self._hooks
        divergent = False
        if self._native:
            hooks._episode_step_count += 1  # as hooks.before_step counts
            if task.native_step(action, random_state, self._n_sub_steps):
                divergent = self._physics_error()
        else:
            hooks.before_step(proxy, action, random_state)
            model, data = self._raw
            try:
                with self._physics.check_invalid_state():
                    for _ in range(self._n_sub_steps):
                        mujoco.mj_step2(model, data)
                        mujoco.mj_step1(model, data)
                        task.after_substep(proxy, random_state)
            except control.PhysicsError as error:
                divergent = self._physics_error(error)
        if self._native:
            task.after_step(proxy, random_state)  # no other after_step hooks: see _lean
        else:
            hooks.after_step(proxy, random_state)
        kind, sources, poses = self._direct
        if poses is None:
            observation = kind((name, np.array(sample())) for name, sample in sources)
        else:
            observation = kind(poses())
        if divergent:
            reward, discount, terminating = 0.0, 0.0, True
        else:
            reward = task.get_reward(proxy)
            discount = task.get_discount(proxy)
            terminating = (
                task.should_terminate_episode(proxy) or self._raw[1].time >= self._time_limit
            )
        if not terminating:
            return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, observation)
        self._reset_next_step = True
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, observation)

    def _physics_error(self, error: control.PhysicsError | None = None) -> bool:
        """Raise or log an invalid physics state as dm_control's ``check_invalid_state``
        does (``error`` is its exception; ``None``: the native step saw a warning count rise,
        and the message is made here the same way). Returns ``True``: the step diverged.
        """
        if error is None:
            physics = self._physics
            risen = np.greater(physics._warnings, self._task.native_warnings_before())
            names = np.compress(risen, list(mujoco.mjtWarning.__members__))
            error = control.PhysicsError(
                engine._INVALID_PHYSICS_STATE.format(warning_names=", ".join(names))
            )
            if not physics._warnings_cause_exception:
                logging.warn(str(error))
                return False
        if self._raise_exception_on_physics_error:
            raise error
        logging.warning(error)
        return True
