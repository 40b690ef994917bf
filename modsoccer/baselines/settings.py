"""A deep RL baseline run's settings: the algorithm, what it sees, its budget in primitives,
the world it acts in (the coordinators' own), its curve and checkpoints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from modsoccer.baselines.observations import check_observation
from modsoccer.control.macro import MacroSettings
from modsoccer.coordination.methods import BASELINE_ALGORITHMS as ALGORITHMS
from modsoccer.coordination.methods import check_device
from modsoccer.errors import UsageError
from modsoccer.perception.switch import check_perception, keeper_changes, world_changes

TASKS = ("shoot", "shoot_avoid")

# Stable-Baselines3's keyword arguments of each algorithm, where its defaults (tuned for Atari
# and MuJoCo locomotion over millions of steps) do not fit a budget of 10^5-10^6 primitives
# of 4-5 primitives a macro-action; overrides come through ``BaselineSettings.hyper``.
DEFAULT_HYPER: dict[str, dict[str, Any]] = {
    "dqn": {
        # More updates a step and a shorter warm-up than SB3's own: on `shoot` from the state,
        # 30,000 primitives, these made 80 % success on 50 held-out episodes, against 6 % with
        # learning_starts 1,000, train_freq 4, target_update_interval 1,000, exploration 0.5
        # (docs/decisions.md, "Deep RL baselines").
        "learning_rate": 1e-3,
        "buffer_size": 100_000,
        "learning_starts": 300,
        "batch_size": 32,
        "train_freq": 1,
        "target_update_interval": 300,
        "exploration_fraction": 0.3,  # of the budget in primitives (the run's clock)
        "exploration_final_eps": 0.05,
    },
    "ppo": {
        "learning_rate": 3e-4,
        "n_steps": 512,
        "batch_size": 64,
        "n_epochs": 4,
        "ent_coef": 0.01,
    },
}
# A replay buffer of camera images (43 kB each) holds 10,000 of them: 430 MB, not 4.3 GB.
PIXEL_HYPER: dict[str, dict[str, Any]] = {"dqn": {"buffer_size": 10_000}, "ppo": {}}


@dataclass(frozen=True)
class BaselineSettings:
    """One baseline run.

    Attributes:
        algorithm: ``dqn`` or ``ppo`` (Stable-Baselines3).
        observation: ``state``, ``features`` or ``pixels``
            (:mod:`modsoccer.baselines.observations`).
        task: ``shoot_avoid`` (Table 1's task, chasing keeper) or ``shoot`` (the shooter's).
        primitives: The budget: primitives (0.1 s control steps) of training, the package's
            unit, whatever an algorithm's own step is (here one macro-action).
        perception: ``projected`` or ``camera`` (``pixels`` renders: always ``camera``).
        episode_seconds: The episode's time limit.
        gamma: The discount per macro-action, as the package's learners'.
        macro: When a macro-action ends (the coordinators').
        keeper: Changes to the keeper (as ``CoordinationSettings.keeper``).
        world: Changes to the task (as ``CoordinationSettings.world``).
        states: Changes to the state settings (the shooter run's ``states``).
        eval_every: Primitives between curve points.
        eval_episodes: Greedy episodes a curve point (seeds of the run's own).
        checkpoint_every: Primitives between saved models.
        device: torch's device: ``auto`` (a GPU where torch sees one), ``cpu``, ``cuda``.
        threads: torch's CPU threads (one: an experiment runs one worker a core).
        net: Hidden layer widths of the MLP (``state``, ``features``).
        hyper: Stable-Baselines3 keyword arguments over :data:`DEFAULT_HYPER`.
    """

    algorithm: str = "dqn"
    observation: str = "state"
    task: str = "shoot_avoid"
    primitives: int = 150_000
    perception: str = "projected"
    episode_seconds: float = 60.0
    gamma: float = 0.9
    macro: MacroSettings = field(default_factory=MacroSettings)
    keeper: dict[str, Any] = field(default_factory=dict)
    world: dict[str, Any] = field(default_factory=dict)
    states: dict[str, Any] = field(default_factory=dict)
    eval_every: int = 50_000
    eval_episodes: int = 20
    checkpoint_every: int = 25_000
    device: str = "auto"
    threads: int = 1
    net: tuple[int, ...] = (64, 64)
    hyper: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "keeper", keeper_changes(self.keeper))
        object.__setattr__(self, "world", world_changes(self.world))
        object.__setattr__(self, "net", tuple(int(n) for n in self.net))
        if isinstance(self.macro, dict):
            object.__setattr__(self, "macro", MacroSettings(**self.macro))

    def check(self) -> BaselineSettings:
        """``self`` if every field is in range, else a one-line UsageError."""
        if self.algorithm not in ALGORITHMS:
            raise UsageError(
                f"unknown algorithm {self.algorithm!r}: choose one of {', '.join(ALGORITHMS)}"
            )
        check_observation(self.observation)
        check_perception(self.perception)
        if self.task not in TASKS:
            raise UsageError(f"unknown task {self.task!r}: choose one of {', '.join(TASKS)}")
        for name in ("primitives", "eval_every", "eval_episodes", "checkpoint_every", "threads"):
            if getattr(self, name) < 1:
                raise UsageError(f"{name} must be positive, got {getattr(self, name)}")
        check_device(self.device)
        return self

    @property
    def sees(self) -> str:
        """The perception the run uses: the camera for pixels, else its own."""
        return "camera" if self.observation == "pixels" else self.perception

    def algorithm_kwargs(self) -> dict[str, Any]:
        """Stable-Baselines3's keyword arguments of the run's algorithm (no seed, no env)."""
        pixels = PIXEL_HYPER[self.algorithm] if self.observation == "pixels" else {}
        return {**DEFAULT_HYPER[self.algorithm], **pixels, "gamma": self.gamma, **self.hyper}
