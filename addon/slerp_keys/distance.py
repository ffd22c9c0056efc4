"""The DISTANCE tolerance: how far points on a shell around each bone move
in the armature's space when the rotations change, through the hierarchy
(docs/MATH.md, "Distance tolerance"). No bpy here: the glue (api.py) reads
the rest pose into a Rig and the local rotations into arrays.

Conventions: positions in the armature's space (scene units before the
armature object's own transform: an object scale of 1 keeps them scene
units), matrices 4x4 row-major acting on column vectors, quaternions
(w, x, y, z), times in frames.
"""
from dataclasses import dataclass

import numpy as np

from . import rotations as rot

#: most a bone's rotation may stray under DISTANCE, where its shell and
#: those of its children are so small that the distance alone would allow more
MAX_ANGLE = np.radians(5.0)


@dataclass
class Rig:
    """An armature's rest pose. names: (B,); parent: (B,) index of the
    parent bone, -1 for a root, every parent before its children; rest:
    (B, 4, 4) each bone's rest matrix in armature space (Blender's
    Bone.matrix_local: head at its origin, the bone along its +Y); length:
    (B,) bone lengths."""
    names: list
    parent: np.ndarray
    rest: np.ndarray
    length: np.ndarray

    def __post_init__(self):
        self.parent = np.asarray(self.parent, dtype=np.int64)
        self.rest = np.asarray(self.rest, dtype=float)
        self.length = np.asarray(self.length, dtype=float)
        for b, a in enumerate(self.parent):
            if a >= b:
                raise ValueError(f"bone {self.names[b]!r} comes before its parent {self.names[a]!r}")
        self._relative = None

    def path(self, b):
        """Bone b and its ancestors, b first."""
        out = [b]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return out

    def rest_relative(self):
        """(B, 4, 4) each bone's rest matrix in its parent's rest space (computed once)."""
        if self._relative is None:
            rel = self.rest.copy()
            has = self.parent >= 0
            rel[has] = np.linalg.inv(self.rest[self.parent[has]]) @ self.rest[has]
            self._relative = rel
        return self._relative


def shell(length):
    """(P, 4) homogeneous points of a bone's shell in its own space: its
    head, its tail and the points one bone length from the head along the
    other five axis directions (a zero-length bone: its head only, seven
    times)."""
    L = float(length)
    return np.array([[0, 0, 0, 1], [0, L, 0, 1], [0, -L, 0, 1], [L, 0, 0, 1], [-L, 0, 0, 1], [0, 0, L, 1],
                     [0, 0, -L, 1]], float)


def rest_points(rig):
    """(B, P, 3) every bone's shell points at rest, armature space."""
    return np.stack([(rig.rest[b] @ shell(rig.length[b]).T).T[:, :3] for b in range(len(rig.names))])


def reach(rig):
    """(B, B) r[a, b]: how far bone b's shell points reach from bone a's
    head at most (rest pose: the chain is rigid between them), 0 where a is
    not b or one of its ancestors."""
    pts = rest_points(rig)
    heads = rig.rest[:, :3, 3]
    n = len(rig.names)
    r = np.zeros((n, n))
    for b in range(n):
        for a in rig.path(b):
            r[a, b] = np.max(np.linalg.norm(pts[b] - heads[a], axis=1))
    return r


def budget(rig, distance, cap=MAX_ANGLE):
    """(B,) radians: a rotation tolerance per bone such that, with every
    bone within its own, no shell point moves more than `distance`.

    A rotation error theta of bone a turns everything below it about a's
    head by theta, moving a point r from that head by 2 r sin(theta / 2) <=
    r theta; the errors along a chain add at most. With N_a the most bones
    on any root-to-leaf chain through a and R_a the farthest any shell point
    of a or below reaches from a's head, theta_a = distance / (N_a R_a)
    keeps every chain's sum within the distance (each of its at most N
    bones takes at most distance / N); at most `cap`."""
    r = reach(rig)
    n = len(rig.names)
    depth = np.array([len(rig.path(b)) for b in range(n)])
    longest = depth.copy()                       # the deepest chain below each bone, counted from the root
    for b in range(n - 1, -1, -1):
        a = rig.parent[b]
        if a >= 0:
            longest[a] = max(longest[a], longest[b])
    far = r.max(axis=1)
    with np.errstate(divide="ignore"):
        theta = np.where(far > 0, distance / (longest * np.maximum(far, 1e-300)), cap)
    return np.minimum(theta, cap)


def basis(quats, location, scale):
    """(T, B, 4, 4) pose-bone basis matrices (Blender's matrix_basis:
    translation, then rotation, then scale) from unit quaternions (T, B, 4),
    locations and scales (T, B, 3) (or broadcastable)."""
    quats = np.asarray(quats, float)
    m = np.zeros(quats.shape[:-1] + (4, 4))
    m[..., :3, :3] = rot.matrix_from_quat(quats) * np.asarray(scale, float)[..., None, :]
    m[..., :3, 3] = location
    m[..., 3, 3] = 1.0
    return m


def pose_points(rig, basis_):
    """(T, B, P, 3) the shell points in armature space when bone b has the
    basis matrix basis_[t, b] (T, B, 4, 4): each bone's pose matrix is its
    parent's pose matrix, its rest matrix relative to its parent and its
    basis (Blender's pose.bones[...].matrix for bones that inherit rotation
    and scale and use local location, as imported rigs do)."""
    rel = rig.rest_relative()
    T, n = basis_.shape[0], len(rig.names)
    pose = np.empty((T, n, 4, 4))
    for b in range(n):
        local = rel[b] @ basis_[:, b]
        pose[:, b] = local if rig.parent[b] < 0 else pose[:, rig.parent[b]] @ local
    pts = np.stack([shell(rig.length[b]).T for b in range(n)])         # (B, 4, P)
    return np.swapaxes(pose[:, :, :3] @ pts, -1, -2)                    # (T, B, P, 3)


def displacement(rig, basis_a, basis_b):
    """(T, B) how far each bone's shell points are apart at most between two
    poses of the rig (scene units)."""
    return np.linalg.norm(pose_points(rig, basis_a) - pose_points(rig, basis_b), axis=-1).max(axis=-1)
