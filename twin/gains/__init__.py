"""Controller gains: the stored defaults, gains files, scaling to other plants, tuning."""
