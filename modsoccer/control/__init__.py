"""Control: takes an environment and its perception, gives actions carried out. ``macro``
repeats one primitive until the discrete state changes (the paper's macro-action); ``scripted``
holds the policies that drive from privileged poses; ``episodes`` is the one episode loop every
evaluation, recording and video runs.
"""
