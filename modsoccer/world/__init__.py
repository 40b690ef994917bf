"""The world, before anything perceives it: takes nothing, gives the off-screen GL backend
(``gl``), the MJCF assets' location (``assets``) and the seven primitives (``actions``). The
tasks built on them (``modsoccer.tasks``) and the models (``modsoccer.mjcf``) stay at the top
of the repository.
"""
