"""Train one baseline run in its folder: seeded, on a budget of primitives, with a learning
curve, saved models and resumption.

The folder::

    OUT/model.zip     the last saved model (SB3's own ``save``: parameters, optimiser state,
                      its counters, the primitives spent); every ``checkpoint_every`` and at
                      the end
    OUT/run.json      settings, seeds, primitives, wall seconds, provenance, the curve
    OUT/curve.csv     the learning curve, the package's columns (``env_steps``: primitives)

A run killed at any moment resumes from ``model.zip``: the parameters, the optimiser, the
primitives spent and the curve go on from there. What does not resume exactly (an
uninterrupted run and a resumed one differ from the resumption on): DQN's replay buffer (not
saved: it starts empty and refills, with ``learning_starts`` counted again), PPO's rollout in
progress (discarded), the episode in progress (a resumed run starts a new one, of seeds of its
own, so that no episode repeats), and the generators of torch, numpy and the action space
(reseeded from the run's seed and the primitives spent).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from modsoccer.baselines.algorithms import ALGORITHM_CLASSES
from modsoccer.baselines.env import evaluate_model, evaluation_env, training_env
from modsoccer.baselines.settings import BaselineSettings
from modsoccer.errors import UsageError
from modsoccer.io.atomic import atomic_path, write_json
from modsoccer.io.faults import crash_point
from modsoccer.io.provenance import provenance
from modsoccer.learning.loop import Seeds
from modsoccer.learning.runfolder import (
    CURVE_CSV,
    CURVE_NAMES,
    RUN_JSON,
    read_run_json,
    write_curve_csv,
)

MODEL = "model.zip"
SEED_LIMIT = 2**31  # SB3 seeds torch and numpy's legacy generator: below 2**32, kept positive


def model_seed(seed: int, primitives: int = 0) -> int:
    """The seed of run ``seed``'s model (torch, numpy, the action space), after ``primitives``
    primitives: its learner's child of :class:`~modsoccer.learning.loop.Seeds`, so it draws
    nothing the package's learners or evaluations draw.
    """
    base = Seeds.of(seed).learner
    return int(np.random.SeedSequence([*base.generate_state(2), primitives]).generate_state(1)[0])


def env_seed(seed: int, primitives: int = 0) -> int:
    """The training environment's first seed, after ``primitives`` primitives (0: the run's
    own, the package learners' :attr:`Seeds.env`).
    """
    if primitives == 0:
        return Seeds.of(seed).env
    return int(np.random.SeedSequence([Seeds.of(seed).env, primitives]).generate_state(1)[0])


class _Budget(BaseCallback):
    """Counts primitives (``info["k"]``), draws the curve, saves the model and stops at the
    budget.
    """

    def __init__(self, run: BaselineRun) -> None:
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        run = self.run
        model = self.model
        model.primitives_done += int(sum(info["k"] for info in self.locals["infos"]))
        run.episodes += int(np.sum(self.locals["dones"]))
        crash_point("decision")
        done = model.primitives_done
        if done >= run.next_eval or done >= run.settings.primitives:
            run.curve_point()
        if done >= run.next_save and done < run.settings.primitives:
            run.save()
        return done < run.settings.primitives


class BaselineRun:
    """One baseline run in folder ``out`` (see the module's docstring).

    Args:
        settings: The run's settings.
        seed: The run's seed.
        out: Its folder.
    """

    def __init__(self, settings: BaselineSettings, seed: int, out: str | Path) -> None:
        self.settings = settings.check()
        self.seed = int(seed)
        self.out = Path(out)
        self.curve: list[list[float]] = []
        self.episodes = 0
        self.wall_before = 0.0  # seconds of the runs before a resumption
        self.cpu_before = 0.0
        self._start = time.perf_counter()
        self._cpu_start = time.process_time()
        self._eval_macro = None
        self.model = None
        self.saved_at = 0  # primitives of the last saved model

    # -------------------------------------------------------------- the model and its env
    def _vec_env(self, primitives: int) -> DummyVecEnv:
        vec = DummyVecEnv([lambda: Monitor(training_env(self.settings))])
        vec.seed(env_seed(self.seed, primitives))
        return vec

    def _build(self):
        s = self.settings
        cls = ALGORITHM_CLASSES[s.algorithm]
        # Pixels come with the set-aside flags: SB3's CNN and an MLP of the flags, joined.
        policy = "MultiInputPolicy" if s.observation == "pixels" else "MlpPolicy"
        kwargs = s.algorithm_kwargs()
        kwargs.setdefault("policy_kwargs", {"net_arch": list(s.net)})
        model = cls(
            policy,
            self._vec_env(0),
            seed=model_seed(self.seed),
            device=s.device,
            verbose=0,
            **kwargs,
        )
        model.env.seed(env_seed(self.seed))  # SB3 seeded it with the model's seed
        model.primitive_budget = s.primitives
        model.primitives_done = 0
        return model

    def _load(self):
        s = self.settings
        record = read_run_json(self.out)
        if (
            record.get("settings") != json.loads(json.dumps(asdict(s)))
            or record["seed"] != self.seed
        ):
            raise UsageError(
                f"{self.out} holds a baseline run of other settings or seed: use another folder"
            )
        self.curve = [list(map(float, row)) for row in record["curve_values"]]
        self.episodes = int(record["episodes"])
        self.wall_before = float(record["wall_seconds"])
        self.cpu_before = float(record.get("cpu_seconds", 0.0))
        cls = ALGORITHM_CLASSES[s.algorithm]
        model = cls.load(self.out / MODEL, device=s.device)
        done = self.saved_at = int(model.primitives_done)
        model.set_env(self._vec_env(done))
        model.set_random_seed(model_seed(self.seed, done))
        model.env.seed(env_seed(self.seed, done))
        model.primitive_budget = s.primitives
        return model

    @property
    def next_eval(self) -> int:
        """Primitives at which the next curve point is due."""
        return (len(self.curve) + 1) * self.settings.eval_every

    @property
    def next_save(self) -> int:
        """Primitives at which the next model is saved."""
        every = self.settings.checkpoint_every
        return (self.saved_at // every + 1) * every

    # -------------------------------------------------------------- curve and files
    def evaluate(self, episodes: int, seed: int, **options) -> dict:
        """Table 1's metrics of the model's greedy policy on ``episodes`` of ``seed``."""
        if self._eval_macro is None:
            self._eval_macro = evaluation_env(self.settings, seed)
        return evaluate_model(
            self.model, self.settings, self._eval_macro, episodes, seed, **options
        )

    def curve_point(self) -> None:
        """Evaluate the model on the curve's episodes (the run's own seed) and note it."""
        m = self.evaluate(self.settings.eval_episodes, Seeds.of(self.seed).eval)
        nan = float("nan")
        values = {
            "env_steps": self.model.primitives_done,
            "wall_seconds": self.wall_seconds,
            "episodes": self.episodes,
            "success_pct": m["success_pct"],
            "mean_return": m["mean_return"],
            "mean_steps_to_shoot": m["mean_steps_to_shoot"],
            "mean_steps_to_collision": m.get("mean_steps_to_collision"),
        }
        self.curve.append([nan if values.get(k) is None else float(values[k]) for k in CURVE_NAMES])
        crash_point("curve")

    @property
    def wall_seconds(self) -> float:
        """Seconds of training so far, resumptions included."""
        return self.wall_before + time.perf_counter() - self._start

    @property
    def cpu_seconds(self) -> float:
        """CPU seconds of this process's training so far, resumptions included (on a shared
        machine a steadier measure of cost than wall time).
        """
        return self.cpu_before + time.process_time() - self._cpu_start

    def record(self) -> dict:
        """run.json's content."""
        return {
            "kind": "baseline",
            "settings": asdict(self.settings),
            "seed": self.seed,
            "model_seed": model_seed(self.seed),
            "env_seed": env_seed(self.seed),
            "primitives": int(self.model.primitives_done),
            "algorithm_steps": int(self.model.num_timesteps),
            "episodes": self.episodes,
            "wall_seconds": self.wall_seconds,
            "cpu_seconds": self.cpu_seconds,
            "device": str(self.model.device),
            "curve_values": self.curve,
            "provenance": provenance(),
        }

    def save(self) -> None:
        """Save the model, then run.json (atomically, in that order: a run.json always
        describes a model.zip at least as far along).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        self.saved_at = int(self.model.primitives_done)
        with atomic_path(self.out / MODEL) as tmp, open(tmp, "wb") as f:
            self.model.save(f)  # a file object: SB3 would append .zip to a path's name
        write_json(self.out / RUN_JSON, self.record())

    # -------------------------------------------------------------- running
    def run(self) -> dict:
        """Train to the budget (resuming from a saved model, if the folder holds one) and
        write the run's files; returns run.json's content.
        """
        torch.set_num_threads(self.settings.threads)
        resumed = (self.out / MODEL).is_file() and (self.out / RUN_JSON).is_file()
        self.model = self._load() if resumed else self._build()
        # A logger of no outputs: SB3's default makes a folder in the system's temporary
        # directory (SB3-<date>) for every learn() call, left behind by every run.
        self.model.set_logger(Logger(None, []))
        self._start, self._cpu_start = time.perf_counter(), time.process_time()
        if self.model.primitives_done < self.settings.primitives:
            # SB3 counts its own steps (macro-actions), at most one a primitive.
            self.model.learn(
                total_timesteps=self.settings.primitives,
                callback=_Budget(self),
                reset_num_timesteps=not resumed,
            )
        self.save()
        write_curve_csv(self.out / CURVE_CSV, self.curve)
        return self.record()


def train(settings: BaselineSettings, seed: int, out: str | Path) -> BaselineRun:
    """Train (or resume, or return a finished) baseline run in ``out``."""
    run = BaselineRun(settings, seed, out)
    run.run()
    return run
