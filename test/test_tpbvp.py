"""Mesh refinement of the collocation solver (no solves)."""
import numpy as np

from robust_traj.planning.tpbvp import observed_order, refine


def test_refine_keeps_the_old_nodes_and_splits_by_the_error():
    s = np.array([0.0, 0.5, 0.7, 1.0])
    err = np.array([1e-3, 1e-9, 1e-4])
    s_new, parent, split = refine(s, err, 1e-6)
    assert np.all(np.diff(s_new) > 0)
    assert set(s).issubset(set(s_new))
    # k = ceil((err / (tol/3))^(1/3)): 15 and 7 parts; the accurate interval stays whole
    assert list(np.bincount(parent)) == [15, 1, 7]
    assert list(split[parent == 0]) == [15] * 15
    # uniform children
    assert np.allclose(np.diff(s_new[:16]), 0.5 / 15)


def test_slow_decay_splits_more():
    s = np.array([0.0, 1.0])
    err = np.array([1e-3])
    k3 = len(refine(s, err, 1e-6)[0]) - 1
    k1 = len(refine(s, err, 1e-6, order=1.0)[0]) - 1
    assert k3 == 15 and k1 == 32  # capped at max_split


def test_observed_order():
    # err fell by 2^3 over a split in 2: order 3; by 2 only: order 1; no split: default
    p = observed_order(np.array([1.0, 4.0, 5.0]), np.array([8.0, 8.0, 5.0]),
                       np.array([2, 2, 1]))
    assert np.allclose(p, [3.0, 1.0, 3.0])
