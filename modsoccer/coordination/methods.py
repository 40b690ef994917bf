"""The names of the coordination methods, defined once: Table 1's six, in its order."""

FIXED = ("only_shooting", "summation", "avoidance_switching", "shooting_switching")
"""The methods that coordinate the modules by a fixed rule: nothing to learn."""

LEARNERS = ("relearning", "modular")
"""The methods that learn the coordination (re-learning, eq. 4; modular learning, section 3)."""

METHODS = (*FIXED, *LEARNERS)
"""Every coordination method, in Table 1's order."""
