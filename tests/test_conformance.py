"""Conformance with Storm: the harness of ``benchmarks/conformance.py`` and the vendored corpus subset at its bounds.

``tests/data/conformance`` holds a few USD Working Group assets with their
Storm thumbnails (``README.md`` there: licences). The harness renders each
through the thumbnail generator's camera for both pipelines and each asset is
held at :data:`BOUNDS`. The camera rule itself is checked against numbers
derived by hand from ``generate_thumbnail.py``'s arithmetic, and the outcomes
a broken render can have (refused, crashed, timeout) against real refusals
and stand-in interpreters that crash or hang.
"""

from __future__ import annotations

import hashlib
import json
import stat
import sys
from pathlib import Path

import numpy as np
import pytest
from marking import renders
from pxr import Gf, Usd, UsdGeom

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import conformance  # noqa: E402
import conformance_report  # noqa: E402

DATA = ROOT / "tests" / "data" / "conformance"
SIZE = 128  # the vendored thumbnails' size: no resampling at compare time

# Measured by `benchmarks/conformance.py tests/data/conformance --out DIR --size 128` (both pipelines; the same numbers
# as the whole corpus's run for these files) with a small margin (IoU - 0.01, FLIP + 0.01); tightened as fixes land: re-measure and lower a FLIP bound or raise an IoU bound here
# whenever a change brings an asset closer to Storm. An outcome other than "rendered" is the measured outcome: the
# test holds that it is no worse (rendered beats refused beats crashed), so a fix that makes the asset render passes
# until its numbers are measured and written here.
#                                                            lpp: (outcome, IoU >=, FLIP <=)   forward: (...)
BOUNDS = {
    "test_assets/RelationshipEncapsulationTests/InternalReferenceTest.usda": {"lpp": ("rendered", 0.987, 0.014), "forward": ("rendered", 0.987, 0.013)},
    "test_assets/TextureCoordinateTest/TextureCoordinateTest.usda": {"lpp": ("rendered", 0.990, 0.049), "forward": ("rendered", 0.990, 0.050)},
    "test_assets/USDZ/RiggedSimple/RiggedSimple.usdz": {"lpp": ("rendered", 0.990, 0.023), "forward": ("rendered", 0.990, 0.023)},
    "test_assets/schemaTests/usdGeom/meshes/normals_types/normalsTypes.usda": {"lpp": ("rendered", 0.976, 0.019), "forward": ("rendered", 0.976, 0.019)},
    "test_assets/schemaTests/usdGeom/meshes/points_types/pointsTypes.usda": {"lpp": ("rendered", 0.963, 0.012), "forward": ("rendered", 0.963, 0.012)},
    "test_assets/schemaTests/usdGeom/meshes/singleSided/singleSided.usda": {"lpp": ("rendered", 0.990, 0.115), "forward": ("rendered", 0.990, 0.117)},
    "test_assets/schemaTests/usdGeom/primitives/cube.usda": {"lpp": ("rendered", 0.990, 0.098), "forward": ("rendered", 0.990, 0.099)},
    "test_assets/schemaTests/usdGeom/transforms/weird_matrix_transform.usda": {"lpp": ("rendered", 0.959, 0.054), "forward": ("rendered", 0.959, 0.055)},
}

RANK = {"rendered": 3, "refused": 2, "crashed": 1, "timeout": 0}


@pytest.fixture(scope="module")
@renders
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("conformance")
    return out, conformance.run(DATA, out, pipelines=conformance.PIPELINES, size=SIZE, timeout=120)


def _record(doc, pipeline, name):
    return next(r for r in doc["pipelines"][pipeline]["assets"] if r["name"] == name)


def test_finds_every_vendored_asset():
    names = [name for name, _, _ in conformance.find_assets(DATA)]
    assert names == sorted(BOUNDS)
    # support layers without a thumbnail of their own are not assets
    assert not any(n.endswith(("axis.usda", "Environment.usda")) for n in names)
    assert [n for n, _, _ in conformance.find_assets(DATA, ["*/meshes/*"])] == [n for n in names if "/meshes/" in n]


@pytest.mark.slow
@pytest.mark.parametrize("pipeline", conformance.PIPELINES)
@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_asset_at_its_bound(run, name, pipeline):
    _, doc = run
    record = _record(doc, pipeline, name)
    outcome, iou, flip = BOUNDS[name][pipeline]
    assert RANK[record["outcome"]] >= RANK[outcome], f"{name} ({pipeline}): {record['outcome']} {record['message']}, was {outcome}"
    if record["outcome"] == "refused":
        assert record["message"].startswith("passkit: error:")
    if record["outcome"] == "rendered" and outcome == "rendered":
        assert record["iou"] >= iou, f"{name} ({pipeline}): silhouette IoU {record['iou']:.4f} < {iou}"
        assert record["flip"] <= flip, f"{name} ({pipeline}): FLIP {record['flip']:.4f} > {flip}"
        assert record["time"] == 0.0  # the wrapper authors no time range: usdrecord's 0.0
        assert record["ms"] > 0


def test_outputs(run):
    out, doc = run
    on_disk = json.loads((out / "conformance.json").read_text())
    assert on_disk["size"] == SIZE and set(on_disk["pipelines"]) == set(conformance.PIPELINES)
    for pipeline, part in on_disk["pipelines"].items():
        records = part["assets"]
        summary = part["summary"]
        assert summary == conformance.summarize(records)
        assert sum(summary["outcomes"].values()) == summary["assets"] == len(BOUNDS)
        rendered = [r for r in records if r["outcome"] == "rendered"]
        assert summary["iou_at_bar"] == sum(r["iou"] >= conformance.IOU_BAR for r in rendered)
        assert summary["flip_median"] == pytest.approx(float(np.median([r["flip"] for r in rendered])))
        for r in rendered:  # the page's pictures exist and are the compare size
            for kind in ("storm", "passkit", "flip"):
                assert (out / r["images"][kind]).is_file()
    page = (out / "index.html").read_text()
    for name in BOUNDS:
        assert name in page
    table = conformance_report.markdown(doc)
    for pipeline, part in doc["pipelines"].items():
        for r in part["assets"]:
            iou = "" if r.get("iou") is None else f"{r['iou']:.3f}"
            assert f"| `{r['name']}` | " in table and (not iou or f"| {iou} |" in table)


def test_report_only_rebuilds_the_same_summaries(run):
    out, doc = run
    again = conformance.rebuild(out)  # what --report-only does
    assert {p: part["summary"] for p, part in again["pipelines"].items()} == {p: part["summary"] for p, part in doc["pipelines"].items()}
    assert (out / "index.html").is_file()


def test_markdown_is_replaced_in_place(tmp_path, run):
    _, doc = run
    doc_file = tmp_path / "c.md"
    doc_file.write_text("# Title\n\nhand-written\n")
    conformance_report.update_markdown(doc_file, doc)
    conformance_report.update_markdown(doc_file, doc)  # a rerun replaces the block, keeps the rest
    text = doc_file.read_text()
    assert text.startswith("# Title\n\nhand-written\n")
    assert text.count(conformance_report.BEGIN) == 1 and text.count(conformance_report.END) == 1


# --------------------------------------------------------------------------- the camera rule, by hand


def _cube_stage(up: str, translate=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)) -> Usd.Stage:
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, up)
    cube = UsdGeom.Cube.Define(stage, "/World/Cube")
    cube.CreateSizeAttr(2.0)
    cube.AddTranslateOp().Set(Gf.Vec3d(*translate))
    cube.AddScaleOp().Set(Gf.Vec3f(*scale))
    return stage


# distance = max(width, height) * focal / aperture = 2 * 50 / 24 (the generator's field-of-view arithmetic)
D2 = 2.0 * 50.0 / 24.0  # 4.1666...


def test_camera_y_up_cube_at_origin():
    cam = conformance.thumbnail_camera(_cube_stage("Y"))
    assert not cam.z_up
    assert cam.distance == pytest.approx(D2)
    assert cam.position == pytest.approx((0.0, 0.0, 1.0 + D2))  # the +Z face's centre, then the distance along +Z
    assert cam.clipping == pytest.approx(((D2 - 1.0) / 2.0, (D2 + 1.0) * 2.0))  # (1.5833, 10.3333)


def test_camera_z_up_cube_at_origin():
    cam = conformance.thumbnail_camera(_cube_stage("Z"))
    assert cam.z_up
    assert cam.position == pytest.approx((0.0, -1.0 - D2, 0.0))  # the -Y face's centre, then the distance along -Y
    assert cam.clipping == pytest.approx(((D2 - 1.0) / 2.0, (D2 + 1.0) * 2.0))  # from the box's Y extent


def test_camera_off_centre_and_wide():
    # a 6 x 2 x 2 box centred at (3, 1, -2): the width sets the distance; the clipping planes follow the
    # generator's formula (distance + box min / max along the view axis), not the camera's position
    cam = conformance.thumbnail_camera(_cube_stage("Y", translate=(3.0, 1.0, -2.0), scale=(3.0, 1.0, 1.0)))
    d = 6.0 * 50.0 / 24.0  # 12.5
    assert cam.distance == pytest.approx(d)
    assert cam.position == pytest.approx((3.0, 1.0, -1.0 + d))
    assert cam.clipping == pytest.approx(((d - 3.0) / 2.0, (d - 1.0) * 2.0))


def test_framing_distance_is_the_generators_fov_arithmetic():
    assert conformance.framing_distance(2.0, 1.0) == pytest.approx(D2)
    assert conformance.framing_distance(1.0, 3.0) == pytest.approx(3.0 * 50.0 / 24.0)
    assert conformance.framing_distance(2.0, 2.0, focal_mm=24.0) == pytest.approx(2.0)


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_wrapper_layer(tmp_path, up):
    asset_dir = tmp_path / "asset"
    asset_dir.mkdir()
    asset = asset_dir / "cube.usda"
    source = _cube_stage(up)  # kept alive while its layer is exported
    source.SetDefaultPrim(source.GetPrimAtPath("/World"))
    source.GetRootLayer().Export(str(asset))
    before = hashlib.sha256(asset.read_bytes()).hexdigest()
    work = tmp_path / "work"
    work.mkdir()
    path, rule = conformance.write_wrapper(asset, work)
    assert path.parent == work and sorted(p.name for p in asset_dir.iterdir()) == ["cube.usda"]  # nothing beside the asset
    assert hashlib.sha256(asset.read_bytes()).hexdigest() == before  # the asset is not edited
    wrapper = Usd.Stage.Open(str(path))
    assert wrapper.GetMetadata("metersPerUnit") == 0.01
    assert UsdGeom.GetStageUpAxis(wrapper) == up
    assert wrapper.GetRootLayer().subLayerPaths == [str(asset.resolve())]
    assert wrapper.GetStartTimeCode() == 0.0
    assert UsdGeom.ModelAPI(wrapper.GetPrimAtPath("/World")).GetModelDrawModeAttr().Get() == "default"
    gf = UsdGeom.Camera(wrapper.GetPrimAtPath(conformance.CAMERA_PATH)).GetCamera(Usd.TimeCode(0.0))
    assert (gf.horizontalAperture, gf.verticalAperture, gf.focalLength) == pytest.approx((24.0, 24.0, 50.0))
    assert (gf.clippingRange.min, gf.clippingRange.max) == pytest.approx(rule.clipping)
    eye = gf.transform.Transform(Gf.Vec3d(0, 0, 0))
    forward = gf.transform.TransformDir(Gf.Vec3d(0, 0, -1))
    up_dir = gf.transform.TransformDir(Gf.Vec3d(0, 1, 0))
    assert tuple(eye) == pytest.approx(rule.position)
    if up == "Z":  # rotateX 90 after the translate: looking along +Y, Z up
        assert tuple(forward) == pytest.approx((0, 1, 0), abs=1e-9) and tuple(up_dir) == pytest.approx((0, 0, 1), abs=1e-9)
    else:
        assert tuple(forward) == pytest.approx((0, 0, -1)) and tuple(up_dir) == pytest.approx((0, 1, 0))


def test_silhouette_iou():
    a = np.zeros((4, 4), bool)
    a[:2] = True
    alpha = np.zeros((4, 4))
    alpha[1:3] = 0.6  # rows 1-2 at or above the cut
    assert conformance.silhouette_iou(a, alpha) == pytest.approx(4 / 12)
    assert conformance.silhouette_iou(np.zeros((2, 2), bool), np.zeros((2, 2))) == 1.0


# --------------------------------------------------------------------------- outcomes of a broken render


CUBE = DATA / "test_assets/schemaTests/usdGeom/primitives/cube.usda"


def _stand_in(tmp_path: Path, body: str) -> str:
    """An executable that stands in for the child's Python interpreter."""
    path = tmp_path / "python-stand-in"
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


def test_refusal_is_recorded_with_its_line(tmp_path):
    profile = conformance.write_profile(tmp_path, 16)
    record = conformance.render_asset(CUBE, tmp_path / "w", "no_such_pipeline", profile, 60)
    assert record["outcome"] == "refused" and record["exit"] == 2
    assert record["message"].startswith("passkit: error:") and "no_such_pipeline" in record["message"]
    assert not (tmp_path / "w" / "render.exr").exists()


def test_capability_refusal_is_recorded(tmp_path):
    # the harness reads an EXR; a profile without float targets cannot write one: a capability refusal, exit 3
    record = conformance.render_asset(CUBE, tmp_path / "w", "forward", "iphone4", 60)
    assert record["outcome"] == "refused" and record["exit"] == 3
    assert "color_half_float" in record["message"]


def test_crash_is_recorded_with_the_last_stderr_line(tmp_path):
    python = _stand_in(tmp_path, 'echo "Traceback (most recent call last):" >&2; echo "TypeError: boom" >&2; exit 1')
    record = conformance.render_asset(CUBE, tmp_path / "w", "forward", "desktop", 60, python=python)
    assert record["outcome"] == "crashed" and record["message"] == "exit 1: TypeError: boom"


def test_signal_is_a_crash(tmp_path):
    python = _stand_in(tmp_path, "kill -SEGV $$")
    record = conformance.render_asset(CUBE, tmp_path / "w", "forward", "desktop", 60, python=python)
    assert record["outcome"] == "crashed" and record["exit"] == -11


def test_hang_is_a_timeout(tmp_path):
    python = _stand_in(tmp_path, "exec sleep 30")
    record = conformance.render_asset(CUBE, tmp_path / "w", "forward", "desktop", 0.5, python=python)
    assert record["outcome"] == "timeout"
