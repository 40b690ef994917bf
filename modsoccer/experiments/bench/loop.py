"""``modsoccer bench`` section ``loop``: where a projected control step's time goes, stage by
stage, in one run beside raw MuJoCo on the very same trajectory.

A random learner's macro-actions are rolled out once through :class:`MacroEnv`; its primitives
then drive every stage from the same start (the environment's random state is restored, so
the keeper draws alike), each stage adding one layer to the one before:

* ``raw``: the recorded actuator controls replayed with bare ``mj_step2``/``mj_step1`` calls;
* ``composer``: dm_control's own ``composer.Environment.step``, for reference;
* ``python_step``: :class:`SoccerEnvironment` with its Python substep loop;
* ``env_step``: :class:`SoccerEnvironment` as the learners run it (the compiled substeps);
* ``percept``: ``env_step`` plus the projected percept;
* ``encode``: ``percept`` plus the composite state's encoding (the projected loop of the
  ``perception`` section);
* ``macro``: the learners' loop itself, ``MacroEnv.step`` over the same primitives.

Stages take turns, repeat by repeat, so that a shared machine's drifting load falls on all
alike; each keeps its best repeat, timed in this thread's CPU time (a busy machine's waits for
a core do not count). A stage's cost is its time a control step minus the
previous stage's (``cost_<stage>_us``); ``raw`` is the physics.
"""

from __future__ import annotations

import time

import numpy as np
from dm_control import composer

from modsoccer import states
from modsoccer.control.macro import MacroEnv
from modsoccer.experiments.bench.timing import Stopwatch
from modsoccer.experiments.bench.world import loop_steps, record_controls, replay_rate
from modsoccer.perception.switch import open_env
from modsoccer.tasks import build
from modsoccer.tasks.environment import SoccerEnvironment

STAGES = ("raw", "composer", "python_step", "env_step", "percept", "encode", "macro")
# The layers whose costs add up to the learners' loop, in order (composer and the Python
# loop are alternatives to env_step, shown for reference).
LAYERS = ("raw", "env_step", "percept", "encode", "macro")


def _macro_rollout(primitives: int, seed: int = 0) -> tuple[list[int], list[int]]:
    """A random learner's macro-actions until ``primitives`` primitives, and those primitives."""
    env, perceive = open_env("shoot_avoid", 0, "projected")
    macro = MacroEnv(env, perceive, states.shoot_avoid_space())
    rng = np.random.default_rng(seed)
    chosen, flat = [], []
    macro.reset()
    while len(flat) < primitives:
        action = int(rng.integers(7))
        step = macro.step(action)
        chosen.append(action)
        flat += [action] * step.k
        if step.last:
            macro.reset()
    env.close()
    return chosen, flat


def _environment(kind: str):
    """The shoot_avoid environment of seed 0 a stage steps, with projected perception."""
    env, perceive = open_env("shoot_avoid", 0, "projected")
    if kind == "env":
        return env, perceive
    task = env.task  # the same task, under another stepping class
    make = composer.Environment if kind == "composer" else SoccerEnvironment
    options = {} if kind == "composer" else {"native": False}
    other = make(
        build("shoot_avoid", task.settings),
        time_limit=task.settings.time_limit,
        random_state=0,
        strip_singleton_obs_buffer_dim=True,
        recompile_mjcf_every_episode=False,
        **options,
    )
    env.close()
    return other, None


def bench_loop(steps: int = 300, repeats: int = 3) -> dict:
    """Control steps/s of each stage (``loop_<stage>_steps_per_s``), each over raw MuJoCo
    (``loop_<stage>_over_raw``), and each layer's cost (``cost_<layer>_us``).
    """
    chosen, primitives = _macro_rollout(2 * loop_steps(steps))
    envs = {"env": _environment("env")}
    envs["composer"] = _environment("composer")
    envs["python"] = _environment("python")
    space = states.shoot_avoid_space()
    starts = {name: env.random_state.get_state() for name, (env, _) in envs.items()}
    # Reset once for the compile, then from the same random state at each use.
    for env, _ in envs.values():
        env.reset()
    envs["env"][0].random_state.set_state(starts["env"])
    episodes = record_controls(envs["env"][0], np.array(primitives))
    substeps = round(envs["env"][0].control_timestep() / envs["env"][0].physics.timestep())
    count = len(primitives)

    def steps_of(name: str, perceive_too: bool, encode_too: bool) -> float:
        env, perceive = envs[name]
        env.random_state.set_state(starts[name])
        env.reset()
        space.reset()
        watch = Stopwatch(time.thread_time)
        with watch:
            for action in primitives:
                timestep = env.step(action)
                if perceive_too:
                    percept = perceive(timestep)
                    if encode_too:
                        space.encode(percept)
                if timestep.last():
                    env.reset()
                    space.reset()
        return watch.seconds

    def macro() -> float:
        env, perceive = envs["env"]
        env.random_state.set_state(starts["env"])
        loop = MacroEnv(env, perceive, space)
        loop.reset()
        taken = 0
        with Stopwatch(time.thread_time) as watch:
            for action in chosen:
                step = loop.step(action)
                taken += step.k
                if step.last:
                    loop.reset()
        if taken != count:
            raise RuntimeError(f"the macro rollout took {taken} primitives, not {count}")
        return watch.seconds

    timers = {
        "raw": lambda: (
            count
            / replay_rate(envs["env"][0].physics, episodes, substeps, 1, True, time.thread_time)
        ),
        "composer": lambda: steps_of("composer", False, False),
        "python_step": lambda: steps_of("python", False, False),
        "env_step": lambda: steps_of("env", False, False),
        "percept": lambda: steps_of("env", True, False),
        "encode": lambda: steps_of("env", True, True),
        "macro": macro,
    }
    best = dict.fromkeys(STAGES, float("inf"))
    for _ in range(repeats):
        for stage in STAGES:
            best[stage] = min(best[stage], timers[stage]())
    for env, _ in envs.values():
        env.close()
    us = {stage: 1e6 * seconds / count for stage, seconds in best.items()}
    out: dict = {"loop_primitives": count}
    for stage in STAGES:
        out[f"loop_{stage}_steps_per_s"] = 1e6 / us[stage]
        out[f"loop_{stage}_over_raw"] = us["raw"] / us[stage]
    previous = 0.0
    for layer in LAYERS:
        out[f"cost_{layer}_us"] = us[layer] - previous
        previous = us[layer]
    return out
