"""``.mtlx`` composition arcs on usd-core, whose wheel has no ``usdMtlx`` file-format plugin.

usd-core cannot open a ``.mtlx`` layer, so a sublayer, reference or payload
naming one fails to compose ("Cannot determine file format"). passkit instead:

1. walks the layers the stage will use, from the root layer down every
   sublayer, reference and payload (those inside variants included:
   ``Sdf.Layer.GetCompositionAssetDependencies`` lists every arc of a layer),
   *before* the stage is opened, so no arc ever fails;
2. converts each ``.mtlx`` found with MaterialX (:mod:`passkit.core.scene.mtlx.convert`)
   into an anonymous layer, once per file (and modification time) per process;
3. repoints each arc at that layer in memory with
   ``Sdf.Layer.UpdateCompositionAssetDependency``; the edited layers are never
   saved (the files on disk stay as they are), and the converted layers are kept
   alive for the process, so a variant switch or a later payload load that
   recomposes finds them again.

After the stage is open, :func:`repoint_stage` runs the same pass over
``stage.GetUsedLayers()`` until nothing changes (an arc only the stage's
resolver context finds, a payload loaded later).

MaterialX is imported only when a ``.mtlx`` is found: a stage without one pays
the walk over its layers' arcs and nothing more.

A ``.mtlx`` that cannot be read gives one ``passkit`` warning naming the file and
line; its arcs are repointed at a layer holding only the empty ``/MaterialX``
and ``/MaterialX/Materials`` prims (the materials it would have defined are
missing and the geometry falls back to its display colour).
"""

from __future__ import annotations

import logging
import os

from pxr import Ar, Sdf, Tf, Usd

log = logging.getLogger("passkit")

#: (absolute .mtlx path, mtime) -> converted anonymous layer, kept alive for the process
_CONVERTED: dict[tuple[str, float], Sdf.Layer] = {}


def mtlx_artifact(validator: str, message: str) -> bool:
    """Whether a ``passkit check`` validator finding is an artifact of usd-core having no ``usdMtlx`` (left out).

    ``MissingReferenceValidator`` cannot resolve the anonymous layer a ``.mtlx`` arc
    now names, and ``ShaderSdrCompliance`` finds no MaterialX nodedef (``ND_*``) in
    usd-core's shader registry, which has no MaterialX discovery plugin; OpenUSD
    built with usdMtlx reports neither.
    """
    if validator == "usdUtilsValidators:MissingReferenceValidator":
        return "'anon:" in message and ".mtlx" in message
    if validator == "usdShadeValidators:ShaderSdrCompliance":
        return "shaderId 'ND_" in message and "not found in sdrRegistry" in message
    return False


def _is_mtlx(asset: str) -> bool:
    return asset.lower().split("[", 1)[0].endswith(".mtlx") or asset.lower().endswith(".mtlx]")


def _resolve(layer: Sdf.Layer, asset: str) -> str:
    """``asset`` (as authored in ``layer``) resolved to a file path, or ``""`` (an empty or unresolvable path)."""
    if not asset:
        return ""
    try:
        anchored = Sdf.ComputeAssetPathRelativeToLayer(layer, asset) if not layer.anonymous else asset
        resolved = Ar.GetResolver().Resolve(anchored)
    except Tf.ErrorException:
        return ""
    return str(resolved) if resolved else ""


def converted_layer(path: str) -> Sdf.Layer:
    """The converted layer of the ``.mtlx`` at ``path`` (converted on first use; an empty layer, one warning, when it cannot be read)."""
    try:
        stamp = os.path.getmtime(path)
    except OSError:
        stamp = -1.0
    key = (os.path.abspath(path), stamp)
    layer = _CONVERTED.get(key)
    if layer is None:
        try:
            from passkit.core.scene.mtlx.convert import MtlxError, to_layer
        except ImportError as err:  # an environment installed before materialx became a dependency
            log.warning("%s: cannot read MaterialX documents (%s; pip install 'materialx>=1.39'); its materials are skipped", path, err)
            return _empty_layer(path, key)
        try:
            layer = to_layer(path)
        except MtlxError as err:
            log.warning("%s; its materials are skipped", err)
            layer = None
        except Exception as err:  # noqa: BLE001 - a document the conversion cannot lay out: its materials are skipped, never a crash
            log.warning("%s: cannot convert the MaterialX document (%s: %s); its materials are skipped", path, type(err).__name__, err)
            layer = None
        if layer is None:
            return _empty_layer(path, key)
        _CONVERTED[key] = layer
    return layer


def _empty_layer(path: str, key) -> Sdf.Layer:
    """The layer an unreadable ``.mtlx``'s arcs are repointed at: usdMtlx's roots, empty, so the arcs still resolve."""
    layer = Sdf.Layer.CreateAnonymous(os.path.basename(path) + ".unreadable.usda")
    for prim in ("/MaterialX", "/MaterialX/Materials"):
        Sdf.CreatePrimInLayer(layer, prim).specifier = Sdf.SpecifierDef
    layer.defaultPrim = "MaterialX"
    _CONVERTED[key] = layer
    return layer


def repoint_layer(layer: Sdf.Layer) -> bool:
    """Repoint every ``.mtlx`` arc of ``layer`` at its converted layer; whether anything changed."""
    changed = False
    for asset in layer.GetCompositionAssetDependencies():
        if not _is_mtlx(asset):
            continue
        resolved = _resolve(layer, asset)
        if not resolved:
            continue  # a .mtlx that does not exist: USD reports the unresolved arc as for any other file
        target = converted_layer(resolved)
        if layer.UpdateCompositionAssetDependency(asset, target.identifier):
            changed = True
    return changed


def prepare(path: str) -> list[Sdf.Layer]:
    """Repoint the ``.mtlx`` arcs of every layer reachable from the root layer ``path``, before the stage opens.

    Returns the layers opened on the way (hold them until the stage is open, so
    the stage finds them, edited, in the layer registry).
    """
    root = Sdf.Layer.FindOrOpen(path)
    if root is None:
        return []
    seen: dict[str, Sdf.Layer] = {root.identifier: root}
    todo = [root]
    while todo:
        layer = todo.pop()
        repoint_layer(layer)
        for asset in layer.GetCompositionAssetDependencies():
            if _is_mtlx(asset) or asset.startswith("anon:"):
                continue
            resolved = _resolve(layer, asset)
            if not resolved or resolved in seen:
                continue
            try:
                sub = Sdf.Layer.FindOrOpen(resolved)
            except Exception:  # noqa: BLE001 - an unreadable layer: the stage reports it when it composes
                sub = None
            if sub is not None:
                seen[resolved] = sub
                todo.append(sub)
    return list(seen.values())


def repoint_stage(stage: Usd.Stage) -> int:
    """Repoint the ``.mtlx`` arcs of the stage's used layers until none is left; the number of passes that changed something."""
    passes = 0
    for _ in range(32):  # each pass can bring in layers (a converted .mtlx's payload never does; a USD payload can)
        changed = False
        for layer in stage.GetUsedLayers():
            if not layer.anonymous and repoint_layer(layer):
                changed = True
        if not changed:
            break
        passes += 1
    return passes
