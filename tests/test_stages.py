"""Every stage in ``stages/`` renders under every built-in profile, and matches its reference image.

One test per stage and profile, through the pytest plugin of the test matrix
(``passkit.testing``, docs/matrix.md "pytest"): ``passkit.core.capture.capture`` renders
the stage with its own default pipeline (the stage's ``passkit:pipeline``, else the
profile's: ``lpp`` on every built-in) under the built-in profile, by name, so
capabilities, settings and pipeline are exactly the shipped ones; then
``passkit_assert_matches`` holds the image against
``tests/references/<profile>/stages/<stem>.png`` with the matrix's comparison (NVIDIA FLIP
mean and 99th percentile plus a per-pixel bound, default tolerance), looked up along the
profile's ``inherits`` chain: ``ipad2`` and ``iphone4`` inherit ``iphone4s`` and use its
image wherever theirs agrees, and keep their own only where they differ.

To keep the file fast, each stage is rendered at 160x120: every stage authors a
UsdRender ``resolution`` (480x320), which replaces the profile's back buffer
(README, "Device profiles"), so the test renders a wrapper layer that sublayers
the untouched stage, copies its layer metadata (up axis, units, time codes,
render-settings path) and overrides only that ``resolution``. The internal size
then scales by the profile's own internal/back-buffer ratio, as it does for any
stage resolution. Stage modifiers (foot IK, SH light) run as usual, on the
wrapper's session layer.

``iphone4`` has no float render targets and no shadow samplers: every stage still
renders there through the documented LDR fallback (rgba8 targets holding
radiance / 4, shader-compare shadows). A combination listed in ``REFUSED`` must
instead be refused with the capability given there (none today).

References are regenerated deliberately: ``pytest tests/test_stages.py --passkit-accept-new``
stores the images that have none (iphone4s and desktop first, then the descendants whose
image disagrees with iphone4s's), after looking at them; say why in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd

from matrices import RENAMED_STAGES, SAMPLE_STAGES

from passkit.core.capture import capture
from passkit.core.registry import build_registry

ROOT = Path(__file__).resolve().parents[1]
STAGES = SAMPLE_STAGES
PROFILES = ("iphone4s", "ipad2", "iphone4", "desktop")
SIZE = (160, 120)

#: (stage stem, profile) -> the capability the profile must refuse; empty: all render
REFUSED: dict[tuple[str, str], str] = {}


@pytest.fixture(scope="module")
def registry():
    return build_registry()


def small_copy(stage: Path, folder: Path, size=SIZE) -> Path:
    """A layer sublayering ``stage`` with its root-layer metadata and the render resolution overridden to ``size``."""
    src = Sdf.Layer.FindOrOpen(str(stage))
    dst = folder / f"{stage.stem}.usda"
    layer = Sdf.Layer.CreateAnonymous(".usda")
    for key in src.pseudoRoot.ListInfoKeys():
        if key not in ("subLayers", "subLayerOffsets"):
            layer.pseudoRoot.SetInfo(key, src.pseudoRoot.GetInfo(key))
    layer.subLayerPaths.append(str(stage.resolve()))
    settings = src.pseudoRoot.GetInfo("renderSettingsPrimPath") if src.pseudoRoot.HasInfo("renderSettingsPrimPath") else None
    assert settings, f"{stage.name}: no renderSettingsPrimPath; give the stage a UsdRender.Settings prim"
    composed = Usd.Stage.Open(layer)
    attr = composed.GetPrimAtPath(settings).GetAttribute("resolution")
    assert attr and attr.HasAuthoredValue(), f"{stage.name}: {settings} authors no resolution"
    attr.Set(Gf.Vec2i(*size))
    assert layer.Export(str(dst))
    return dst


def test_stage_list():
    names = {p.stem for p in STAGES}
    assert {"basic", "iphone_demo", "lights_3", "lights_30", "lights_100", "lights_300", "footik_demo", "sh_demo"} <= names


@pytest.mark.gl
@pytest.mark.parametrize("old", list(RENAMED_STAGES), ids=[p.stem for p in RENAMED_STAGES])
def test_renamed_stage_renders_as_its_new_name(old, tmp_path, registry):
    """A renamed sample stage's old path keeps working for a release: the same picture, pixel for pixel."""
    new = RENAMED_STAGES[old]
    pictures = []
    for path in (old, new):
        folder = tmp_path / path.stem
        folder.mkdir()
        result = capture(str(small_copy(path, folder, (64, 48))), profile="iphone4s", registry=registry)
        assert result.refused is None, result.message
        pictures.append(result.image)
    assert pictures[0].std() > 1e-3
    np.testing.assert_array_equal(pictures[0], pictures[1])


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("stage", STAGES, ids=[p.stem for p in STAGES])
def test_stage_renders(stage, profile, tmp_path, registry, passkit_assert_matches):
    small = small_copy(stage, tmp_path)
    result = capture(str(small), profile=profile, registry=registry)
    refused = REFUSED.get((stage.stem, profile))
    if refused:
        assert result.refused == refused, result.message
        return
    assert result.refused is None, result.message
    assert result.profile.name == profile and result.size == SIZE
    pixels = result.image
    assert pixels.shape == (SIZE[1], SIZE[0], 3) and np.isfinite(pixels).all()
    assert pixels.std() > 1e-3, f"{stage.name} under {profile}: the image is uniform ({pixels.mean(axis=(0, 1))})"
    assert list(result.report.passes_cpu)[-1] == "post.present"  # the built-in pipelines end in the post
    passkit_assert_matches(result, f"stages/{stage.stem}")
