"""The learning core: takes a learner (its environment, table and rules), gives its Q table
learned, checkpointed and evaluated: TD updates, exploration, the greedy policy, the one
learning loop (``loop``, its checkpoint codec ``loop_state``) and run folders.

Pure numpy; it needs neither the simulator nor vision. ``td`` holds the TD errors (paper
eq. 1) and macro-action discounts, ``qtable`` the Q table of a module, ``exploration``
epsilon-greedy and Boltzmann selection with schedules, ``checkpoint`` atomic save and checked
load of a learner's state.
"""

from modsoccer.learning.checkpoint import (
    Checkpoint,
    load_checkpoint,
    restore_rng,
    rng_state,
    save_checkpoint,
)
from modsoccer.learning.exploration import (
    Boltzmann,
    Constant,
    EpsilonGreedy,
    ExponentialDecay,
    LinearDecay,
    boltzmann,
    boltzmann_probs,
    epsilon_greedy,
    epsilon_greedy_probs,
    greedy_action,
)
from modsoccer.learning.qtable import QTable
from modsoccer.learning.td import DISCOUNT_MODES, batch_q_learning, discount_for, q_learning

__all__ = [
    "DISCOUNT_MODES",
    "Boltzmann",
    "Checkpoint",
    "Constant",
    "EpsilonGreedy",
    "ExponentialDecay",
    "LinearDecay",
    "QTable",
    "batch_q_learning",
    "boltzmann",
    "boltzmann_probs",
    "discount_for",
    "epsilon_greedy",
    "epsilon_greedy_probs",
    "greedy_action",
    "load_checkpoint",
    "q_learning",
    "restore_rng",
    "rng_state",
    "save_checkpoint",
]
