"""The ``footik`` stage modifier: feet on terrain, as a session-layer override of the SkelAnimation.

Per rendered time code, for all opted-in SkelRoots (``passkit:footik:legs``, see
``docs/footik.md`` and ``docs/attributes.md``) at once: every step below is one batched numpy
computation over all legs of all rigs (the rigs and their index arrays, :mod:`passkit_footik.rigs`,
are found once per stage).

1. The artist's pose: ``UsdSkel.SkeletonQuery.ComputeJointLocalTransforms`` on a *reference
   stage* (the same root layer opened again with its own empty session layer, so it composes
   the input files only: previous frames' overrides never feed back), then the joints the IK
   touches and their ancestors composed level by level
   (:class:`~passkit_footik.pose.JointLevels`) under the Skeleton prim's world matrix followed
   by :func:`~passkit.stage.stage_up_axis_matrix`. **All IK work is in passkit world**
   (right-handed, +Y up, metres), where the stage's up axis is +Y.
2. One ray per leg from ``ankle + up * (l1 + l2 + ankleHeight)`` down -Y onto the terrain
   (:class:`~passkit.terrain.StageTerrain`, rebuilt only when it can have changed), all
   legs in one query; target = hit + ankle height along the hit normal. A leg whose ray
   misses keeps its animation.
3. With ``passkit:footik:pelvis``: the pelvis is lowered along -Y by the least amount that
   brings every hip within ``MAX_REACH * (l1 + l2)`` of its target (never raised).
4. :func:`passkit_footik.solver.solve_two_joint` on every leg at once; the hip and knee get the
   shortest-arc world rotation taking the old bone onto the new one (so bone lengths and each
   joint's twist are kept); the ankle keeps the artist's world orientation, or with
   ``passkit:footik:alignFoot`` that orientation turned by the shortest arc from up to the
   terrain normal. Hips, then knees, then ankles: each stage re-derives the world pose from
   the new locals.
5. New local transforms (one ``UsdSkel.DecomposeTransforms`` for the frame) are written to the
   bound SkelAnimations' ``translations`` / ``rotations`` in the *session layer* at the time
   code, inside one ``Sdf.ChangeBlock``. The first time an animation is touched, its authored
   samples are copied into the session layer, so the override holds the artist's animation at
   every other time.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from passkit.stage import stage_meters_per_unit, stage_up_axis_matrix
from passkit.terrain import StageTerrain
from passkit.vectors import dot, norm
from passkit.modifiers import StageModifier
from passkit.passes import Setting

from .pose import local_from_world, shortest_arc
from .rigs import ALIGN_FOOT, ANKLE_HEIGHT, ENABLE, LEGS, PELVIS, Crowd, find_rigs
from .solver import solve_two_joint

log = logging.getLogger("passkit")

__all__ = ["FootIK", "MAX_REACH", "LEGS", "ANKLE_HEIGHT", "PELVIS", "ALIGN_FOOT", "ENABLE"]

#: the pelvis is lowered until every leg reaches its target at this fraction of full extension
MAX_REACH = 0.999

UP = np.array([0.0, 1.0, 0.0])


@dataclass
class _State:
    ref: Usd.Stage
    crowd: Crowd
    terrain: StageTerrain
    to_world: dict = field(default_factory=dict)  # (upAxis, metersPerUnit) -> stage_up_axis_matrix, transposed
    last: dict = field(default_factory=dict)  # per-frame diagnostics (targets, pelvis drop), by rig root

    @property
    def rigs(self):
        return self.crowd.rigs


class FootIK(StageModifier):
    name = "footik"
    description = "Two-joint foot IK onto passkit:terrain meshes, as a session-layer SkelAnimation override."
    reads = ("terrain", "transforms")  # after the physics modifier: a moved terrain or walker is where it is now
    writes = ("skel.animation",)
    settings = (Setting("footik.enable", True, "run foot IK on SkelRoots with passkit:footik:legs", kind=bool),)

    def __init__(self):
        self._states: dict[tuple[str, str], _State] = {}

    # -- setup -------------------------------------------------------------------------

    def applies(self, stage, settings) -> bool:
        if hasattr(settings, "get") and not settings.get("footik.enable", True):
            return False
        return bool(self.state(stage).rigs)

    def state(self, stage: Usd.Stage) -> _State:
        key = (stage.GetRootLayer().identifier, stage.GetSessionLayer().identifier)
        st = self._states.get(key)
        if st is None:
            ref = Usd.Stage.Open(stage.GetRootLayer(), Usd.Stage.LoadAll)
            st = _State(ref=ref, crowd=Crowd(find_rigs(ref, stage_meters_per_unit(stage))), terrain=StageTerrain(stage))
            if len(self._states) >= 8:
                self._states.pop(next(iter(self._states)))
            self._states[key] = st
        return st

    # -- per frame ---------------------------------------------------------------------

    def modify(self, stage, time, settings) -> None:
        st = self.state(stage)
        terrain = st.terrain.at(stage, time)
        if terrain.triangle_count == 0:
            log.warning("%s: foot IK: no mesh with passkit:terrain = true; feet left as animated", stage.GetRootLayer().identifier)
            return
        crowd = st.crowd
        rigs = crowd.rigs
        R = crowd.roots
        if R == 0:
            return

        # 1. the artist's pose (three reads per rig), composed for the relevant joints of all rigs
        posed = np.ones(R, bool)
        blocks, trans, rots = [], [], []
        for r, rig in enumerate(rigs):
            local = rig.query.ComputeJointLocalTransforms(time)
            t, q = rig.translations.Get(time), rig.rotations.Get(time)
            if not local or len(local) != len(rig.parents):
                log.warning("%s: foot IK: cannot compute the skeleton's pose at %s", rig.skeleton, time)
                posed[r] = False
            elif t is None or q is None or len(t) != rig.anim_joints or len(q) != rig.anim_joints:
                log.warning("%s: foot IK: translations and rotations must be authored, one per joint, to be overridden", rig.anim)
                posed[r] = False
            if not posed[r]:
                local, t, q = np.broadcast_to(np.eye(4), (len(rig.parents), 4, 4)), np.zeros((rig.anim_joints, 3), np.float32), np.zeros((rig.anim_joints, 4), np.float32)
            blocks.append(np.asarray(local))
            trans.append(np.asarray(t))
            rots.append(np.asarray(q))
        local = np.concatenate(blocks)[crowd.gather] if R > 1 else blocks[0][crowd.gather]
        world = np.empty_like(local)
        xforms = UsdGeom.XformCache(time)
        skels = [xforms.GetLocalToWorldTransform(stage.GetPrimAtPath(rig.skeleton)) for rig in rigs]
        world[:R] = np.array(skels) @ self._to_world(st, stage)
        crowd.levels.concat(local, world)
        artist = world.copy()

        # 2. one ray per leg
        pos = world[:, 3, :3]
        hips, knees, ankles = pos[crowd.hip], pos[crowd.knee], pos[crowd.ankle]
        reach = norm(knees - hips) + norm(ankles - knees)
        above = reach + crowd.heights
        longest = np.maximum.reduceat(3 * above + 1e-6, crowd.leg_start)  # per rig, as one query per rig would cast
        hit, point, normal = terrain.raycast_down(ankles + above[:, None] * UP, max_distance=longest[crowd.leg_rig])
        any_hit = np.logical_or.reduceat(hit, crowd.leg_start)
        active = posed & any_hit
        if not any_hit.all():
            for r in (posed & ~any_hit).nonzero()[0]:
                log.warning("%s: foot IK: no terrain below the ankles at time %s; feet left as animated", rigs[r].root, time)
        hit_legs = hit & active[crowd.leg_rig]
        targets = point + crowd.heights[:, None] * normal

        # 3. pelvis drop, per rig: the largest over its legs that hit
        w = hips - targets
        wy = w[:, 1]
        r_max = MAX_REACH * reach
        with np.errstate(invalid="ignore"):
            disc = wy * wy - dot(w, w) + r_max * r_max
            need = np.where(disc >= 0, wy - np.sqrt(np.maximum(disc, 0.0)), np.maximum(wy, 0.0))
        need = np.where(hit_legs & crowd.has_pelvis[crowd.leg_rig], need, 0.0)
        drop = np.maximum(np.maximum.reduceat(need, crowd.leg_start), 0.0)
        dropped = (drop > 0).nonzero()[0]
        ps = crowd.pelvis_slot[dropped]
        changed = [ps]  # slots whose locals change this frame
        if len(dropped):
            moved = world[ps]
            moved[:, 3, :3] -= drop[dropped, None] * UP
            local[ps] = local_from_world(moved, world[crowd.parent[ps]])
            crowd.levels.concat(local, world, crowd.first_level["pelvis"])

        # 4. solve every leg that hit, then hips, knees and ankles
        legs = hit_legs.nonzero()[0]
        if len(legs):
            hs, ks, as_ = crowd.hip[legs], crowd.knee[legs], crowd.ankle[legs]
            hip_p, knee_p, ankle_p = world[hs, 3, :3], world[ks, 3, :3], world[as_, 3, :3]
            new_knees, new_ankles = solve_two_joint(hip_p, knee_p, ankle_p, targets[legs])
            self._aim(crowd, local, world, hs, shortest_arc(knee_p - hip_p, new_knees - hip_p))
            crowd.levels.concat(local, world, crowd.first_level["hip"])
            knee_p = world[ks, 3, :3]
            self._aim(crowd, local, world, ks, shortest_arc(world[as_, 3, :3] - knee_p, new_ankles - knee_p))
            crowd.levels.concat(local, world, crowd.first_level["knee"])
            ankle_world = world[as_]
            ankle_world[:, :3, :3] = artist[as_, :3, :3]
            align = crowd.align[legs]
            if align.any():
                ankle_world[align, :3, :3] = ankle_world[align, :3, :3] @ shortest_arc(UP, normal[legs[align]])
            local[as_] = local_from_world(ankle_world, world[crowd.parent[as_]])
            changed += [hs, ks, as_]
        written = active.nonzero()[0]
        for r in written:
            a, b = crowd.leg_start[r], crowd.leg_start[r] + len(rigs[r].legs)
            st.last[rigs[r].root] = {"targets": targets[a:b], "hit": hit[a:b], "pelvis_drop": float(drop[r]), "normals": normal[a:b]}

        # 5. write
        if len(written):
            self._write(stage, crowd, written, local, np.concatenate(changed), trans, rots, time)

    @staticmethod
    def _aim(crowd: Crowd, local: np.ndarray, world: np.ndarray, joints: np.ndarray, arcs: np.ndarray) -> None:
        """Turn ``joints`` by the world rotations ``arcs`` (row-vector, about each joint's origin) under their parents' current pose."""
        turned = world[joints]
        turned[:, :3, :3] = turned[:, :3, :3] @ arcs
        local[joints] = local_from_world(turned, world[crowd.parent[joints]])

    @staticmethod
    def _to_world(st: _State, stage) -> np.ndarray:
        """:func:`stage_up_axis_matrix` in row-vector form, kept per (upAxis, metersPerUnit)."""
        key = (stage.GetMetadata("upAxis"), UsdGeom.GetStageMetersPerUnit(stage))
        m = st.to_world.get(key)
        if m is None:
            m = st.to_world[key] = stage_up_axis_matrix(stage).T
        return m

    # -- writing -----------------------------------------------------------------------

    @staticmethod
    def _write(stage, crowd: Crowd, rigs: np.ndarray, local: np.ndarray, changed: np.ndarray, trans, rots, time) -> None:
        """The new locals of the ``changed`` slots into the animations of ``rigs`` (indices), one ChangeBlock."""
        t, q, _ = UsdSkel.DecomposeTransforms(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(local[changed])))
        t, q = np.asarray(t), np.asarray(q)
        translations = np.concatenate(trans)
        rotations = np.concatenate(rots)
        index = crowd.slot_anim[changed]
        old = rotations[index]
        q = np.where((dot(q.astype(np.float64), old.astype(np.float64)) < 0)[:, None], -q, q)  # the artist key's hemisphere: interpolation stays short
        rotations[index] = q
        pelvis = crowd.slot_is_pelvis[changed]
        translations[index[pelvis]] = t[pelvis]
        session = stage.GetSessionLayer()
        with Sdf.ChangeBlock():
            for r in rigs:
                rig = crowd.rigs[r]
                a, b = crowd.anim_offset[r], crowd.anim_offset[r + 1]
                values = (Vt.Vec3fArray.FromNumpy(translations[a:b]), Vt.QuatfArray.FromNumpy(rotations[a:b]))
                for path, src, value in zip(crowd.write_paths[r], (rig.translations, rig.rotations), values):
                    spec = session.GetAttributeAtPath(path)
                    if spec is None:
                        spec = Sdf.AttributeSpec(Sdf.CreatePrimInLayer(session, rig.anim), path.name, src.GetTypeName())
                        # first touch: the artist's samples at every other time
                        for sample in src.GetTimeSamples():
                            session.SetTimeSample(path, sample, src.Get(sample))
                        default = src.Get(Usd.TimeCode.Default())
                        if default is not None:
                            spec.default = default
                    if time.IsDefault():
                        spec.default = value
                    else:
                        session.SetTimeSample(path, time.GetValue(), value)
