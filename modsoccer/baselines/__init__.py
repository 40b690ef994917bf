"""Deep RL baselines (the optional extra ``modsoccer[baselines]``): Stable-Baselines3's DQN
and PPO through the package's Gymnasium environments, on the state, the percept's features or
the camera's pixels, budgeted in primitives and evaluated by the package's own evaluation on
Table 1's held-out episodes.

- :mod:`.observations`: what a baseline sees; :mod:`.settings`: a run's settings;
- :mod:`.env`: the training environment, the evaluation environment and the model as a policy;
- :mod:`.algorithms`: DQN and PPO on the primitives' clock; :mod:`.training`: one run;
- :mod:`.jobs`: a baseline as a further method of ``modsoccer reproduce``.
"""
