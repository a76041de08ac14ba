"""Rigid poses as numpy: quaternions ``(x, y, z, w)`` (pybullet's order), positions in metres.

A pose ``(p, q)`` maps a point ``x`` of its frame to ``R(q) x + p`` (column
vectors). USD's row-vector matrices are converted at the edges
(:func:`pose_from_matrix`, :func:`matrix_from_pose`): ``Gf.Matrix4d`` rows are
``R^T`` and the translation is the last row.
"""

from __future__ import annotations

import numpy as np

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis (numpy's ``cross`` costs several times more for a few rows)."""
    return np.stack([
        a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
        a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
        a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
    ], axis=-1)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation ``b`` then ``a`` (Hamilton product ``a b``), over the last axis."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vector = aw * bv + bw * av + _cross(av, bv)
    scalar = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([vector, scalar], axis=-1)


def qconj(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    q = np.asarray(q, np.float64)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q) v`` over the last axis (``v + 2 w (u x v) + 2 u x (u x v)``, ``u`` the vector part)."""
    q = np.asarray(q, np.float64)
    v = np.asarray(v, np.float64)
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def qmatrix(q: np.ndarray) -> np.ndarray:
    """The 3x3 rotation matrices of unit quaternions over the last axis (column-vector convention)."""
    x, y, z, w = np.moveaxis(np.asarray(q, np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def qfrom_matrix(m: np.ndarray) -> np.ndarray:
    """The unit quaternion (``w >= 0``) of a 3x3 rotation matrix (Shepperd's method: the largest pivot)."""
    m = np.asarray(m, np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    pivots = [trace, m[0, 0], m[1, 1], m[2, 2]]
    k = int(np.argmax(pivots))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def qslerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Spherical interpolation from ``a`` (``t = 0``) to ``b`` (``t = 1``) along the shorter arc, over rows."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    angle = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(angle)
    small = sin < 1e-9
    safe = np.where(small, 1.0, sin)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * angle) / safe)
    wb = np.where(small, t, np.sin(t * angle) / safe)
    q = wa * a + wb * b
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def pose_from_matrix(rows: np.ndarray, meters_per_unit: float) -> tuple[np.ndarray, np.ndarray]:
    """The rigid pose ``(p metres, q)`` of a USD row-vector matrix with no scale or shear left in it."""
    rows = np.asarray(rows, np.float64)
    return rows[3, :3] * meters_per_unit, qfrom_matrix(rows[:3, :3].T)


def matrix_from_pose(p: np.ndarray, q: np.ndarray, meters_per_unit: float) -> np.ndarray:
    """USD row-vector matrices (stage units) of rigid poses ``(p metres, q)``, over leading axes."""
    p = np.asarray(p, np.float64)
    rows = np.zeros(p.shape[:-1] + (4, 4))
    rows[..., :3, :3] = np.swapaxes(qmatrix(q), -1, -2)
    rows[..., 3, :3] = p / meters_per_unit
    rows[..., 3, 3] = 1.0
    return rows


def axis_quat(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation by ``angle`` radians about the unit vector ``axis``."""
    s = np.sin(0.5 * angle)
    return np.array([*(np.asarray(axis, np.float64) * s), np.cos(0.5 * angle)])


#: the rotation taking +Z (Bullet's capsule and cylinder axis) onto the USD axis X, Y or Z
Z_ONTO_AXIS = {
    0: axis_quat(np.array([0.0, 1.0, 0.0]), np.pi / 2),
    1: axis_quat(np.array([1.0, 0.0, 0.0]), -np.pi / 2),
    2: IDENTITY.copy(),
}
