"""distance.py without Blender: the per-bone angle budget bounds the shell's
displacement through the hierarchy, whatever the errors (within their
budgets) and the pose; checked with scipy's rotations."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from slerp_keys import distance


def random_rig(rng, n):
    """A tree of n bones: each parent earlier, random rest orientations and offsets, some zero-length."""
    parent = [-1] + [int(rng.integers(0, b)) for b in range(1, n)]
    rest = np.zeros((n, 4, 4))
    length = rng.uniform(0.2, 2.0, n)
    length[rng.random(n) < 0.15] = 0.0
    for b in range(n):
        m = np.eye(4)
        m[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        m[:3, 3] = rng.uniform(-1, 1, 3) if parent[b] < 0 else rest[parent[b], :3, 3] + rng.uniform(-1.5, 1.5, 3)
        rest[b] = m
    return distance.Rig([f"b{b}" for b in range(n)], parent, rest, length)


def as_wxyz(r):
    return r.as_quat()[..., [3, 0, 1, 2]]


@pytest.mark.parametrize("seed", range(6))
def test_errors_within_the_budget_keep_every_shell_within_the_distance(seed):
    rng = np.random.default_rng(seed)
    rig = random_rig(rng, 12)
    d = 0.05
    theta = distance.budget(rig, d)
    assert np.all(theta > 0) and np.all(theta <= distance.MAX_ANGLE)
    T, n = 200, len(rig.names)
    q = as_wxyz(Rotation.random(T * n, random_state=seed)).reshape(T, n, 4)
    # each bone off by exactly its budget, about a random axis: the worst each may do alone
    axis = rng.normal(size=(T, n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    err = as_wxyz(Rotation.from_rotvec((axis * theta[None, :, None]).reshape(-1, 3))).reshape(T, n, 4)
    off = as_wxyz(Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]]) *
                  Rotation.from_quat(err.reshape(-1, 4)[:, [1, 2, 3, 0]])).reshape(T, n, 4)
    loc = rng.uniform(-0.3, 0.3, (1, n, 3))
    scale = np.ones((1, n, 3))
    moved = distance.displacement(rig, distance.basis(q, loc, scale), distance.basis(off, loc, scale))
    assert moved.max() <= d * (1 + 1e-9)
    assert moved.max() > 0.2 * d, "the budget is so loose that nothing is tested"


def test_the_budget_of_a_chain():
    """Two bones along Y, lengths 1 and 2, the child at the parent's tail:
    the parent's shell and its child's reach 3 from its head, the child's 2
    from its own; both on a chain of 2: theta = d / (2 R)."""
    rest = np.stack([np.eye(4), np.eye(4)])
    rest[1, 1, 3] = 1.0
    rig = distance.Rig(["a", "b"], [-1, 0], rest, [1.0, 2.0])
    theta = distance.budget(rig, 0.1, cap=math.pi)
    np.testing.assert_allclose(theta, [0.1 / (2 * 3.0), 0.1 / (2 * 2.0)])


def test_a_rig_must_list_parents_first():
    with pytest.raises(ValueError, match="bone 'a' comes before its parent 'b'"):
        distance.Rig(["a", "b"], [1, -1], np.stack([np.eye(4)] * 2), [1.0, 1.0])
