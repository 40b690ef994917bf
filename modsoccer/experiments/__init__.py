"""Experiments: takes presets and sweeps, gives the paper's tables, reports and figures
(``reproduce``, ``report``, ``figures``), sweeps over settings and seeds (``sweep``), on the
cores of one machine or on Ray (``runner``, ``ray_backend``), and the benchmark (``bench``)
and diagnostics (``diagnostics``).
"""
