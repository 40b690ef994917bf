"""Compile the package's numba kernels once, into their on-disk cache (``__pycache__`` beside
each source), by driving every path that calls them: the projected and camera perceptions of
``shoot_avoid`` (fixed, adaptive and calibrated vision, a perturbed camera frame, the goal's
pose fitted to the image), the native physics step and the ARMA order selection.

Run by ``make setup`` after the install. Without it the first processes to need a kernel
compile it at the same time: ``make test``'s two workers and the processes their tests spawn
each paid the same ~30 CPU seconds at the suite's start on a fresh checkout. A kernel this
misses still compiles on first use, as before.
"""

from __future__ import annotations

import time

import numpy as np

from modsoccer.hidden.order import select_order
from modsoccer.perception import adaptive
from modsoccer.perception.switch import open_env
from modsoccer.states import shoot_avoid_space


def _drive(
    perception: str, vision: str = "fixed", profile: str | None = None, fit_goal: bool = False
) -> None:
    """A reset and one step of each primitive through one perception."""
    env, perceive = open_env("shoot_avoid", 0, perception, profile=profile, vision=vision)
    if fit_goal:
        perceive = adaptive.perceiver(vision, env, fit_goal=True)
    space = shoot_avoid_space()
    space.encode(perceive(env.reset()))
    for action in range(7):
        space.encode(perceive(env.step(action)))
    env.close()


def main() -> None:
    """Compile, and say how long it took."""
    start = time.process_time()
    _drive("projected")
    _drive("projected", profile="clean,latency=1:1")
    for vision in ("fixed", "adaptive", "calibrated"):
        _drive("camera", vision, profile="lab")
    _drive("camera", "adaptive", profile="lab", fit_goal=True)
    select_order(np.random.default_rng(0).standard_normal(200), 3)
    print(f"numba kernels compiled or found cached: {time.process_time() - start:.1f} CPU s")


if __name__ == "__main__":
    main()
