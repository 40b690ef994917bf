"""Experiments: the paper's tables reproduced (``reproduce``), on the cores of one machine
(``runner``), from presets (``presets``), into tables, a report and figures.
"""
