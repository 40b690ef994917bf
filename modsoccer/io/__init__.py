"""Files, a low layer anything may use: takes records and frames, gives files written to a
temporary name first and renamed when complete (JSON, CSV, MP4, MCAP), and the provenance
that every figure records.
"""
