"""Shaping: input shapers (ZV, ZVD, EI, NZV, EI2, EI3; cascaded over modes), the rest-to-rest
profiles they shape (harmonic, poly5, bangbang), compressed so that the shaped move takes tf, a
shaper whose period changes during the move (varying.py), and
shaped moves as plans the service returns beside the planner's."""
