"""The double pendulum's energy, written out independently of the models' Lagrangians:
the damping tests' energy balances (crane and hoist) use it."""
import numpy as np


def pendulum_energy(X, L1, L2, m1, m2, g):
    """T + V of the double pendulum hanging from a cart at rest, from the rows th1, th2
    (relative), th1', th2' of ``X`` ((4 or more, T)), upper cable length ``L1`` (a number
    or a row)."""
    p1, p2 = X[0], X[0] + X[1]
    d1, d2 = X[2], X[2] + X[3]
    T = 0.5 * m1 * (L1 * d1) ** 2 + 0.5 * m2 * ((L1 * d1) ** 2 + (L2 * d2) ** 2
                                                 + 2 * L1 * L2 * d1 * d2 * np.cos(p1 - p2))
    V = -g * (m1 * L1 * np.cos(p1) + m2 * (L1 * np.cos(p1) + L2 * np.cos(p2)))
    return T + V
