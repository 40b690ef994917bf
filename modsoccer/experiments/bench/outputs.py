"""``modsoccer bench --section outputs``: what the outputs cost a frame, the lit overview
(:mod:`modsoccer.outputs.overview`) and each stage of a video (:mod:`modsoccer.outputs.videos`).

``python -m modsoccer.experiments.bench.outputs`` prints the overview's cost lit with several
shadow maps and flat, then the video's stages.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

import modsoccer
from modsoccer.experiments.bench.timing import Stopwatch, best_seconds
from modsoccer.io.video import write_mp4
from modsoccer.outputs.deciders import scripted
from modsoccer.outputs.overview import Overview, OverviewSettings
from modsoccer.outputs.playback import play
from modsoccer.outputs.videos import Composer, VideoSettings


def overview_frame_cost(
    settings: OverviewSettings, frames: int = 10, repeats: int = 3, seed: int = 0
) -> float:
    """Milliseconds an overview frame costs (the best of ``repeats`` blocks of ``frames``: the
    machine is shared), on a ``shoot_avoid`` scene after a short drive.
    """
    env = modsoccer.load("shoot_avoid", seed=seed, render_camera=False)
    env.reset()
    for _ in range(10):
        env.step(modsoccer.ACTIONS.index("forward_left"))
    overview = Overview(env.physics, settings)
    try:
        overview()  # the first frame builds GL state
        return 1e3 * best_seconds(overview, frames, repeats) / frames
    finally:
        overview.close()
        env.close()


def overview_variants() -> dict[str, tuple[str, OverviewSettings]]:
    """The overview looks timed: key -> (description, settings), the default among them."""
    base = OverviewSettings()
    replace = dataclasses.replace
    return {
        "flat": ("flat", replace(base, lit=False)),
        "lit": ("lit, no shadow, no MSAA", replace(base, shadow_size=0, samples=0)),
        "lit_msaa": ("lit, 4x MSAA, no shadow", replace(base, shadow_size=0)),
        "lit_msaa_shadow_1024": ("lit, 4x MSAA, shadow 1024 (default)", base),
        "lit_msaa_shadow_2048": ("lit, 4x MSAA, shadow 2048", replace(base, shadow_size=2048)),
        "lit_msaa_shadow_4096": ("lit, 4x MSAA, shadow 4096", replace(base, shadow_size=4096)),
    }


def video_frame_costs(frames: int = 60, seed: int = 0) -> dict:
    """Milliseconds a video frame costs, by stage, on ``frames`` steps of the chaser in
    ``shoot_avoid``: playing with the lit, the flat and no overview, composing, encoding.
    """
    settings = VideoSettings()
    seconds = frames / 10

    def played(overview):
        with Stopwatch() as watch:
            steps = list(
                play(
                    scripted("chase", seed, "shoot_avoid"),
                    "shoot_avoid",
                    seed,
                    1,
                    overview,
                    seconds,
                )
            )
        return steps, 1e3 * watch.seconds / len(steps)

    out: dict = {}
    _, out["play_no_overview_ms"] = played(None)
    robot = (112, 128)  # the robot camera's (height, width), TaskSettings' default
    flat = dataclasses.replace(settings, lit=False)
    _, out["play_flat_overview_ms"] = played(flat.overview(robot))
    steps, out["play_lit_overview_ms"] = played(settings.overview(robot))
    compose = Composer(settings, "chase", 1, tuple(modsoccer.ACTIONS), str, 10.0)
    with Stopwatch() as watch:
        images = [compose(step) for step in steps]
    out["compose_ms"] = 1e3 * watch.seconds / len(images)
    with tempfile.TemporaryDirectory() as folder:
        with Stopwatch() as watch:
            write_mp4(Path(folder) / "v.mp4", images, fps=10.0, preset=settings.preset)
        out["encode_ms"] = 1e3 * watch.seconds / len(images)
    out["frames"] = len(images)
    return {k: round(v, 1) if isinstance(v, float) else v for k, v in out.items()}


def bench_outputs(steps: int = 300, repeats: int = 3) -> dict:
    """``overview_<look>_ms`` for each of :func:`overview_variants` (best of ``repeats``
    blocks of 10 frames) and ``video_<stage>`` (:func:`video_frame_costs` over ``steps``
    frames, at most 60).
    """
    out: dict = {
        f"overview_{key}_ms": overview_frame_cost(settings, repeats=repeats)
        for key, (_, settings) in overview_variants().items()
    }
    costs = video_frame_costs(frames=min(steps, 60))
    return out | {f"video_{key}": value for key, value in costs.items()}


def main() -> None:
    """Print the cost of an overview frame, lit with several shadow maps and flat, and of a
    video frame by stage.
    """
    base = OverviewSettings()
    print(f"overview {base.width} x {base.height}, ms a frame:")
    for name, settings in overview_variants().values():
        print(f"  {name:38s} {overview_frame_cost(settings):6.1f}")
    print("video, ms a frame:", json.dumps(video_frame_costs()))


if __name__ == "__main__":
    main()
