"""The front door with the hoist: one value per joint in, samples of both joints out."""
import numpy as np
import pytest

import robust_traj as rt


@pytest.fixture(scope="module")
def hoist():
    return rt.plan("hoist")


def test_the_hoist_is_planned_and_sampled_per_joint(hoist):
    """Robust to L2: the predicted residual below 1e-5 m, at L2 x0.8 and x1.2 about 1 mm;
    positions (T, 2) from (0, 0.8) to (0.3, 0.47), and ``at_time`` on the plan's own
    polynomials equal to the samples at the sample times."""
    assert hoist.success and hoist.robust == ("L2",)
    assert hoist.residual < 1e-5 and max(hoist.perturbed.values()) < 2e-3
    s = hoist.samples
    assert s.position.shape == (len(s.t), 2) and s.velocity.shape == (len(s.t), 2)
    np.testing.assert_allclose(s.position[0], [0.0, 0.8], atol=1e-12)
    np.testing.assert_allclose(s.position[-1], [0.3, 0.47], atol=1e-9)
    at = hoist.at_time(s.t[::25])
    np.testing.assert_allclose(at.position, s.position[::25], atol=1e-9)
    np.testing.assert_allclose(at.velocity, s.velocity[::25], atol=1e-9)
    assert hoist.at_time(1.5).position.shape == (2,)


@pytest.mark.parametrize("kwargs, keyword", [
    (dict(goal=0.3), "goal"),
    (dict(u_max=[0.5, 0.3, 0.1]), "u_max"),
    (dict(start=[0.0, "x"]), "start[1]"),
    (dict(goal=[0.0, 0.8]), "goal"),
])
def test_the_hoists_values_per_joint_are_checked_by_keyword(kwargs, keyword):
    with pytest.raises(rt.InputError) as err:
        rt.plan("hoist", **kwargs)
    assert err.value.field == keyword
