"""UsdSkel -> :class:`~passkit.model.Skin`: joint palettes and influences for GPU skinning.

Read from the composed stage at the extraction's time code (session-layer
overrides of a SkelAnimation, e.g. foot IK, are seen like any authored value):

* ``UsdSkel.Cache`` populated per ``SkelRoot`` as the traversal reaches it;
  each skinning target (``UsdSkel.SkinningQuery``) is looked up by prim path.
* Palette: ``SkeletonQuery.ComputeSkinningTransforms(time)`` (skeleton order),
  remapped to the mesh's ``skel:joints`` when authored (joints the skeleton
  lacks get identity, as ``UsdSkel.AnimMapper`` does).
* Influences: ``primvars:skel:jointIndices`` / ``jointWeights`` with
  ``vertex`` or ``constant`` (rigid) interpolation, any ``elementSize``; more
  than :data:`MAX_INFLUENCES` per point keep the largest weights,
  renormalised (``UsdSkelSortInfluences`` + ``UsdSkelResizeInfluences``).
  Weights are otherwise used as authored (as ``UsdSkel`` does).
* Non-point-based gprims (Cube, Sphere) are skinned when rigidly bound
  (constant influences), as ``UsdSkel`` requires.
* Refused with one warning each, the mesh then drawn as authored (rest pose,
  its own transform): invalid influences (interpolation, element size, array
  size). Warned, then skinned by LBS without them: blend shapes and
  ``skel:skinningMethod = "dualQuaternion"``. Out-of-range joint indices get
  weight 0 (warned).

See ``docs/skinning.md``.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from passkit.model import MAX_INFLUENCES, Skin

_PREDICATE = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)


def _matrices(arr) -> np.ndarray:
    """A VtMatrix4dArray as (N, 4, 4) column-vector float64 (the transpose of each Gf matrix)."""
    m = np.array(arr, np.float64).reshape(-1, 4, 4)
    return np.ascontiguousarray(m.transpose(0, 2, 1))


def resize_influences(indices: np.ndarray, weights: np.ndarray, k: int = MAX_INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """(N, K) influences -> (N, k): the k largest weights per row, renormalised when cut; padded with weight 0.

    Rows keep their order of decreasing weight when cut (ties: authored order), like
    ``UsdSkelSortInfluences`` followed by ``UsdSkelResizeInfluences``.
    """
    n, src = indices.shape
    if src <= k:
        pad = k - src
        return (np.pad(indices, ((0, 0), (0, pad))).astype(np.int32), np.pad(weights, ((0, 0), (0, pad))).astype(np.float32))
    order = np.argsort(-weights, axis=1, kind="stable")[:, :k]
    idx = np.take_along_axis(indices, order, 1)
    w = np.take_along_axis(weights, order, 1).astype(np.float64)
    total = w.sum(axis=1, keepdims=True)
    w = np.where(total > 0, w / np.where(total > 0, total, 1), 0)
    return idx.astype(np.int32), w.astype(np.float32)


class SkinningReader:
    """Skins for the meshes of an extraction, at its time code (:meth:`set_time` moves it on)."""

    def __init__(self, time, world, warn):
        self.world = world  # prim -> passkit world matrix (the extractor's)
        self.warn = warn
        self.cache = UsdSkel.Cache()
        self.targets: dict[str, tuple[UsdSkel.SkeletonQuery, UsdSkel.SkinningQuery]] = {}
        self._palettes: dict[str, tuple[np.ndarray, dict[str, int]]] = {}
        self._orders: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}  # (skeleton, mesh joints) -> skeleton index or -1
        self.set_time(time)

    def set_time(self, time) -> None:
        self.time = time
        self._palettes.clear()

    def repose(self, path: str, skin: Skin) -> tuple[np.ndarray, np.ndarray] | None:
        """(palette at the current time in ``skin``'s joint order, skeleton world matrix) of the skinned prim
        at ``path``; None when the skeleton has no transforms now. Influences are not read again."""
        skel_query, _ = self.targets[path]
        pal = self.palette(skel_query)
        if pal is None:
            return None
        xforms, names = pal
        key = (skin.skeleton, skin.joints)
        order = self._orders.get(key)
        if order is None:
            order = self._orders[key] = np.array([names.get(j, -1) for j in skin.joints], np.int64)
        palette = np.where((order >= 0)[:, None, None], xforms[np.maximum(order, 0)], np.eye(4))
        return palette, self.world(skel_query.GetPrim())

    def add_root(self, prim: Usd.Prim) -> None:
        """Populate the cache for a SkelRoot and record its skinning targets."""
        root = UsdSkel.Root(prim)
        if not self.cache.Populate(root, _PREDICATE):
            self.warn(("skelroot", str(prim.GetPath())), "%s: UsdSkel could not read this SkelRoot; its meshes are drawn unskinned", prim.GetPath())
            return
        for binding in self.cache.ComputeSkelBindings(root, _PREDICATE):
            skel_query = self.cache.GetSkelQuery(binding.GetSkeleton())
            if not skel_query:
                continue
            for target in binding.GetSkinningTargets():
                self.targets.setdefault(str(target.GetPrim().GetPath()), (skel_query, target))

    def palette(self, skel_query: UsdSkel.SkeletonQuery) -> tuple[np.ndarray, dict[str, int]] | None:
        key = str(skel_query.GetPrim().GetPath())
        found = self._palettes.get(key)
        if found is None:
            xforms = skel_query.ComputeSkinningTransforms(self.time)
            if xforms is None:
                return None
            names = {str(j): i for i, j in enumerate(skel_query.GetJointOrder())}
            found = self._palettes[key] = (_matrices(xforms), names)
        return found

    def skin(self, prim: Usd.Prim, point_indices: np.ndarray) -> tuple[Skin, np.ndarray] | None:
        """``(Skin, skeleton world matrix)`` for a skinned prim, or None (not skinned, or refused with a warning)."""
        path = str(prim.GetPath())
        found = self.targets.get(path)
        if found is None:
            return None
        skel_query, query = found
        if query.HasBlendShapes():
            self.warn(("blendshapes", path), "%s: blend shapes are not supported; drawn without them (joint skinning only)", path)
        if not query.HasJointInfluences():
            return None
        skel_prim = skel_query.GetPrim()
        method = query.GetSkinningMethod()
        if method and method != UsdSkel.Tokens.classicLinear:
            self.warn(("method", path), "%s: skel:skinningMethod '%s' is not supported; skinning with classicLinear (LBS)", path, method)
        pal = self.palette(skel_query)
        if pal is None:
            self.warn(("palette", path), "%s: skeleton %s has no skinning transforms at this time; drawn unskinned", path, skel_prim.GetPath())
            return None
        skel_xforms, skel_names = pal
        order = query.GetJointOrder()
        if order is not None and len(order):
            joints = tuple(str(j) for j in order)
            palette = np.tile(np.eye(4), (len(joints), 1, 1))
            for i, name in enumerate(joints):
                j = skel_names.get(name)
                if j is not None:
                    palette[i] = skel_xforms[j]
        else:
            joints = tuple(skel_names)
            palette = skel_xforms
        if len(palette) == 0:
            self.warn(("palette", path), "%s: skeleton %s has no joints; drawn unskinned", path, skel_prim.GetPath())
            return None
        influences = self._influences(prim, query, path, point_indices, len(palette))
        if influences is None:
            return None
        idx, w, interp, k = influences
        geom_bind = np.array(query.GetGeomBindTransform(self.time), np.float64).T
        skin = Skin(
            skeleton=str(skel_prim.GetPath()),
            joint_indices=idx,
            weights=w,
            geom_bind=geom_bind,
            palette=palette,
            joints=joints,
            interpolation=interp,
            authored_influences=k,
        )
        return skin, self.world(skel_prim)

    def _influences(self, prim, query, path, point_indices, n_joints):
        def refuse(why, *args):
            self.warn(("influences", path), "%s: invalid joint influences (" + why + "); drawn unskinned", path, *args)
            return None

        interp = str(query.GetInterpolation())
        k = int(query.GetNumInfluencesPerComponent())
        if interp not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.constant):
            return refuse("interpolation '%s'; vertex or constant expected", interp)
        if k < 1:
            return refuse("elementSize %d", k)
        idx_pv, w_pv = query.GetJointIndicesPrimvar(), query.GetJointWeightsPrimvar()
        if not idx_pv or not w_pv:
            return refuse("jointIndices and jointWeights are both needed")
        if str(idx_pv.GetInterpolation()) != str(w_pv.GetInterpolation()) or idx_pv.GetElementSize() != w_pv.GetElementSize():
            return refuse("jointIndices and jointWeights differ in interpolation or elementSize")
        raw_i, raw_w = idx_pv.Get(self.time), w_pv.Get(self.time)
        if raw_i is None or raw_w is None:
            return refuse("no values")
        raw_i = np.asarray(raw_i, np.int64).reshape(-1)
        raw_w = np.asarray(raw_w, np.float64).reshape(-1)
        if len(raw_i) != len(raw_w) or len(raw_i) == 0 or len(raw_i) % k:
            return refuse("%d indices, %d weights for elementSize %d", len(raw_i), len(raw_w), k)
        raw_i, raw_w = raw_i.reshape(-1, k), raw_w.reshape(-1, k)
        if interp == UsdGeom.Tokens.constant:
            if len(raw_i) != 1:
                return refuse("constant influences need elementSize values, got %d", len(raw_i) * k)
            per_vertex = np.zeros(len(point_indices), np.int64)
        else:
            pb = UsdGeom.PointBased(prim)
            if not pb:
                return refuse("vertex influences on a prim without points; only rigid (constant) binding skins %s", prim.GetTypeName())
            points = pb.GetPointsAttr().Get(self.time)
            n_points = 0 if points is None else len(points)
            if len(raw_i) != n_points:
                return refuse("%d influence tuples for %d points", len(raw_i), n_points)
            per_vertex = np.asarray(point_indices, np.int64)
        bad = (raw_i < 0) | (raw_i >= n_joints)
        if bad.any():
            self.warn(("joint-range", path), "%s: %d joint indices outside the %d joints; their weights are taken as 0", path, int(bad.sum()), n_joints)
            raw_w = np.where(bad, 0.0, raw_w)
            raw_i = np.where(bad, 0, raw_i)
        if k > MAX_INFLUENCES:
            self.warn(("resize", path), "%s: %d influences per point; keeping the %d largest (renormalised)", path, k, MAX_INFLUENCES)
        idx, w = resize_influences(raw_i, raw_w, MAX_INFLUENCES)
        return np.ascontiguousarray(idx[per_vertex]), np.ascontiguousarray(w[per_vertex]), str(interp), k
