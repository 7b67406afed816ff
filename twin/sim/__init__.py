"""The sampled closed loop (one for every plant), its records and metrics."""
