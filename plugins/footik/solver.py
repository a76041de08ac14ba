"""The analytic two-joint IK of "Inverse Kinematics (2 joints) for foot placement", vectorised in numpy.

Everything here is in one space of the caller's choosing (the modifier uses
passkit world: right-handed, +Y up, metres); the maths is rotation- and
scale-invariant, so any orthonormal frame with uniform units works.

For a leg hip ``H``, knee ``K``, foot ``F`` and a target ``T``, with bone
lengths ``l1 = |K - H|``, ``l2 = |F - K|`` and ``d = |T - H|``:

1. **Reach.** ``d`` is clamped to ``[|l1 - l2|, l1 + l2]``; the foot goes to
   ``F' = H + a * d_c`` with the axis ``a = (T - H) / d``. A reachable target
   is hit exactly; an unreachable one gives the leg fully extended toward
   it (or folded toward it when it is closer than ``|l1 - l2|``).
2. **Arbitrary solution (law of cosines).** ``cos(alpha) = (l1^2 + d_c^2 -
   l2^2) / (2 l1 d_c)``; with ``u`` any unit vector perpendicular to ``a``
   (here: the world axis least aligned with ``a``, orthogonalised), the
   thigh direction ``v = cos(alpha) a + sin(alpha) u`` reaches the target.
3. **Closest to the artist.** Rotating ``v`` about ``a`` by ``theta``
   (Rodrigues, the same rotation as the blog post's quaternion) gives
   ``v'(theta) = v cos(theta) + (a x v) sin(theta) + a (a.v)(1 - cos(theta))``
   and, with ``k`` the artist's unit thigh ``(K - H)/l1``,

       cos(delta)(theta) = v'.k = A cos(theta) + B sin(theta) + C,
       A = v.k - (a.v)(a.k),  B = (a x v).k,  C = (a.v)(a.k).

   The first derivative ``-A sin(theta) + B cos(theta)`` is zero at
   ``theta0 = atan(B / A)`` and ``theta0 + pi``. The second derivative
   ``-A cos(theta) - B sin(theta)`` is negative at exactly one of them: that
   one maximises ``cos(delta)`` (it equals ``atan2(B, A)``). The knee is
   ``K' = H + l1 v'(theta)``.

Degenerate cases (all finite):

* ``A = B = 0`` (``sqrt(A^2 + B^2) < 1e-12``): ``cos(delta)`` does not depend on
  ``theta``, because the artist's knee lies on the hip-target line (or the
  leg is straight, ``alpha = 0``). The reference becomes the artist's bend
  direction, the component of ``K - H`` perpendicular to the artist's
  hip-foot line; if that is zero too (a straight artist leg on the line),
  ``theta = 0``: the arbitrary solution of step 2.
* Target at the hip (``d < 1e-12``): the axis is the artist's hip-foot
  direction, else its thigh, else ``-Y``; then as above (``d_c = |l1 - l2|``).
  With ``l1 = l2`` the foot ends at the hip and the thigh keeps the
  artist's direction.
* Zero-length thigh: ``K' = H`` and the foot goes ``l2`` toward the target;
  zero-length shin: ``F' = K'``, the thigh pointing at the target; both
  zero: everything collapses to ``H``.
"""

from __future__ import annotations

import numpy as np

from passkit.vectors import cross, dot, norm  # one numpy call each: the legs of a frame are a handful

__all__ = ["solve_two_joint", "solve_two_joint_detail", "cos_delta_coefficients"]

_TINY = 1e-12
_DOWN = np.array([0.0, -1.0, 0.0])
_EYE3 = np.eye(3)


def _unit(v, fallback):
    """``(v / |v|, |v|)`` over the last axis; ``fallback`` (broadcast) where ``|v| <= 1e-12``."""
    n = norm(v)
    out = np.empty_like(v)
    out[...] = fallback
    return np.divide(v, n[..., None], out=out, where=(n > _TINY)[..., None]), n


def _perpendicular(a):
    """A unit vector perpendicular to each unit ``a``: the world axis least aligned with it, orthogonalised."""
    e = _EYE3[np.argmin(np.abs(a), axis=-1)]
    return _unit(e - dot(e, a)[..., None] * a, 0.0)[0]


def cos_delta_coefficients(a, v, k, a_cross_v=None):
    """``(A, B, C)`` of ``cos(delta)(theta) = A cos(theta) + B sin(theta) + C`` (see the module docstring)."""
    av = dot(a, v)
    C = av * dot(a, k)
    return dot(v, k) - C, dot(cross(a, v) if a_cross_v is None else a_cross_v, k), C


def rotate_about(v, a, theta, a_cross_v=None):
    """Rodrigues: ``v`` rotated by ``theta`` about the unit axis ``a`` (``a_cross_v``: ``a x v`` when the caller has it)."""
    c = np.cos(theta)[..., None]
    s = np.sin(theta)[..., None]
    return v * c + (cross(a, v) if a_cross_v is None else a_cross_v) * s + a * dot(a, v)[..., None] * (1 - c)


def best_theta(A, B):
    """The zero of the first derivative that the second-derivative test says maximises ``cos(delta)``."""
    A, B = np.atleast_1d(A, B)
    nonzero = A != 0
    theta0 = np.divide(B, A, out=np.copysign(np.inf, B), where=nonzero)  # A = 0: atan(+-inf) = +-pi/2
    theta0 = np.arctan(theta0, out=theta0)
    second = -A * np.cos(theta0) - B * np.sin(theta0)  # d2/dtheta2 of cos(delta) at theta0
    theta = theta0 + np.pi * (second > 0)  # > 0: theta0 minimises; the other zero, theta0 + pi, maximises
    theta[np.hypot(A, B) < _TINY] = 0.0
    return theta


def _points(*xs):
    """The points as (N, 3) float64 arrays, broadcast together, and their broadcast shape."""
    arrays = [np.asarray(x, np.float64) for x in xs]
    if any(a.shape != arrays[0].shape for a in arrays):
        arrays = np.broadcast_arrays(*arrays)
    shape = arrays[0].shape
    return (arrays if len(shape) == 2 else [a.reshape(-1, 3) for a in arrays]), shape


def _solve(hip, knee, foot, target, detail: bool) -> dict:
    """The solve on (N, 3) float64 arrays; ``detail`` adds ``reachable`` (the rest is computed anyway)."""
    # the four vectors from the hip and along the leg, their lengths and directions in one go
    vectors = np.stack([knee - hip, foot - knee, foot - hip, target - hip])
    lengths = norm(vectors)
    with np.errstate(divide="ignore", invalid="ignore"):
        units = vectors / lengths[..., None]
    thigh = vectors[0]
    l1, l2, d = lengths[0], lengths[1], lengths[3]
    k_unit, artist_axis, a = units[0], units[2], units[3]
    short = lengths[[0, 2, 3]] <= _TINY
    if short.any():  # fallbacks, in order: -Y for the thigh, the thigh for hip-foot, hip-foot for hip-target
        k_unit[short[0]] = _DOWN
        artist_axis[short[1]] = k_unit[short[1]]
        a[short[2]] = artist_axis[short[2]]
    lo = np.abs(l1 - l2)
    hi = l1 + l2
    dc = np.minimum(np.maximum(d, lo), hi)  # np.clip(d, lo, hi)
    l1dc = l1 * dc
    # sin(alpha) = 2 area / (l1 d_c), the area by Kahan's stable Heron formula (sqrt(1 - cos^2)
    # loses half the digits near a straight leg); exactly 0 where d_c was clamped to a bound
    low, high = np.minimum(l1, dc), np.maximum(l1, dc)  # the three sides sorted: c_ <= b_ <= a_
    c_, b_, a_ = np.minimum(low, l2), np.maximum(low, np.minimum(high, l2)), np.maximum(high, l2)
    heron = (a_ + (b_ + c_)) * (c_ - (a_ - b_)) * (c_ + (a_ - b_)) * (a_ + (b_ - c_))
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_alpha = np.minimum(np.maximum((l1 * l1 + dc * dc - l2 * l2) / (2 * l1dc), -1.0), 1.0)
        sin_alpha = np.minimum(0.5 * np.sqrt(np.maximum(heron, 0.0)) / l1dc, 1.0)
    well = l1dc > _TINY
    straight = ~well | (dc >= hi) | (dc <= lo) | (sin_alpha <= 0.0)
    if straight.any():  # d_c at a bound (or no triangle): exactly straight or folded
        cos_alpha[~well] = 1.0
        sin_alpha[straight] = 0.0
        c = cos_alpha[straight]
        cos_alpha[straight] = np.sign(c) + (c == 0)
    u = _perpendicular(a)
    v = cos_alpha[..., None] * a + sin_alpha[..., None] * u
    axv = cross(a, v)
    A, B, C = cos_delta_coefficients(a, v, k_unit, axv)
    # degenerate: artist's knee on the hip-target line -> use the artist's bend direction
    flat = np.hypot(A, B) < _TINY
    if flat.any():
        bend = thigh - dot(thigh, artist_axis)[..., None] * artist_axis
        bend_unit, _ = _unit(bend, 0.0)
        A2, B2, _ = cos_delta_coefficients(a, v, bend_unit, axv)
        A[flat] = A2[flat]
        B[flat] = B2[flat]
    theta = best_theta(A, B)
    v_new = rotate_about(v, a, theta, axv)
    new_knee = hip + l1[..., None] * v_new
    new_foot = hip + dc[..., None] * a
    # l1 == l2 and the foot at the hip: the thigh keeps the artist's direction
    folded = (dc < _TINY) & (l1 > _TINY)
    if folded.any():
        new_knee[folded] = hip[folded] + l1[folded, None] * k_unit[folded]
    out = {"knee": new_knee, "foot": new_foot, "axis": a, "v": v, "v_new": v_new,
           "theta": theta, "A": A, "B": B, "C": C, "l1": l1, "l2": l2, "distance": d}
    if detail:
        out["reachable"] = (d <= hi * (1 + 1e-12) + _TINY) & (d >= lo * (1 - 1e-12) - _TINY)
    return out


def solve_two_joint_detail(hip, knee, foot, target) -> dict:
    """:func:`solve_two_joint` with the intermediate values (``axis``, ``v``, ``theta``, ``reachable``, ...)."""
    (hip, knee, foot, target), shape = _points(hip, knee, foot, target)
    out = _solve(hip, knee, foot, target, detail=True)
    if len(shape) != 2:
        out = {k: x.reshape(shape if x.ndim == 2 else shape[:-1]) for k, x in out.items()}
    return out


def solve_two_joint(hip, knee, foot, target) -> tuple[np.ndarray, np.ndarray]:
    """New ``(knee, foot)`` world positions so the foot reaches ``target``, closest to the artist's thigh.

    Arguments are (3,) points or (N, 3) arrays (broadcast together); the result
    has their broadcast shape, ``float64``. Bone lengths ``|knee - hip|`` and
    ``|foot - knee|`` are kept. Unreachable targets give the leg fully
    extended toward the target (folded toward it when closer than
    ``|l1 - l2|``); the degenerate cases are listed in the module docstring.
    """
    (hip, knee, foot, target), shape = _points(hip, knee, foot, target)
    out = _solve(hip, knee, foot, target, detail=False)
    return out["knee"].reshape(shape), out["foot"].reshape(shape)
