"""Files modsoccer writes: always to a temporary name first, renamed when complete."""
