"""H.264 MP4 video through imageio-ffmpeg (libx264, yuv420p: plays in every browser)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from modsoccer.io.atomic import atomic_path


def write_mp4(
    path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float, preset: str = "medium"
) -> int:
    """Encode RGB frames into an MP4 at ``path``, atomically.

    Args:
        path: Output file. Written as ``path.partial`` and renamed when the encoder closes.
        frames: (H, W, 3) uint8 images, all the same size; H and W must be even (yuv420p).
        fps: Frames per second.
        preset: libx264's speed preset (``medium`` is its default; ``veryfast`` encodes a
            1280 x 720 frame about 3x faster for about 8 % more bytes).

    Returns:
        The number of frames written.

    """
    import imageio_ffmpeg

    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise ValueError("no frames to write")
    height, width = first.shape[:2]
    if height % 2 or width % 2:
        raise ValueError(f"frame size {width}x{height} must be even for yuv420p")
    count = 0
    with atomic_path(path) as partial:
        writer = imageio_ffmpeg.write_frames(
            str(partial),
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            output_params=["-f", "mp4", "-preset", preset],
            ffmpeg_log_level="error",
        )
        writer.send(None)  # start the encoder
        try:
            for frame in _chain(first, frames):
                writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
                count += 1
        finally:
            writer.close()
    return count


def _chain(first: np.ndarray, rest: Iterable[np.ndarray]) -> Iterable[np.ndarray]:
    yield first
    yield from rest


def side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Place two images side by side, scaling ``left`` (nearest) to ``right``'s height.

    The result's width is rounded up to an even number with black columns.
    """
    import cv2

    h = right.shape[0]
    w = max(2, round(left.shape[1] * h / left.shape[0]))
    left = cv2.resize(left, (w, h), interpolation=cv2.INTER_NEAREST)
    out = np.concatenate([left, right], axis=1)
    if out.shape[1] % 2:
        out = np.pad(out, ((0, 0), (0, 1), (0, 0)))
    return out


def caption(frame: np.ndarray, text: str, height: int = 28) -> np.ndarray:
    """``frame`` with a black strip below it holding ``text`` (white, one line)."""
    import cv2

    strip = np.zeros((height, frame.shape[1], 3), np.uint8)
    cv2.putText(
        strip,
        text,
        (6, height - 9),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.45,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return np.concatenate([frame, strip], axis=0)


def probe(path: str | Path) -> dict:
    """Codec, pixel format and frame count of an MP4, read back through ffmpeg."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = reader.__next__()
    n = sum(1 for _ in reader)
    return {
        "size": tuple(meta["size"]),
        "fps": meta["fps"],
        "codec": meta.get("codec", ""),
        "pix_fmt": meta.get("pix_fmt", ""),
        "frames": n,
    }
