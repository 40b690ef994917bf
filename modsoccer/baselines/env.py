"""The environments a baseline trains and is evaluated in, and its policy as the package's
evaluation calls it.

Training goes through the package's own Gymnasium environment, one macro-action a step
(:class:`modsoccer.gym.SoccerMacroEnv`: the decision process of the paper's learners), with
:class:`BaselineObservation` turning its discrete state into the baseline's input. Evaluation
goes through the package's own :func:`~modsoccer.behaviours.evaluation.evaluate_policy`, on the
macro-environment that Table 1's coordinators are evaluated in (:func:`evaluation_env`), with
:class:`ModelPolicy` reading the same input from it: success, steps to collision and steps to
shooting mean what they mean in Table 1.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from modsoccer.baselines.observations import Observer, observation_space
from modsoccer.baselines.settings import BaselineSettings
from modsoccer.behaviours.evaluation import evaluate_policy, run_episode
from modsoccer.behaviours.spec import MODULES, module_env, state_settings
from modsoccer.control.macro import MacroEnv
from modsoccer.coordination.learner import composite_env
from modsoccer.gym import SoccerMacroEnv
from modsoccer.perception.switch import keeper_settings, world_settings
from modsoccer.tasks import settings_from_options


class BaselineObservation(gymnasium.Wrapper):
    """A :class:`~modsoccer.gym.SoccerMacroEnv` seen through a baseline's observation
    (:class:`~modsoccer.baselines.observations.Observer`), read from its macro-environment.
    """

    def __init__(self, env: SoccerMacroEnv, observation: str) -> None:
        super().__init__(env)
        # The package's environment shows the image itself (an image Box) or the state.
        shape = tuple(env.observation_space.shape or ())
        self.observation_space = observation_space(observation, env.macro.space, shape)
        self._observer = Observer(observation)
        self._macro = env.macro

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Start an episode (as the package's environment's ``reset``)."""
        _, info = self.env.reset(**kwargs)
        self._observer.reset()
        return self._observer(self._macro), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """One macro-action (as the package's environment's ``step``)."""
        self._observer.acted(int(action))
        _, reward, terminated, truncated, info = self.env.step(action)
        return self._observer(self._macro), reward, terminated, truncated, info


def training_env(settings: BaselineSettings) -> gymnasium.Env:
    """The task of ``settings`` as a Gymnasium environment of the baseline's observation
    (unseeded: the caller's first ``reset(seed=...)`` seeds it).
    """
    options: dict[str, Any] = {"time_limit": settings.episode_seconds}
    if settings.keeper:
        options["keeper"] = keeper_settings(settings.keeper)
    task = settings_from_options(**options)
    if settings.world:
        task = world_settings(settings.world, task)
    env = SoccerMacroEnv(
        settings.task,
        observation="image" if settings.observation == "pixels" else "state",
        perception=settings.sees,
        state_settings=state_settings(settings.states),
        macro_settings=settings.macro,
        settings=task,
    )
    return BaselineObservation(env, settings.observation)


def evaluation_env(settings: BaselineSettings, seed: int) -> MacroEnv:
    """The macro-environment the package evaluates in: Table 1's
    (:func:`~modsoccer.coordination.learner.composite_env`) for ``shoot_avoid``, the shooter's
    (:func:`~modsoccer.behaviours.spec.module_env`) for ``shoot``.
    """
    if settings.task == "shoot":
        return module_env(
            MODULES["shoot"],
            seed,
            settings.sees,
            settings.episode_seconds,
            settings.macro,
            states=settings.states,
            world=settings.world,
        )
    return composite_env(
        seed,
        settings.sees,
        settings.episode_seconds,
        settings.macro,
        settings.keeper,
        settings.states,
        settings.world,
    )


class ModelPolicy:
    """A trained model as a :data:`~modsoccer.control.episodes.StatePolicy` of ``macro``:
    greedy (``deterministic=True``), from the input read off ``macro``'s last frame (the
    state it is handed is ``macro``'s own).
    """

    def __init__(self, model, macro: MacroEnv, observation: str) -> None:
        self.model, self.macro = model, macro
        self._observer = Observer(observation)

    def begin_episode(self) -> None:
        """Forget the last episode (the episode loop calls it after each reset)."""
        self._observer.reset()

    def __call__(self, state: int) -> int:
        """The primitive the model repeats next."""
        action, _ = self.model.predict(self._observer(self.macro), deterministic=True)
        self._observer.acted(int(action))
        return int(action)


def evaluate_model(
    model, settings: BaselineSettings, macro: MacroEnv, episodes: int, seed: int, **options
) -> dict:
    """Table 1's metrics of ``model``'s greedy policy on ``episodes`` episodes of ``seed`` in
    ``macro`` (re-seeded, so every call with one seed sees the same episodes); ``options``
    go to :func:`~modsoccer.behaviours.evaluation.evaluate_policy` (``per_episode``).
    """
    macro.env.random_state.seed(seed)
    return evaluate_policy(
        macro, ModelPolicy(model, macro, settings.observation), episodes, **options
    )


def episode_returns(model, settings: BaselineSettings, episodes: int, seed: int) -> list[float]:
    """Each episode's return of ``model``'s greedy policy, by the package's episode loop."""
    macro = evaluation_env(settings, seed)
    policy = ModelPolicy(model, macro, settings.observation)
    return [run_episode(macro, policy).ret for _ in range(episodes)]
