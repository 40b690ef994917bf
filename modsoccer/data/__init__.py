"""Data the package ships: module runs made by its own ``modsoccer train`` (``modules/``), from
which the quick preset of ``modsoccer reproduce`` starts.
"""
