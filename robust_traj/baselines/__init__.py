"""Baselines: input shapers (ZV, ZVD, EI, NZV; cascaded over modes) and the rest-to-rest
profiles they shape (harmonic, poly5), compressed so that the shaped move takes tf."""
