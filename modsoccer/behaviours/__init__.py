"""The two behaviour modules (paper, section 5): takes the macro-action environment, gives each
module's Q table. ``spec`` says what each module sees and how it discounts, ``training`` learns
one by Q-learning (with LEM for shooting), ``evaluation`` scores a greedy policy on Table 1's
columns.
"""

from modsoccer.behaviours.spec import MODULES, ModuleSpec

__all__ = ["MODULES", "ModuleSpec"]
