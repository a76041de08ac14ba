"""The rigs foot IK drives: found once per stage, flattened into one batch for the per-frame maths.

:func:`find_rigs` validates every ``UsdSkel.Root`` with ``passkit:footik:legs`` (the attributes
of ``PasskitFootIKAPI``, read through the schema: ``docs/footik.md``) on the *reference stage* and keeps, per rig, the ``UsdSkel``
skeleton query and the SkelAnimation's ``translations`` / ``rotations`` attributes, so a
frame reads the artist's pose with three calls per rig and re-resolves nothing.

:class:`Crowd` lays the joints the IK touches out for batched numpy: the *relevant* joints
of every rig (each leg's hip, knee and ankle, the pelvis, and all their ancestors) in
slots sorted by depth after one root slot per rig (see :class:`~passkit_footik.pose.JointLevels`),
the legs as slot-index arrays, and each changed joint's index in the concatenated
animation arrays of all rigs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdSkel

from passkit.errors import PasskitError
from passkit.schema import values

from .pose import JointLevels

LEGS = "passkit:footik:legs"
ANKLE_HEIGHT = "passkit:footik:ankleHeight"
PELVIS = "passkit:footik:pelvis"
ALIGN_FOOT = "passkit:footik:alignFoot"
ENABLE = "passkit:footik:enable"


@dataclass
class Leg:
    hip: int  # skeleton joint indices
    knee: int
    ankle: int
    anim: tuple[int, int, int]  # indices in the animation's joint order
    ankle_height: float  # metres


@dataclass
class Rig:
    root: str  # SkelRoot path
    skeleton: str
    anim: str  # SkelAnimation path
    query: UsdSkel.SkeletonQuery  # on the reference stage
    parents: np.ndarray  # skeleton joint -> parent joint (-1: a root)
    legs: list[Leg]
    pelvis: int | None
    pelvis_anim: int | None
    align_foot: bool
    translations: Usd.Attribute  # the SkelAnimation's, on the reference stage
    rotations: Usd.Attribute
    anim_joints: int  # length of the animation's joints

    def write_paths(self) -> tuple[Sdf.Path, Sdf.Path]:
        anim = Sdf.Path(self.anim)
        return anim.AppendProperty("translations"), anim.AppendProperty("rotations")


def _descends(parents: np.ndarray, joint: int, ancestor: int) -> bool:
    j = int(parents[joint])
    while j >= 0:
        if j == ancestor:
            return True
        j = int(parents[j])
    return False


def find_rigs(ref: Usd.Stage, mpu: float) -> list[Rig]:
    """Every opted-in, enabled SkelRoot of ``ref`` as a :class:`Rig`; malformed attributes raise :class:`PasskitError` naming the prim."""
    rigs = []
    cache = UsdSkel.Cache()
    for prim in ref.Traverse():
        if not prim.IsA(UsdSkel.Root) or values.readable(prim, LEGS) is None:
            continue
        if not values.value(prim, ENABLE):
            continue
        where = f"{prim.GetPath()}"
        names = [str(n) for n in values.value(prim, LEGS)]
        if not names or len(names) % 3:
            raise PasskitError(f"{where}: {LEGS} must list hip, knee and ankle joints, three per leg (got {len(names)} names)")
        n_legs = len(names) // 3
        heights = values.value(prim, ANKLE_HEIGHT)
        heights = [float(heights)] * n_legs if np.ndim(heights) == 0 else [float(h) for h in heights]
        if len(heights) != n_legs:
            raise PasskitError(f"{where}: {ANKLE_HEIGHT} has {len(heights)} values for {n_legs} legs")
        pelvis_name = values.value(prim, PELVIS)
        cache.Populate(UsdSkel.Root(prim), Usd.PrimDefaultPredicate)
        skeletons = [p for p in Usd.PrimRange(prim) if p.IsA(UsdSkel.Skeleton)]
        for skel_prim in skeletons:
            query = cache.GetSkelQuery(UsdSkel.Skeleton(skel_prim))
            order = [str(j) for j in query.GetJointOrder()]
            if not all(n in order for n in names):
                continue
            anim_query = query.GetAnimQuery()
            if not anim_query:
                raise PasskitError(f"{where}: skeleton {skel_prim.GetPath()} has no skel:animationSource; foot IK overrides a SkelAnimation")
            anim = UsdSkel.Animation(anim_query.GetPrim())
            anim_order = [str(j) for j in anim.GetJointsAttr().Get() or []]
            parents = np.asarray(query.GetTopology().GetParentIndices(), np.int64)
            index = {n: i for i, n in enumerate(order)}

            def animated(name: str) -> int:
                if name not in anim_order:
                    raise PasskitError(f"{where}: joint {name} is not animated by {anim.GetPrim().GetPath()}; foot IK needs it in the animation's joints")
                return anim_order.index(name)

            legs = []
            for k in range(n_legs):
                hip, knee, ankle = names[3 * k: 3 * k + 3]
                h, kn, a = index[hip], index[knee], index[ankle]
                if not (_descends(parents, kn, h) and _descends(parents, a, kn)):
                    raise PasskitError(f"{where}: {LEGS} leg {k}: {knee} must descend from {hip} and {ankle} from {knee}")
                legs.append(Leg(h, kn, a, (animated(hip), animated(knee), animated(ankle)), heights[k] * mpu))
            pelvis = pelvis_anim = None
            if pelvis_name:
                pelvis_name = str(pelvis_name)
                if pelvis_name not in index:
                    raise PasskitError(f"{where}: {PELVIS} {pelvis_name} is not a joint of {skel_prim.GetPath()}")
                pelvis = index[pelvis_name]
                for leg in legs:
                    if not _descends(parents, leg.hip, pelvis) and leg.hip != pelvis:
                        raise PasskitError(f"{where}: {PELVIS} {pelvis_name} is not an ancestor of hip {order[leg.hip]}")
                pelvis_anim = animated(pelvis_name)
            rigs.append(Rig(
                root=str(prim.GetPath()), skeleton=str(skel_prim.GetPath()), anim=str(anim.GetPrim().GetPath()),
                query=query, parents=parents, legs=legs, pelvis=pelvis, pelvis_anim=pelvis_anim,
                align_foot=bool(values.value(prim, ALIGN_FOOT)),
                translations=anim.GetTranslationsAttr(), rotations=anim.GetRotationsAttr(), anim_joints=len(anim_order),
            ))
            break
        else:
            raise PasskitError(f"{where}: no Skeleton under it has all the joints {LEGS} names")
    return rigs


class Crowd:
    """Index arrays over all rigs' relevant joints and legs (see the module docstring).

    Joint slots: ``0 .. R-1`` are the rigs' roots (skeleton space to passkit world), then
    the relevant joints by depth. ``gather`` picks each slot's local matrix out of the
    concatenated ``ComputeJointLocalTransforms`` arrays of all rigs (root slots pick
    entry 0, unused). Legs are numbered rig by rig (``leg_start[r]`` is rig ``r``'s first).
    """

    def __init__(self, rigs: list[Rig]):
        self.rigs = rigs
        R = self.roots = len(rigs)
        joint_offset = np.cumsum([0] + [len(r.parents) for r in rigs]).astype(np.int64)
        self.anim_offset = np.cumsum([0] + [r.anim_joints for r in rigs]).astype(np.int64)
        entries = []  # (depth, rig, joint)
        for r, rig in enumerate(rigs):
            wanted = {j for leg in rig.legs for j in (leg.hip, leg.knee, leg.ankle)}
            if rig.pelvis is not None:
                wanted.add(rig.pelvis)
            relevant = set()
            for j in wanted:
                while j >= 0 and j not in relevant:
                    relevant.add(j)
                    j = int(rig.parents[j])
            for j in relevant:
                depth, p = 0, int(rig.parents[j])
                while p >= 0:
                    depth, p = depth + 1, int(rig.parents[p])
                entries.append((depth, r, j))
        entries.sort()
        slot = {(r, j): R + n for n, (_, r, j) in enumerate(entries)}
        S = R + len(entries)
        parent = np.zeros(S, np.int64)
        depth = np.full(S, -1, np.int64)
        self.gather = np.zeros(S, np.int64)
        for (d, r, j), s in zip(entries, range(R, S)):
            p = int(rigs[r].parents[j])
            parent[s] = r if p < 0 else slot[(r, p)]
            depth[s] = d
            self.gather[s] = joint_offset[r] + j
        self.levels = JointLevels(R, parent, depth)
        self.parent = parent
        self.slot_anim = np.full(S, -1, np.int64)  # slot -> index in the concatenated animation arrays
        self.slot_is_pelvis = np.zeros(S, bool)
        hip, knee, ankle, leg_rig, heights = [], [], [], [], []
        self.pelvis_slot = np.full(R, -1, np.int64)
        for r, rig in enumerate(rigs):
            for leg in rig.legs:
                hip.append(slot[(r, leg.hip)])
                knee.append(slot[(r, leg.knee)])
                ankle.append(slot[(r, leg.ankle)])
                leg_rig.append(r)
                heights.append(leg.ankle_height)
                for j, a in zip((leg.hip, leg.knee, leg.ankle), leg.anim):
                    self.slot_anim[slot[(r, j)]] = self.anim_offset[r] + a
            if rig.pelvis is not None:
                s = slot[(r, rig.pelvis)]
                self.pelvis_slot[r] = s
                self.slot_anim[s] = self.anim_offset[r] + rig.pelvis_anim
                self.slot_is_pelvis[s] = True
        self.hip, self.knee, self.ankle = (np.asarray(x, np.int64) for x in (hip, knee, ankle))
        self.leg_rig = np.asarray(leg_rig, np.int64)
        self.heights = np.asarray(heights, np.float64)
        self.leg_start = np.cumsum([0] + [len(r.legs) for r in rigs])[:-1].astype(np.int64)
        self.has_pelvis = self.pelvis_slot >= 0
        self.align = np.asarray([rigs[r].align_foot for r in leg_rig], bool)
        # the first level a stage's new locals can change (every later one is recomposed)
        level_of = self.levels.level_of
        self.first_level = {name: int(level_of[slots].min()) if len(slots) else 0
                            for name, slots in (("pelvis", self.pelvis_slot[self.has_pelvis]), ("hip", self.hip), ("knee", self.knee))}
        self.write_paths = [rig.write_paths() for rig in rigs]
