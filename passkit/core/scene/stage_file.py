"""Opening USD stages, OpenUSD's diagnostics and the stage's render settings.

* :func:`open_stage` opens ``.usda`` / ``.usdc`` / ``.usdz`` (anything USD reads)
  and turns every failure into a one-line :class:`~passkit.errors.PasskitError`
  naming the file. It never edits the input layers: passkit only ever edits the
  stage's session layer.
* Composition problems USD itself tolerates (an unresolvable sublayer,
  reference or payload) are *not* errors: USD skips the arc and so do we, with
  one ``passkit`` warning per problem (the same thing usdview / usdrecord do).
* :func:`usd_diagnostics`: OpenUSD's own diagnostics (Tf warnings, errors,
  statuses) while a block runs become ``passkit`` log lines, one per problem;
  nothing reaches stderr raw.
* ``.mtlx`` sublayers, references and payloads compose through MaterialX
  conversions (:mod:`passkit.core.scene.mtlx.compose`, ``docs/materialx.md``).
* :func:`read_render_settings` reads the ``UsdRender.Settings`` prim and its
  ``passkit:`` attributes (see ``docs/attributes.md``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdRender, UsdUtils

from passkit.errors import PasskitError
from passkit.core.scene.mtlx import compose as mtlx
from passkit.schema import values

log = logging.getLogger("passkit")

#: The render settings' own properties (``PasskitRenderSettingsAPI``); every other ``passkit:`` attribute there is a setting.
RENDER_SETTINGS_API = ("passkit:profile", "passkit:pipeline")

_READABLE = (".usd", ".usda", ".usdc", ".usdz")


def tf_message(text: str) -> str:
    """The most useful single line of a Tf error dump."""
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    for ln in lines:
        # Tf messages look like "Error in 'X' at line N in file F : 'message'"
        if " : '" in ln:
            return ln.split(" : '", 1)[1].rstrip("'")
    return lines[0] if lines else "unknown error"


def _error_text(err: Exception) -> str:
    """A Tf error's text; a damaged file can put bytes in it that are not UTF-8, which Tf cannot decode."""
    try:
        return str(err)
    except UnicodeError:
        return "the file holds bytes that are not UTF-8 text (a damaged .usda?)"


def tf_error_line(err: Exception) -> str:
    """The one useful line of a ``Tf.ErrorException``, even when its text is not decodable."""
    return tf_message(_error_text(err))


def open_stage(path: str | os.PathLike, seen: set[str] | None = None) -> Usd.Stage:
    """Open a USD stage read-only-in-spirit (no layer is ever saved).

    Raises :class:`PasskitError` naming the file if it is missing, not a file,
    not a USD format, or malformed. Each composition error is one warning; OpenUSD's
    own diagnostics while opening become ``passkit`` lines too (:func:`usd_diagnostics`,
    ``seen`` its memory of lines already given), never raw Tf output.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise PasskitError(f"{path}: no such file")
    if not os.path.isfile(path):
        raise PasskitError(f"{path}: not a file")
    if not os.access(path, os.R_OK):
        raise PasskitError(f"{path}: file is not readable")
    if not path.lower().endswith(_READABLE):
        raise PasskitError(f"{path}: not a USD file (expected .usd, .usda, .usdc or .usdz)")

    seen = set() if seen is None else seen
    with usd_diagnostics(path, seen):
        try:
            held = mtlx.prepare(path)  # .mtlx arcs repointed at converted layers (docs/materialx.md)
        except Tf.ErrorException:
            held = []  # the root layer does not open: Stage.Open says why
        try:
            stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
        except Tf.ErrorException as err:
            raise PasskitError(f"{path}: cannot open USD stage: {tf_error_line(err)}") from None
        if stage is None:
            raise PasskitError(f"{path}: cannot open USD stage")
        mtlx.repoint_stage(stage)
        del held
        for err in stage.GetCompositionErrors():  # OpenUSD's _ReportErrors warnings say the same: given once
            _report(logging.WARNING, f"{path}: {_one_line(str(err))}", seen)
    return stage


# ---------------------------------------------------------------------------
# OpenUSD's diagnostics as passkit lines
# ---------------------------------------------------------------------------

_diagnostics_lock = threading.Lock()
_diagnostics: list = [None, 0]  # the CoalescingDiagnosticDelegate while any usd_diagnostics block runs, and how many do

#: "(instantiating stage on stage @a.usda@ <0x55..>)": the stage's address, different per stage opened
_STAGE_SUFFIX = re.compile(r"\s*\((?:instantiating|recomposing) stage on stage @[^@]*@ <0x[0-9a-fA-F]+>\)\s*$")
#: "In </World/R>: ": the prim a composition error is at, which its message names again ("introduced by @a@</World/R>")
_PRIM_PREFIX = re.compile(r"^In <[^>]*>: ")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _report(level: int, message: str, seen: set[str]) -> None:
    if message in seen:
        return
    seen.add(message)
    log.log(level, "%s", message)


@contextlib.contextmanager
def usd_diagnostics(where: str, seen: set[str] | None = None):
    """OpenUSD's diagnostics posted while the block runs become ``passkit`` log lines, none printed raw.

    A ``UsdUtils.CoalescingDiagnosticDelegate`` (Tf's delegates take every diagnostic, from any thread, and Tf
    prints nothing itself while one exists) collects them; when the block ends each becomes one line naming
    ``where``: Tf warnings and errors that were not raised as ``Tf.ErrorException`` a warning
    (``where: OpenUSD: message``), Tf statuses an info line. A composition error (posted by
    ``UsdStage::_ReportErrors`` whenever a stage of the layer is opened, a plugin's own included) reads as
    :func:`open_stage` reports it (``where: message``), without the stage's address, so the same problem is one
    line. ``seen`` remembers the lines given (a :class:`passkit.core.renderer.Session` keeps one for its stage):
    each is given once. Blocks nest; the innermost one to end reports what was posted so far.
    """
    seen = set() if seen is None else seen
    with _diagnostics_lock:
        if _diagnostics[1] == 0:
            _diagnostics[0] = UsdUtils.CoalescingDiagnosticDelegate()
        _diagnostics[1] += 1
    try:
        yield
    finally:
        with _diagnostics_lock:
            items = _diagnostics[0].TakeUncoalescedDiagnostics()
            _diagnostics[1] -= 1
            if _diagnostics[1] == 0:
                _diagnostics[0] = None
        for item in items:
            text = _STAGE_SUFFIX.sub("", _one_line(item.commentary))
            if item.sourceFunction.endswith("_ReportErrors"):
                _report(logging.WARNING, f"{where}: {_PRIM_PREFIX.sub('', text)}", seen)
            elif item.diagnosticCode == Tf.TF_DIAGNOSTIC_STATUS_TYPE:
                _report(logging.INFO, f"{where}: OpenUSD: {text}", seen)
            else:
                _report(logging.WARNING, f"{where}: OpenUSD: {text}", seen)


# ---------------------------------------------------------------------------
# Render settings
# ---------------------------------------------------------------------------


@dataclass
class RenderSettingsInfo:
    """What passkit reads from a ``UsdRender.Settings`` prim."""

    prim_path: str | None = None  # None when the stage has no RenderSettings prim
    profile: str | None = None  # passkit:profile
    pipeline: str | None = None  # passkit:pipeline
    resolution: tuple[int, int] | None = None  # UsdRender resolution, when authored
    camera: str | None = None  # the settings' camera relationship target
    settings: dict[str, Any] = field(default_factory=dict)  # "ns.name" -> value, from passkit:ns:name


def _python_value(value: Any) -> Any:
    """Vt / Gf values -> plain Python scalars, tuples or strings."""
    if isinstance(value, Sdf.AssetPath):
        return value.resolvedPath or value.path
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    if isinstance(value, (Gf.Matrix2d, Gf.Matrix3d, Gf.Matrix4d, Gf.Matrix2f, Gf.Matrix3f, Gf.Matrix4f)):
        return tuple(tuple(float(x) for x in row) for row in value)
    if hasattr(value, "__len__") and not isinstance(value, (bytes, bytearray)):
        return tuple(_python_value(v) for v in value)
    if isinstance(value, (np.generic,)):
        return value.item()
    return str(value)


def _settings_prim(stage: Usd.Stage) -> Usd.Prim | None:
    meta = stage.GetMetadata("renderSettingsPrimPath")
    if meta:
        prim = stage.GetPrimAtPath(str(meta))
        if not prim or not prim.IsA(UsdRender.Settings):
            raise PasskitError(
                f"{stage.GetRootLayer().identifier}: renderSettingsPrimPath {meta} is not a RenderSettings prim"
            )
        return prim
    for prim in stage.Traverse():
        if prim.IsA(UsdRender.Settings):
            return prim
    return None


def read_render_settings(stage: Usd.Stage) -> RenderSettingsInfo:
    """Read the stage's render settings (an empty :class:`RenderSettingsInfo` when it has none).

    The prim is the one named by the stage's ``renderSettingsPrimPath``
    metadata, else the first ``RenderSettings`` prim in traversal order.
    """
    prim = _settings_prim(stage)
    if prim is None:
        return RenderSettingsInfo()
    rs = UsdRender.Settings(prim)
    info = RenderSettingsInfo(prim_path=str(prim.GetPath()))

    res_attr = rs.GetResolutionAttr()
    if res_attr and res_attr.HasAuthoredValue():
        r = res_attr.Get()
        if r is None or int(r[0]) <= 0 or int(r[1]) <= 0:
            shown = "no value" if r is None else f"{int(r[0])}x{int(r[1])}"
            raise PasskitError(
                f"{stage.GetRootLayer().identifier}: {res_attr.GetPath()} is {shown}; a resolution is width and height in pixels, each at least 1"
            )
        info.resolution = (int(r[0]), int(r[1]))

    targets = rs.GetCameraRel().GetForwardedTargets() if rs.GetCameraRel() else []
    if targets:
        info.camera = str(targets[0])

    for name in RENDER_SETTINGS_API:  # PasskitRenderSettingsAPI, read through the schema
        value = values.value(prim, name)
        setattr(info, name.split(":")[1], None if value is None else str(value))
    for attr in prim.GetAttributes():
        name = attr.GetName()
        if not name.startswith("passkit:") or name in RENDER_SETTINGS_API or not attr.HasAuthoredValue():
            continue
        value = _python_value(attr.Get())
        parts = name.split(":")[1:]
        if len(parts) < 2:
            raise PasskitError(
                f"{prim.GetPath()}: attribute {name} is not of the form passkit:<namespace>:<name>"
            )
        info.settings[".".join(parts)] = value
    return info
