"""Coordinating the two behaviour modules in ``shoot_avoid`` (paper, sections 2.2 and 3).

One file a method: ``only_shooting``, ``summation`` (eq. 2), ``switching`` (eq. 3, both
priorities), ``relearning`` (eq. 4) and ``modular`` (section 3), which clusters the composite
state space with :class:`ISODATA`.
"""

from modsoccer.coordination.isodata import ISODATA

__all__ = ["ISODATA"]
