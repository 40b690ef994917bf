"""Perception: takes a task's timestep, gives a :class:`Percept` (blobs of ball, goal, keeper
and lines). ``vision`` extracts it from the robot camera's image by HSV colour masks;
``projection`` computes the same record from the poses through the camera's pinhole model;
``switch`` opens an environment with either (``perception="camera" | "projected"``).
"""

from modsoccer.perception.percept import Blob, Percept
from modsoccer.perception.switch import PERCEPTIONS, Perceive, check_perception, open_env

__all__ = ["PERCEPTIONS", "Blob", "Perceive", "Percept", "check_perception", "open_env"]
