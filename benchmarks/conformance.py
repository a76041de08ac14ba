"""Conformance with Storm: render the USD Working Group corpus as its thumbnails were made, and compare.

    python benchmarks/conformance.py CORPUS_DIR --out DIR [--only GLOB]... [--pipeline P]...
                                     [--profile P] [--size N] [--timeout S] [--markdown FILE]

Every USD file under ``CORPUS_DIR`` with a ``thumbnails/<stem>.png`` beside it
is an asset. Its thumbnail is a Storm render made by ``usdrecord`` through the
corpus's ``scripts/thumbnail-generator/generate_thumbnail.py``; this harness
rebuilds that script's camera (:func:`thumbnail_camera`, :func:`write_wrapper`:
a wrapper layer with ``metersPerUnit`` 0.01 that sublayers the asset, the
camera ``/ThumbnailGenerator/MainCamera`` with 24 mm apertures and the default
50 mm focal length, framing the default-purpose world bounds at time 0 from +Z,
or from -Y with ``rotateX 90`` on a Z-up stage, and that script's clipping
range), written in a temporary folder: the asset is never edited, nothing is
written beside it.

Each (asset, pipeline) renders in its own process (``passkit render`` with
``--camera /ThumbnailGenerator/MainCamera``, a square profile and
:data:`USDRECORD_SETTINGS`: usdrecord's camera light on every stage and Storm's
10-segment round solids; no ``--frame``, so passkit's own time rule picks the
wrapper's ``startTimeCode``, 0.0 when none is authored, the time usdrecord
records) under a timeout, so a crash or a hang is an
outcome, not the end of the run. The render writes an EXR holding the linear
scene radiance and two AOVs: ``backbuffer``, the 8-bit display image, and
``depth``, the depth buffer. passkit's display image has no alpha; its
coverage is where the depth is below 1 or the radiance above 0
(:func:`read_render`).


Outcomes: ``rendered``; ``refused`` (passkit exited with its one ``passkit:
error:`` line: bad input or a capability); ``crashed`` (any other exit, with
the last line of stderr); ``timeout``. For a rendered asset:

* ``iou``: silhouette intersection over union of passkit's coverage and the
  thumbnail's alpha (>= 0.5), the thumbnail resized to the render size;
* ``flip``: the mean of the LDR-FLIP error map (``passkit.matrix.compare``,
  67 pixels per degree) of passkit's picture against the thumbnail composited
  over black (its colour times its alpha); passkit's display image is opaque
  on a black background, so it is compared as it is, halos and all;
* ``ms``: wall-clock milliseconds of the ``passkit render`` call in the child
  process (stage opening, graph, GL set-up, frame, file), not Python's start-up.

``DIR/conformance.json`` holds every record and a summary per pipeline;
``DIR/index.html`` is the matrix report's page (``passkit.matrix.report``)
with one row per asset and the columns Storm | passkit | FLIP map per
pipeline; ``--markdown FILE`` writes the tables of ``docs/conformance.md``.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from conformance_report import has_geometry, update_markdown, write_html  # the page is the matrix report's (passkit.matrix.report)

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:  # conformance_report beside this file
    sys.path.insert(0, str(_HERE))

#: Extensions of the USD files the thumbnail generator looks at.
EXTENSIONS = (".usd", ".usda", ".usdc", ".usdz")
CAMERA_PATH = "/ThumbnailGenerator/MainCamera"
#: The generator's camera: square 24 mm apertures, the schema's default focal length (50 mm).
APERTURE_MM = 24.0
#: The generator's wrapper layer is in centimetres.
WRAPPER_METERS_PER_UNIT = 0.01
PIPELINES = ("lpp", "forward")
DEFAULT_SIZE = 256
DEFAULT_TIMEOUT = 120.0
#: What usdrecord does that passkit does only when asked: its camera light on every stage, and the
#: round solids at usdImaging 24.08's 10 segments. The time needs no setting: passkit renders the
#: stage's startTimeCode (0.0 when none is authored) without --frame, as usdrecord does.
USDRECORD_SETTINGS = ("scene.default_light=on", "scene.tessellation=storm")
#: The silhouette bar: IoU at or above this counts as the same silhouette.
IOU_BAR = 0.97
#: The colour bar: FLIP mean at or below this counts as "within".
FLIP_BAR = 0.10
#: A thumbnail pixel with alpha at or above this is inside Storm's silhouette.
ALPHA_CUT = 0.5


# --------------------------------------------------------------------------- the camera rule


@dataclass(frozen=True)
class ThumbnailCamera:
    """The generator's camera for one subject stage, in the stage's units.

    ``position`` is the camera's translate; on a Z-up stage a ``rotateX 90``
    follows it (so it looks along +Y). ``clipping`` is (near, far) as the
    generator computes them (from the distance and the box, not from the
    position). ``bounds`` is the world box (min, max) it framed; ``empty``:
    that box is empty (no default-purpose geometry at time 0), and the
    numbers are what the generator's arithmetic gives for an empty box
    (``GfRange3d``'s +/-FLT_MAX corners): a camera Storm draws nothing through.
    """

    z_up: bool
    position: tuple[float, float, float]
    clipping: tuple[float, float]
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]]
    distance: float
    empty: bool = False


def framing_distance(size_x: float, size_v: float, focal_mm: float = 50.0, aperture_mm: float = APERTURE_MM) -> float:
    """Distance (stage units) at which both extents fill the aperture: ``max(size) * focal / aperture``.

    The generator computes it through millimetres and fields of view
    (``size * 10 / 2 / tan(atan(aperture / 2 / focal))``, then / 10): the
    same number.
    """
    def along(sensor: float, size: float) -> float:
        fov = 2.0 * math.atan(sensor / (2.0 * focal_mm))
        return (size * 10.0 / 2.0) / math.tan(fov / 2.0)

    return max(along(aperture_mm, size_x), along(aperture_mm, size_v)) / 10.0


def thumbnail_camera(stage, focal_mm: float = 50.0) -> ThumbnailCamera:
    """The camera ``generate_thumbnail.py`` builds for ``stage`` (a ``Usd.Stage``, the asset itself).

    Bounds: ``UsdGeom.BBoxCache`` at time 0 with the default purpose, the
    pseudo-root's world bound's box. The camera stands at the middle of the
    box face toward the viewer (max Z, or min Y on Z-up) plus the framing
    distance along +Z (-Y); near = (distance + box min along the view axis)
    / 2 (at least 1e-7), far = (distance + box max along it) * 2.
    """
    from pxr import Usd, UsdGeom

    z_up = UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    cache = UsdGeom.BBoxCache(Usd.TimeCode(0.0), [UsdGeom.Tokens.default_])
    box = cache.ComputeWorldBound(stage.GetPseudoRoot()).GetBox()
    lo, hi = box.GetMin(), box.GetMax()
    centre = (lo + hi) / 2.0
    v = 2 if z_up else 1
    distance = framing_distance(hi[0] - lo[0], hi[v] - lo[v], focal_mm)
    if z_up:
        position = (centre[0], lo[1] - distance, centre[2])
        axis = 1
    else:
        position = (centre[0], centre[1], hi[2] + distance)
        axis = 2
    near = max((distance + lo[axis]) * 0.5, 0.0000001)
    far = (distance + hi[axis]) * 2.0
    return ThumbnailCamera(z_up, tuple(float(x) for x in position), (float(near), float(far)),
                           (tuple(float(x) for x in lo), tuple(float(x) for x in hi)), float(distance), bool(box.IsEmpty()))


def write_wrapper(asset: Path, folder: Path) -> tuple[Path, ThumbnailCamera]:
    """Write the generator's wrapper layer for ``asset`` into ``folder``; (its path, the camera).

    As ``generate_thumbnail.py`` does: default prim ``/ThumbnailGenerator``,
    ``metersPerUnit`` 0.01, the asset's up axis, the camera (focus distance
    168.60936, f-stop 0, 24 mm apertures, perspective, translate then
    ``rotateX 90`` on Z-up, the clipping range), the asset as the only
    sublayer (by absolute path), and ``model:drawMode = "default"`` over the
    asset's default prim.
    """
    from pxr import Gf, Usd, UsdGeom

    subject = Usd.Stage.Open(str(asset))
    if subject is None:
        raise RuntimeError(f"{asset}: OpenUSD cannot open it")
    up = UsdGeom.GetStageUpAxis(subject)
    path = folder / "default_thumbnail.usda"
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetDefaultPrim(stage.DefinePrim("/ThumbnailGenerator", "Xform"))
    stage.SetMetadata("metersPerUnit", WRAPPER_METERS_PER_UNIT)
    UsdGeom.SetStageUpAxis(stage, up)
    camera = UsdGeom.Camera.Define(stage, CAMERA_PATH)
    camera.CreateFocusDistanceAttr(168.60936)
    camera.CreateFStopAttr(0)
    camera.CreateHorizontalApertureAttr(APERTURE_MM)
    camera.CreateHorizontalApertureOffsetAttr(0)
    camera.CreateProjectionAttr("perspective")
    camera.CreateVerticalApertureAttr(APERTURE_MM)
    camera.CreateVerticalApertureOffsetAttr(0)
    rule = thumbnail_camera(subject, float(camera.GetFocalLengthAttr().Get()))
    camera.GetClippingRangeAttr().Set(Gf.Vec2f(*rule.clipping))
    xform = UsdGeom.Xformable(camera.GetPrim())
    translate = xform.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    if rule.z_up:
        xform.AddRotateXOp().Set(90)
    translate.Set(Gf.Vec3d(*rule.position))
    stage.GetRootLayer().subLayerPaths = [str(asset.resolve())]
    default = subject.GetDefaultPrim()
    if default:
        over = stage.GetPrimAtPath(default.GetPath())
        if over:
            UsdGeom.ModelAPI(over).CreateModelDrawModeAttr(UsdGeom.Tokens.default_)
    stage.GetRootLayer().Save()
    return path, rule


def write_profile(folder: Path, size: int) -> Path:
    """A user profile: ``desktop`` at ``size`` x ``size`` (back buffer and internal size)."""
    path = folder / f"conformance_{size}.toml"
    path.write_text(
        f'name = "conformance_{size}"\ninherits = "desktop"\n'
        f'description = "desktop at {size}x{size}: the square thumbnails of the conformance harness"\n\n'
        f"[resolution]\nbackbuffer = [{size}, {size}]\ninternal = [{size}, {size}]\n"
    )
    return path


# --------------------------------------------------------------------------- one asset, in a child process


def _child(asset: str, folder: str, pipeline: str, profile: str) -> int:
    """Build the wrapper and run ``passkit render`` on it in this process; write ``child.json``."""
    work = Path(folder)
    import passkit  # noqa: F401  (registers passkit's USD schemas before any stage is opened)

    try:
        wrapper, rule = write_wrapper(Path(asset), work)
        from pxr import Usd

        start = float(Usd.Stage.Open(str(wrapper)).GetStartTimeCode())  # usdrecord's time: 0.0 when none is authored
    except Exception as err:  # the camera rule could not be applied: the input, not passkit
        print(f"conformance: {asset}: cannot build the thumbnail camera: {err}", file=sys.stderr)
        return 4
    from passkit import cli

    argv = ["render", str(wrapper), "-o", str(work / "render.exr"), "--aov", "backbuffer", "--aov", "depth",
            "--camera", CAMERA_PATH, "--profile", profile, "--pipeline", pipeline]
    for setting in USDRECORD_SETTINGS:
        argv += ["--set", setting]
    (work / "child.json").write_text(json.dumps({"time": start, "camera": rule.__dict__, "argv": argv}))
    begin = time.perf_counter()
    code = cli.main(argv)
    ms = (time.perf_counter() - begin) * 1e3
    (work / "child.json").write_text(json.dumps({"time": start, "camera": rule.__dict__, "argv": argv, "ms": ms}))
    return code


def render_asset(asset: Path, work: Path, pipeline: str, profile: str | Path, timeout: float, python: str | None = None) -> dict[str, Any]:

    """Render one asset in a child process; the record of what happened (no comparison yet).

    ``outcome``: ``rendered`` (exit 0 and an EXR), ``refused`` (exit 2 or 3 with a
    ``passkit: error:`` line; ``message`` is that line), ``crashed`` (anything else;
    ``message`` the last stderr line and the exit status), ``timeout``.
    """
    work.mkdir(parents=True, exist_ok=True)
    cmd = [python or sys.executable, str(Path(__file__).resolve()), "_child", str(asset), str(work), pipeline, str(profile)]
    record: dict[str, Any] = {"outcome": "crashed", "message": "", "ms": None, "time": None, "exit": None}
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        record.update(outcome="timeout", message=f"no result after {timeout:g} s")
        return record
    info = work / "child.json"
    if info.exists():
        data = json.loads(info.read_text())
        record.update(time=data.get("time"), ms=data.get("ms"), camera=data.get("camera"))
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("passkit: error:")]
    record["exit"] = proc.returncode
    record["warnings"] = sorted({ln for ln in lines if ln.startswith("passkit: warning:")})
    if proc.returncode == 0 and (work / "render.exr").exists():
        record["outcome"] = "rendered"
    elif proc.returncode in (2, 3) and errors:
        record.update(outcome="refused", message=errors[-1])
    else:
        last = lines[-1] if lines else "(no output)"
        record.update(outcome="crashed", message=f"exit {proc.returncode}: {last}")
    return record


# --------------------------------------------------------------------------- comparison


def read_thumbnail(path: Path, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(RGB over black, alpha) of a Storm thumbnail resized to ``size`` x ``size``, floats in [0, 1].

    OpenImageIO reads a PNG with associated alpha (colour times alpha: the
    picture composited over black) and resizes it with its default filter.
    """
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise RuntimeError(f"{path}: cannot read the thumbnail: {buf.geterror()}")
    spec = buf.spec()
    if spec.nchannels < 4:  # no alpha: everything covered
        buf = oiio.ImageBufAlgo.channels(buf, (0, 1, 2, 1.0), ("R", "G", "B", "A"))
    if (spec.width, spec.height) != (size, size):
        buf = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, size, 0, size, 0, 1, 0, 4))
    pixels = buf.get_pixels(oiio.FLOAT).reshape(size, size, -1)
    return np.clip(pixels[..., :3], 0.0, 1.0), np.clip(pixels[..., 3], 0.0, 1.0)


def read_render(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(display RGB in [0, 1], coverage bool) of the harness's EXR.

    The picture is the ``backbuffer`` layer (the 8-bit display image, opaque, on
    passkit's black background: already "over black"). Coverage is where
    anything was drawn: the ``depth`` layer below 1 (opaque surfaces) or the
    beauty layer's linear scene radiance above 0 (blended surfaces, which
    write no depth, over the scene target cleared to 0; before any post
    processing, so no bloom halo counts), as Storm's alpha covers both.
    """
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise RuntimeError(f"{path}: cannot read the render: {buf.geterror()}")
    spec = buf.spec()
    names = list(spec.channelnames)
    pixels = buf.get_pixels(oiio.FLOAT).reshape(spec.height, spec.width, spec.nchannels)
    rgb = np.stack([pixels[..., names.index(f"backbuffer.{c}")] for c in "RGB"], axis=-1)
    rgb = np.round(np.clip(rgb, 0.0, 1.0) * 255.0) / 255.0  # the 8-bit values, back from half floats
    depth = pixels[..., names.index("depth.Z")]
    radiance = np.stack([pixels[..., names.index(c)] for c in "RGB"], axis=-1)
    return rgb.astype(np.float32), (depth < 1.0) | (radiance.max(axis=-1) > 0.0)


def silhouette_iou(coverage: np.ndarray, alpha: np.ndarray) -> float:
    """|A and B| / |A or B| of passkit's coverage and the thumbnail's alpha >= :data:`ALPHA_CUT`; 1 when both are empty."""
    storm = alpha >= ALPHA_CUT
    union = np.logical_or(coverage, storm).sum()
    if union == 0:
        return 1.0
    return float(np.logical_and(coverage, storm).sum() / union)


def compare_render(record: dict[str, Any], thumbnail: Path, work: Path, size: int) -> dict[str, Any]:
    """Add ``iou`` and ``flip`` to a rendered record; write ``storm.png``, ``passkit.png``, ``flip.png`` in ``work``."""
    from passkit.core.output import image
    from passkit.matrix import compare
    from passkit.matrix.spec import Tolerance

    ref_rgb, alpha = read_thumbnail(thumbnail, size)
    rgb, coverage = read_render(work / "render.exr")
    if rgb.shape[:2] != ref_rgb.shape[:2]:
        raise RuntimeError(f"render is {rgb.shape[1]}x{rgb.shape[0]}, expected {size}x{size}")
    cmp = compare.compare(rgb, ref_rgb, Tolerance())
    record["iou"] = silhouette_iou(coverage, alpha)
    record["flip"] = cmp.flip_mean
    record["coverage"] = float(coverage.mean())
    record["storm_coverage"] = float((alpha >= ALPHA_CUT).mean())
    image.write_display(str(work / "storm.png"), ref_rgb, {})
    image.write_display(str(work / "passkit.png"), rgb, {})
    image.write_display(str(work / "flip.png"), compare.heatmap(cmp), {"passkit:image": "FLIP error, magma"})
    return record


# --------------------------------------------------------------------------- the corpus


def find_assets(corpus: Path, only: Sequence[str] = ()) -> list[tuple[str, Path, Path]]:
    """(name, asset, thumbnail) of every USD file under ``corpus`` with ``thumbnails/<stem>.png`` beside it.

    ``name`` is the path relative to ``corpus`` with ``/``; ``only``: shell
    patterns matched against it (any one). Sorted by name.
    """
    corpus = Path(corpus)
    found = []
    for root, dirs, files in os.walk(corpus):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            if not name.lower().endswith(EXTENSIONS):
                continue
            asset = Path(root) / name
            thumb = Path(root) / "thumbnails" / (asset.stem + ".png")
            rel = asset.relative_to(corpus).as_posix()
            if thumb.is_file() and (not only or any(fnmatch.fnmatch(rel, pat) for pat in only)):
                found.append((rel, asset, thumb))
    return sorted(found)


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts per outcome and of the assets with geometry; over those: how many reach IoU >= :data:`IOU_BAR`
    (the share counts every asset with geometry, a refused or crashed one as missing the bar); over those
    rendered: FLIP median, 90th percentile, and how many are within :data:`FLIP_BAR`."""
    outcomes = ("rendered", "refused", "crashed", "timeout")
    geometry = [r for r in records if has_geometry(r)]
    rendered = [r for r in geometry if r["outcome"] == "rendered" and r.get("flip") is not None]
    flips = [r["flip"] for r in rendered]
    at_bar = sum(r["iou"] >= IOU_BAR for r in rendered)
    return {
        "assets": len(records),
        "outcomes": {o: sum(r["outcome"] == o for r in records) for o in outcomes},
        "with_geometry": len(geometry),
        "rendered_with_geometry": len(rendered),
        "iou_at_bar": at_bar,
        "iou_share": at_bar / len(geometry) if geometry else None,

        "flip_median": _percentile(flips, 50),
        "flip_p90": _percentile(flips, 90),
        "flip_within": sum(f <= FLIP_BAR for f in flips),
        "render_ms_median": _percentile([r["ms"] for r in rendered if r.get("ms") is not None], 50),
    }


def run(corpus: Path, out: Path, *, pipelines: Sequence[str] = PIPELINES, only: Sequence[str] = (), profile: str | Path | None = None,
        size: int = DEFAULT_SIZE, timeout: float = DEFAULT_TIMEOUT, progress=None, python: str | None = None) -> dict[str, Any]:
    """Render and compare every asset of ``corpus`` for each pipeline; write ``out/conformance.json`` and ``out/index.html``.

    ``profile``: a profile name or TOML (default: ``desktop`` at ``size``
    squared, written as a user profile into ``out``); the render size is
    what the profile's back buffer is, and the thumbnails are resized to it.
    Returns the JSON document: ``{"size", "profile", "pipelines": {P: {"assets":
    [record], "summary": summarize(records)}}}``; a record has ``name``,
    ``outcome``, ``message``, ``iou``, ``flip``, ``ms``, ``time`` and ``images``
    (paths relative to ``out``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    assets = find_assets(corpus, only)
    profile_ref = str(profile) if profile else str(write_profile(out, size))
    if profile_ref.lower().endswith(".toml"):  # a file: absolute, as the children run elsewhere; else a profile name
        profile_ref = str(Path(profile_ref).resolve())
    size = _profile_size(profile_ref, size)
    doc: dict[str, Any] = {"corpus": str(corpus), "size": size, "profile": profile_ref, "pipelines": {}}
    total, done = len(assets) * len(pipelines), 0
    with tempfile.TemporaryDirectory(prefix="passkit-conformance-") as scratch:
        for pipeline in pipelines:
            records = []
            for index, (name, asset, thumb) in enumerate(assets):
                work = Path(scratch) / pipeline / f"{index:04d}"
                record = {"name": name, **render_asset(asset, work, pipeline, profile_ref, timeout, python)}
                if record["outcome"] == "rendered":
                    try:
                        compare_render(record, thumb, work, size)
                    except Exception as err:  # an unreadable result is passkit's failure, not the harness's
                        record.update(outcome="crashed", message=f"result unreadable: {err}")
                record["images"] = _keep_images(work, out / "images" / pipeline, _slug(name))
                record["images"] = {k: os.path.relpath(v, out).replace(os.sep, "/") for k, v in record["images"].items()}
                records.append(record)
                done += 1
                if progress:
                    progress(done, total, pipeline, record)
            doc["pipelines"][pipeline] = {"assets": records, "summary": summarize(records)}

    (out / "conformance.json").write_text(json.dumps(_finite(doc), indent=1) + "\n")
    write_html(out, doc)
    return doc


def rebuild(out: Path) -> dict[str, Any]:
    """Re-read ``out/conformance.json``, recompute each pipeline's summary, rewrite it and ``out/index.html``."""
    out = Path(out)
    doc = json.loads((out / "conformance.json").read_text())
    for part in doc["pipelines"].values():
        part["summary"] = summarize(part["assets"])
    (out / "conformance.json").write_text(json.dumps(_finite(doc), indent=1) + "\n")
    write_html(out, doc)
    return doc


def _profile_size(profile: str, fallback: int) -> int:
    """The back-buffer width of a profile (a TOML path or a name), through passkit's resolver; ``fallback`` when it
    does not resolve (the renders then refuse it, each with passkit's line)."""
    from passkit.core.registry import build_registry

    try:
        resolved = build_registry().profiles.resolve(str(profile))
    except Exception:
        return fallback
    w, h = resolved.backbuffer
    if w != h:
        raise SystemExit(f"conformance: profile {profile} is {w}x{h}; the thumbnails are square")
    return int(w)


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _keep_images(work: Path, folder: Path, stem: str) -> dict[str, str]:
    """Move the comparison pictures out of the scratch folder; {kind: path}."""
    kept = {}
    for kind in ("storm", "passkit", "flip"):
        src = work / f"{kind}.png"
        if src.exists():
            folder.mkdir(parents=True, exist_ok=True)
            dst = folder / f"{stem}.{kind}.png"
            dst.write_bytes(src.read_bytes())
            kept[kind] = str(dst)
    return kept


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["_child"]:
        return _child(*argv[1:5])
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("corpus", type=Path, help="the corpus folder (a checkout of usd-wg/assets)")
    parser.add_argument("--out", type=Path, required=True, help="folder for conformance.json, index.html and images")
    parser.add_argument("--only", action="append", default=[], help="shell pattern on the asset's path in the corpus (repeatable)")
    parser.add_argument("--pipeline", action="append", choices=None, help="lpp, forward (repeatable; default both)")
    parser.add_argument("--profile", help="profile name or TOML (default: desktop at --size squared)")
    parser.add_argument("--size", type=int, default=DEFAULT_SIZE, help=f"square render size (default {DEFAULT_SIZE})")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help=f"seconds per render (default {DEFAULT_TIMEOUT:g})")
    parser.add_argument("--markdown", type=Path, help="also write the tables as Markdown to this file (docs/conformance.md's generated part)")
    parser.add_argument("--report-only", action="store_true", help="render nothing: rebuild the summaries, index.html and --markdown from DIR/conformance.json")
    args = parser.parse_args(argv)
    if args.report_only:
        doc = rebuild(args.out)
        if args.markdown:
            update_markdown(args.markdown, doc)
        return 0
    if not args.corpus.is_dir():
        parser.error(f"{args.corpus}: not a folder")

    def progress(done, total, pipeline, record):
        extra = "" if record["outcome"] != "rendered" else f" IoU {record['iou']:.3f} FLIP {record['flip']:.3f}"
        print(f"[{done}/{total}] {pipeline} {record['name']}: {record['outcome']}{extra}", file=sys.stderr, flush=True)

    doc = run(args.corpus, args.out, pipelines=args.pipeline or PIPELINES, only=args.only, profile=args.profile,
              size=args.size, timeout=args.timeout, progress=progress)
    if args.markdown:
        update_markdown(args.markdown, doc)
    for pipeline, part in doc["pipelines"].items():
        print(f"{pipeline}: {json.dumps(_finite(part['summary']))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
