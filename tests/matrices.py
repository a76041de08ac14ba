"""Matrix folders for the ``passkit matrix`` tests: the sample stages at a small size, a user profile, the file.

:func:`small_stage` writes ``<folder>/<stem>.usda``, a layer that sublayers a
stage and overrides its UsdRender resolution (same file stem, so the same
cell ids; the stage metadata the renderer reads is copied). :func:`write_matrix`
lays out a matrix folder with those stages, the user profile
``iphone4s_ios7`` (inherits iphone4s, adds the iOS 7 driver's instancing and
vertex texture fetch: nothing the sample stages show) and ``matrix.toml``.
"""

from __future__ import annotations

from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdRender

ROOT = Path(__file__).resolve().parents[1]
#: the first words of a renamed stage's documentation (stages/make_stages.py's ALIAS_NOTE)
ALIAS_NOTE = "Deprecated name of"


def is_alias(path: Path) -> bool:
    """Whether ``path`` is a renamed sample stage's old name (a layer that only sublayers the new one)."""
    return Sdf.Layer.FindOrOpen(str(path)).documentation.startswith(ALIAS_NOTE)


def _first_sublayer(path: Path) -> str:
    layer = Sdf.Layer.FindOrOpen(str(path))  # held: a list proxy of a released layer has expired
    return list(layer.subLayerPaths)[0]


#: the sample stages, each once (renamed stages' old names left out)
SAMPLE_STAGES = sorted(p for p in (ROOT / "stages").glob("*.usda") if not is_alias(p))
#: old name -> new name of the renamed sample stages
RENAMED_STAGES = {p: ROOT / "stages" / _first_sublayer(p) for p in sorted((ROOT / "stages").glob("*.usda")) if is_alias(p)}
SMALL = (64, 48)
_COPIED = ("upAxis", "metersPerUnit", "startTimeCode", "endTimeCode", "timeCodesPerSecond", "framesPerSecond", "defaultPrim", "renderSettingsPrimPath")

USER_PROFILE = """\
name = "iphone4s_ios7"
inherits = "iphone4s"
description = "iPhone 4S under the iOS 7 driver: instancing and vertex texture fetch exposed"
[caps]
instancing = true
max_vertex_texture_units = 4
"""

EXPECT_MRT_REFUSED = """
[[expect]]
pipeline = "testplugin.*"
profile = "iphone4*"
outcome = "refused"
capability = "max_draw_buffers"
"""


def small_stage(src: Path, folder: Path, size: tuple[int, int] = SMALL) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    dst = folder / src.name
    source = Sdf.Layer.FindOrOpen(str(src))
    layer = Sdf.Layer.CreateNew(str(dst))
    layer.subLayerPaths.append(str(src))
    for key in _COPIED:
        if source.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    stage = Usd.Stage.Open(layer)
    path = layer.pseudoRoot.GetInfo("renderSettingsPrimPath") if layer.pseudoRoot.HasInfo("renderSettingsPrimPath") else "/Render/Settings"
    if not stage.GetPrimAtPath(path):
        UsdRender.Settings.Define(stage, path)
        layer.pseudoRoot.SetInfo("renderSettingsPrimPath", path)
    UsdRender.Settings(stage.OverridePrim(path)).CreateResolutionAttr().Set(Gf.Vec2i(*size))
    layer.Save()
    return dst


def _quoted(items) -> str:
    return ", ".join(f'"{i}"' for i in items)


def write_matrix(
    folder: Path,
    *,
    stages=SAMPLE_STAGES,
    profiles=("iphone4s", "iphone4", "desktop", "profiles/iphone4s_ios7.toml"),
    pipelines=("lpp", "testplugin.mrt_demo"),
    extra: str = EXPECT_MRT_REFUSED,
    size: tuple[int, int] = SMALL,
) -> Path:
    """``folder/matrix.toml`` over small copies of ``stages``; returns its path."""
    for src in stages:
        small_stage(Path(src), folder / "stages", size)
    (folder / "profiles").mkdir(parents=True, exist_ok=True)
    (folder / "profiles" / "iphone4s_ios7.toml").write_text(USER_PROFILE)
    text = f"""[matrix]
name = "sample"
scenes = ["stages/*.usda"]
profiles = [{_quoted(profiles)}]
pipelines = [{_quoted(pipelines)}]
references = "references"
{extra}"""
    path = folder / "matrix.toml"
    path.write_text(text)
    return path
