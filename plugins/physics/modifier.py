"""The ``physics`` stage modifier: UsdPhysics rigid bodies simulated with Bullet, their motion in the session layer.

Per stage (one :class:`_State` per stage and session layer), the first time a
frame is asked for:

1. :func:`~passkit_physics.description.read_world` reads the UsdPhysics
   content at the stage's start time code, in SI units (no pybullet yet: a
   stage without ``PhysicsRigidBodyAPI`` never imports it);
2. a :class:`~passkit_physics.bullet.BulletWorld` is built from it.

Time code ``T`` is ``n = round((T - start) * substeps_per_second /
timeCodesPerSecond)`` fixed substeps from the start. The world only steps
forward; the frames of every substep count asked for are cached, so
``--frames A:B`` costs only the new substeps, a lone ``--frame T`` steps
from the start to ``n`` exactly as a sequence reaching ``T`` does, and a
time before the world's current step that is not cached rebuilds the world
and steps again from the start (deterministic: the same poses).

**What is written for T.** Semi-implicit Euler (Bullet's integrator) updates
velocity then position, so the position after substep ``k`` is that of the
motion half a substep later (free fall: ``x_k = x_0 - g dt^2 k (k + 1) / 2``,
exact at ``t = (k + 1/2) dt``). The pose rendered at ``T`` is the midpoint
of substeps ``n - 1`` and ``n`` (positions averaged, rotations slerped),
which puts free fall exactly on ``h - g t^2 / 2`` (0.02 m off after 1 s at
240 substeps per second without it) and changes nothing for a body at rest.

Each dynamic body gets, in the session layer, one ``xformOp:transform:physics``
op (time samples at the rendered time codes) as its whole ``xformOpOrder``
(``!resetXformStack!`` kept): its local matrix is the simulated frame times
the prim's own scale and shear, relative to its parent's world transform at
``T``. Bodies nested under other dynamic bodies are written after them.
``physics.enable = false`` removes those opinions again.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from passkit.modifiers import StageModifier
from passkit.passes import Setting
from passkit.stage import transform_might_vary

from .description import PhysicsWorld, Warnings, has_rigid_bodies, read_world
from .poses import matrix_from_pose, pose_from_matrix, qslerp

#: the op each simulated body's motion is written to
OP = "xformOp:transform:physics"
#: substep counts whose body frames are kept (a 48-frame sequence keeps 96)
MAX_CACHED = 4096


@dataclass
class _State:
    has_bodies: bool
    warn: Warnings = field(default_factory=Warnings)
    world: PhysicsWorld | None = None
    sim: object | None = None  # BulletWorld, built on first use
    params: tuple = ()
    cache: OrderedDict = field(default_factory=OrderedDict)  # substep count -> (positions, rotations)
    authored: dict = field(default_factory=dict)  # body path -> its session-layer xformOpOrder before ours (None: none)
    dynamic: list = field(default_factory=list)  # the world's dynamic bodies (the order of every per-body array here)
    levels: list = field(default_factory=list)  # indices into ``dynamic``, outermost bodies first
    scales: np.ndarray | None = None  # (B, 4, 4): the dynamic bodies' scale and shear, put back on their frames
    kinematic_still: dict = field(default_factory=dict)  # kinematic body path -> its constant frame (unanimated ones)
    still_parents: dict = field(default_factory=dict)  # dynamic body path -> its parent's constant world matrix
    initial: tuple | None = None  # the dynamic bodies' frames at substep 0 (positions, rotations)
    rendered: set = field(default_factory=set)  # the time codes written so far

    def initial_pose(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        return self.initial[0][i], self.initial[1][i]

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None


class Physics(StageModifier):
    name = "physics"
    description = "UsdPhysics rigid bodies simulated with Bullet (pybullet); their motion written as session-layer xform overrides."
    reads = ()
    writes = ("transforms",)
    settings = (
        Setting("physics.enable", True, "Simulate UsdPhysics rigid bodies (false: every body where it is authored).", kind=bool),
        Setting("physics.substeps_per_second", 240, "Fixed simulation substeps per second of stage time (timeCodesPerSecond); 8 per frame at 30 fps for 240.", kind=int, minimum=1, maximum=100000),
        Setting("physics.solver_iterations", 50, "Bullet's constraint-solver iterations per substep (pybullet's default; fewer: softer joints and stacks, a little faster).", kind=int, minimum=1, maximum=1000),
    )

    def __init__(self):
        self._states: dict[tuple[str, str], _State] = {}

    def state(self, stage: Usd.Stage) -> _State:
        key = (stage.GetRootLayer().identifier, stage.GetSessionLayer().identifier)
        st = self._states.get(key)
        if st is None:
            st = _State(has_bodies=has_rigid_bodies(stage))
            if len(self._states) >= 8:
                self._states.pop(next(iter(self._states))).close()
            self._states[key] = st
        return st

    def applies(self, stage, settings) -> bool:
        st = self.state(stage)
        return st.has_bodies and (bool(settings.get("physics.enable", True)) or bool(st.authored))

    # -- per frame -------------------------------------------------------------------------
    def modify(self, stage, time, settings) -> None:
        st = self.state(stage)
        if not settings.get("physics.enable", True):
            _clear(stage, st)
            return
        if st.world is None:
            _clear_earlier_runs(stage)
            st.world = read_world(stage, st.warn)
            st.dynamic = [b for b in st.world.bodies if not b.kinematic]
            st.levels = _levels(st.dynamic)
            st.scales = np.array([b.scale for b in st.dynamic]).reshape(-1, 4, 4)
        world, dynamic = st.world, st.dynamic
        if not dynamic:
            return
        params = (int(settings.get("physics.substeps_per_second", 240)), int(settings.get("physics.solver_iterations", 50)))
        if params != st.params or st.sim is None:
            from .bullet import BulletWorld  # pybullet is imported here, for stages that have rigid bodies

            st.close()
            st.sim = BulletWorld(world, *params)
            st.params = params
            st.cache.clear()
            st.initial = st.sim.frames()
        n = world.steps_at(time, params[0])
        positions, rotations, moved = self._pose(stage, st, n)
        _write(stage, st, dynamic, positions, rotations, moved, time)

    def _pose(self, stage: Usd.Stage, st: _State, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The dynamic bodies' frames for substep count ``n``: the midpoint of substeps ``n - 1`` and ``n``
        (module doc), and which bodies are not where they started (bool per body)."""
        wanted = sorted({max(n - 1, 0), n})
        missing = [k for k in wanted if k not in st.cache]
        if missing:
            sim = st.sim
            if sim.step > missing[0]:
                sim.reset()
            for k in missing:
                sim.advance(k, lambda step: self._kinematic_frames(stage, st, step))
                st.cache[k] = sim.frames()
                while len(st.cache) > MAX_CACHED:
                    st.cache.popitem(last=False)
        (p0, q0), (p1, q1) = st.cache[wanted[0]], st.cache[wanted[-1]]
        start_p, start_q = st.initial
        moved = np.any((p0 != start_p) | (p1 != start_p), axis=1) | np.any((q0 != start_q) | (q1 != start_q), axis=1)
        if n == 0:
            return p1, q1, moved
        return 0.5 * (p0 + p1), qslerp(q0, q1, 0.5), moved

    def _kinematic_frames(self, stage: Usd.Stage, st: _State, step: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """The kinematic bodies' authored frames at the end of ``step`` (unanimated ones read once)."""
        world = st.world
        xforms = None
        out = []
        for body in st.sim.kinematic:
            still = st.kinematic_still.get(body.path)
            if still is not None:
                out.append(still)
                continue
            if xforms is None:
                xforms = UsdGeom.XformCache(Usd.TimeCode(world.substep_time_code(step, st.params[0])))
            prim = stage.GetPrimAtPath(body.path)
            frame = pose_from_matrix(np.array(xforms.GetLocalToWorldTransform(prim).RemoveScaleShear()), world.meters_per_unit)
            if not transform_might_vary(prim):
                st.kinematic_still[body.path] = frame
            out.append(frame)
        return out


def _levels(dynamic: list) -> list[list[int]]:
    """Indices into ``dynamic`` (bodies) grouped so every body comes after the dynamic bodies above it."""
    paths = [Sdf.Path(b.path) for b in dynamic]
    depth = [sum(1 for other in paths if other != path and path.HasPrefix(other)) for path in paths]
    return [[i for i, d in enumerate(depth) if d == level] for level in range(max(depth) + 1)] if depth else []


def _write(stage: Usd.Stage, st: _State, dynamic: list, positions: np.ndarray, rotations: np.ndarray, moved: np.ndarray, time: Usd.TimeCode) -> None:
    """The local matrix at ``time`` of each dynamic body that has moved (module doc) into the session layer.

    A body that has not moved since the start needs no opinion (it is where it is authored);
    the first time one has, its start pose is written at every time code rendered before.
    """
    layer, to_layer = stage.GetSessionLayer(), _to_layer(stage)
    worlds = st.scales @ matrix_from_pose(positions, rotations, st.world.meters_per_unit)
    finite = np.isfinite(worlds).all(axis=(1, 2))
    for i in (~finite).nonzero()[0]:  # Bullet blew up (absurd masses or sizes): keep what was shown, never a NaN matrix
        st.warn(dynamic[i].path, "diverged", "the simulation of this body diverged (its pose is not finite); it stays where it was last shown")
    for depth, level in enumerate(st.levels):
        level = [i for i in level if finite[i] and (moved[i] or dynamic[i].path in st.authored)]
        if not level:
            continue
        fresh = [i for i in level if dynamic[i].path not in st.authored]
        for i in fresh:
            _own_op(stage, st, dynamic[i])
        xforms = UsdGeom.XformCache(time)
        prims = [stage.GetPrimAtPath(dynamic[i].path) for i in level]
        parents = np.array([_parent(st, xforms, dynamic[i], prim, outermost=depth == 0) for i, prim in zip(level, prims)])
        local = worlds[level] @ np.linalg.inv(parents)
        with Sdf.ChangeBlock():
            for prim, matrix in zip(prims, local):
                _sample(layer, to_layer, prim.GetPath().AppendProperty(OP), time, Gf.Matrix4d(*matrix.reshape(-1).tolist()))
        for i in fresh:
            _backfill(stage, st, dynamic[i], st.scales[i] @ matrix_from_pose(*st.initial_pose(i), st.world.meters_per_unit))
    st.rendered.add(time)


def _parent(st: _State, xforms: UsdGeom.XformCache, body, prim: Usd.Prim, outermost: bool) -> np.ndarray:
    """The parent's world matrix at the frame's time (read once for an unanimated parent with no dynamic body above)."""
    if body.parent_reset:
        return np.eye(4)
    still = st.still_parents.get(body.path)
    if still is not None:
        return still
    matrix = np.array(xforms.GetParentToWorldTransform(prim))
    if outermost and not transform_might_vary(prim.GetParent()):
        st.still_parents[body.path] = matrix
    return matrix


def _sample(layer: Sdf.Layer, to_layer: Sdf.LayerOffset, path: Sdf.Path, time: Usd.TimeCode, value: Gf.Matrix4d) -> None:
    """``value`` at stage time ``time`` in the session layer; ``to_layer`` maps stage time codes to the
    layer's (the stage's timeCodesPerSecond over the layer's default 24: see :func:`_to_layer`)."""
    if time.IsDefault():
        layer.GetAttributeAtPath(path).default = value
    else:
        layer.SetTimeSample(path, to_layer * time.GetValue(), value)


def _to_layer(stage: Usd.Stage) -> Sdf.LayerOffset:
    return stage.GetEditTargetForLocalLayer(stage.GetSessionLayer()).GetMapFunction().timeOffset.GetInverse()


def _backfill(stage: Usd.Stage, st: _State, body, world: np.ndarray) -> None:
    """A body moving for the first time: its start pose at the time codes rendered before (they showed it there)."""
    if not st.rendered:
        return
    layer, to_layer = stage.GetSessionLayer(), _to_layer(stage)
    prim = stage.GetPrimAtPath(body.path)
    path = prim.GetPath().AppendProperty(OP)
    with Sdf.ChangeBlock():
        for time in st.rendered:
            parent = np.eye(4) if body.parent_reset else np.array(UsdGeom.XformCache(time).GetParentToWorldTransform(prim))
            _sample(layer, to_layer, path, time, Gf.Matrix4d(*(world @ np.linalg.inv(parent)).reshape(-1).tolist()))


def _own_op(stage: Usd.Stage, st: _State, body) -> None:
    """The first time: the body's op and ``xformOpOrder`` in the session layer (the edit target)."""
    if body.path in st.authored:
        return
    layer = stage.GetSessionLayer()
    prim = stage.GetPrimAtPath(body.path)
    order = layer.GetAttributeAtPath(prim.GetPath().AppendProperty(UsdGeom.Tokens.xformOpOrder))
    st.authored[body.path] = order.default if order is not None and order.HasDefaultValue() else None
    attr = prim.CreateAttribute(OP, Sdf.ValueTypeNames.Matrix4d, custom=False)
    UsdGeom.Xformable(prim).SetXformOpOrder([UsdGeom.XformOp(attr)], body.parent_reset)


def _clear_earlier_runs(stage: Usd.Stage) -> None:
    """Remove the opinions another ``Physics`` instance left in this session layer (an evicted state, a
    second registry on the same stage): the bodies must be read where they are authored, not where
    that run left them. An ``xformOpOrder`` naming only our op is ours and goes with it."""
    layer = stage.GetSessionLayer()
    specs = []
    layer.Traverse(Sdf.Path.absoluteRootPath, lambda path: specs.append(path) if path.IsPropertyPath() and path.name == OP else None)
    if not specs:
        return
    with Sdf.ChangeBlock():
        for path in specs:
            prim = layer.GetPrimAtPath(path.GetPrimPath())
            prim.RemoveProperty(prim.properties[OP])
            order = prim.properties.get(UsdGeom.Tokens.xformOpOrder)
            if order is not None and list(order.default or []) in ([OP], ["!resetXformStack!", OP]):
                prim.RemoveProperty(order)


def _clear(stage: Usd.Stage, st: _State) -> None:
    """Remove every opinion the modifier wrote: the bodies' authored transforms show again."""
    if not st.authored:
        return
    layer = stage.GetSessionLayer()
    with Sdf.ChangeBlock():
        for path, before in st.authored.items():
            spec = layer.GetPrimAtPath(path)
            if spec is None:
                continue
            op = spec.properties.get(OP)
            if op is not None:
                spec.RemoveProperty(op)
            order = spec.properties.get(UsdGeom.Tokens.xformOpOrder)
            if order is not None:
                if before is None:
                    spec.RemoveProperty(order)
                else:
                    order.default = before
    st.authored.clear()
    st.rendered.clear()
