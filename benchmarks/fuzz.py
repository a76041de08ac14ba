"""Fuzz passkit with seeded mutations of the sample stages and test assets; a table of outcomes by kind.

    python benchmarks/fuzz.py --cases 2000 --seed 1          # the long run (writes results/fuzz.{json,md})
    python benchmarks/fuzz.py --cases 60 --seed 7 --keep DIR # keep the case files

Each case is one mutation, at the USD level (an attribute the extraction reads: points,
indices, counts, primvars and their interpolation, normals, transforms, skinning
influences, lights, cameras, materials and textures, render settings) or at the byte
level (a truncated or byte-flipped usda/usdc). The case is rendered with
``passkit.cli.main`` in a worker process (small images, EXR output; a worker that
dies, say of a segfault in native code, is replaced and the case counted) and must end
one of two ways:

* **rendered**: exit 0, the image written, every pixel finite (warnings allowed);
* **refused**: exit 2 or 3 with exactly one ``passkit: error:`` line that names the
  case's file or a prim, and no output file.

Anything else is a failure: ``crash`` (an exception escaped, or another exit status),
``hang`` (past the time limit), ``partial`` (an output or temporary file left by a
refusal), ``vague`` (a refusal that names neither file nor prim), ``modified`` (the
input file changed). ``tests/test_fuzz.py`` runs a fixed corpus of these cases.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import random
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdSkel, Vt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import ROOT, write_results  # noqa: E402

SEEDS = [
    ROOT / "stages" / "basic.usda",
    ROOT / "stages" / "lights_3.usda",
    ROOT / "stages" / "footik_demo.usda",
    ROOT / "stages" / "sh_demo.usda",
    ROOT / "tests" / "data" / "common" / "teapot.usda",
    ROOT / "tests" / "data" / "common" / "animated_cube_translation.usda",
    ROOT / "tests" / "data" / "openusd_skel_skinningquery" / "jointInfluences.usda",
]
PROFILE = 'inherits = "desktop"\n[resolution]\nbackbuffer = [48, 32]\ninternal = [48, 32]\n'
TIME_LIMIT_S = 60
BAD_FLOATS = (float("nan"), float("inf"), -float("inf"), 1e38, -1e38, 0.0, -1.0, 1e-38)


@dataclass
class Case:
    index: int
    kind: str
    seed_file: str
    target: str  # the prim (or file) the mutation touched
    path: str = ""  # the mutated stage on disk


@dataclass
class Outcome:
    index: int
    kind: str
    status: str  # rendered | refused | crash | hang | partial | vague | modified
    detail: str
    seconds: float


# -- USD-level mutations: each edits the stage's root layer and returns the prim it touched -------


def _prims(stage, schema):
    return [p for p in stage.Traverse() if p.IsA(schema)]


def _pick(rng, items):
    return items[rng.randrange(len(items))] if items else None


def _mesh(stage, rng):
    return _pick(rng, _prims(stage, UsdGeom.Mesh))


def points(stage, rng):
    mesh = _mesh(stage, rng)
    if mesh is None:
        return None
    attr = UsdGeom.Mesh(mesh).GetPointsAttr()
    pts = np.array(attr.Get() or [], np.float64).reshape(-1, 3)
    if len(pts):
        how = rng.randrange(3)
        if how == 0:
            pts[rng.randrange(len(pts)), rng.randrange(3)] = rng.choice(BAD_FLOATS)
        elif how == 1:
            pts = pts[: rng.randrange(len(pts))]  # fewer points than the indices use
        else:
            pts = pts * rng.choice((0.0, 1e30, -1.0))
    attr.Set(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)) if len(pts) else Vt.Vec3fArray())
    return mesh


def topology(stage, rng):
    mesh = _mesh(stage, rng)
    if mesh is None:
        return None
    m = UsdGeom.Mesh(mesh)
    counts, indices = list(m.GetFaceVertexCountsAttr().Get() or []), list(m.GetFaceVertexIndicesAttr().Get() or [])
    how = rng.randrange(5)
    if how == 0 and indices:
        indices[rng.randrange(len(indices))] = rng.choice((-1, 10**6, len(indices)))
    elif how == 1 and counts:
        counts[rng.randrange(len(counts))] = rng.choice((0, 1, 2, 100, -3))
    elif how == 2:
        counts, indices = [], []
    elif how == 3 and counts:
        counts = counts[:-1]
    else:
        indices = indices[: max(0, len(indices) - 1)]
    m.GetFaceVertexCountsAttr().Set(counts)
    m.GetFaceVertexIndicesAttr().Set(indices)
    return mesh


def primvars(stage, rng):
    mesh = _mesh(stage, rng)
    if mesh is None:
        return None
    m = UsdGeom.Mesh(mesh)
    n = rng.choice((0, 1, 3, 7, 1000))
    how = rng.randrange(4)
    if how == 0:
        m.CreateNormalsAttr([(0.0, 1.0, 0.0)] * n)
        m.SetNormalsInterpolation(rng.choice((UsdGeom.Tokens.vertex, UsdGeom.Tokens.faceVarying, UsdGeom.Tokens.uniform, UsdGeom.Tokens.constant)))
    elif how == 1:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, rng.choice((UsdGeom.Tokens.vertex, UsdGeom.Tokens.faceVarying)))
        pv.Set([(rng.choice(BAD_FLOATS), 0.5)] * n)
    elif how == 2:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, rng.choice((UsdGeom.Tokens.vertex, UsdGeom.Tokens.uniform, UsdGeom.Tokens.constant)))
        pv.Set([(rng.choice(BAD_FLOATS), 0.5, 0.5)] * n)
        if rng.random() < 0.5:
            pv.SetIndices(Vt.IntArray([rng.choice((0, -1, 99))] * 3))
    else:
        m.CreateNormalsAttr([(rng.choice(BAD_FLOATS), 0.0, 0.0)] * len(m.GetPointsAttr().Get() or []))
    return mesh


def transforms(stage, rng):
    prim = _pick(rng, _prims(stage, UsdGeom.Xformable))
    if prim is None:
        return None
    xf = UsdGeom.Xformable(prim)
    how = rng.randrange(3)
    if how == 0:
        xf.AddScaleOp(opSuffix="fuzz").Set(Gf.Vec3f(*(rng.choice((0.0, 1e30, -1.0, float("nan"))) for _ in range(3))))
    elif how == 1:
        xf.AddTranslateOp(opSuffix="fuzz").Set(Gf.Vec3d(rng.choice(BAD_FLOATS), 0, 0))
    else:
        xf.AddTransformOp(opSuffix="fuzz").Set(Gf.Matrix4d(0.0))
    return prim


def lights(stage, rng):
    light = _pick(rng, [p for p in stage.Traverse() if p.HasAPI(UsdLux.LightAPI)])
    if light is None:
        light = UsdLux.SphereLight.Define(stage, "/FuzzLight").GetPrim()
    api = UsdLux.LightAPI(light)
    how = rng.randrange(5)
    if how == 0:
        api.CreateIntensityAttr(rng.choice(BAD_FLOATS))
    elif how == 1:
        api.CreateExposureAttr(rng.choice((1e6, -1e6, float("nan"), 300.0)))
    elif how == 2:
        api.CreateColorAttr(Gf.Vec3f(rng.choice(BAD_FLOATS), 1.0, 1.0))
    elif how == 3:
        for name in ("inputs:radius", "inputs:width", "inputs:angle", "inputs:length"):
            attr = light.GetAttribute(name)
            if attr:
                attr.Set(rng.choice(BAD_FLOATS))
    else:
        light.CreateAttribute("passkit:range", Sdf.ValueTypeNames.Float).Set(rng.choice(BAD_FLOATS))
        light.CreateAttribute("passkit:falloffExponent", Sdf.ValueTypeNames.Float).Set(rng.choice(BAD_FLOATS))
    return light


def cameras(stage, rng):
    cam = _pick(rng, _prims(stage, UsdGeom.Camera))
    if cam is None:
        cam = UsdGeom.Camera.Define(stage, "/FuzzCam").GetPrim()
    c = UsdGeom.Camera(cam)
    how = rng.randrange(4)
    if how == 0:
        c.CreateFocalLengthAttr(rng.choice(BAD_FLOATS))
    elif how == 1:
        c.CreateHorizontalApertureAttr(rng.choice(BAD_FLOATS))
    elif how == 2:
        c.CreateClippingRangeAttr(Gf.Vec2f(rng.choice((10.0, 0.0, -1.0, float("nan"))), rng.choice((0.1, 0.0, float("inf")))))
    else:
        c.CreateExposureAttr(rng.choice((1e6, -1e6, float("nan"))))
    return cam


def materials(stage, rng):
    shader = _pick(rng, [p for p in stage.Traverse() if p.IsA(UsdShade.Shader)])
    if shader is None:
        return None
    s = UsdShade.Shader(shader)
    how = rng.randrange(3)
    if how == 0:
        name = rng.choice(("roughness", "metallic", "opacity", "opacityThreshold", "ior"))
        s.CreateInput(name, Sdf.ValueTypeNames.Float).Set(rng.choice(BAD_FLOATS))
    elif how == 1:
        s.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(rng.choice(BAD_FLOATS), 0, 0))
    else:
        tex = UsdShade.Shader.Define(stage, shader.GetPath().GetParentPath().AppendChild("FuzzTexture"))
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(rng.choice(("missing.png", "corrupt.png", "")))
        s.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    return shader


def skinning(stage, rng):
    mesh = _pick(rng, [p for p in _prims(stage, UsdGeom.Mesh) if p.HasAPI(UsdSkel.BindingAPI)])
    if mesh is None:
        return None
    binding = UsdSkel.BindingAPI(mesh)
    how = rng.randrange(3)
    indices, weights = binding.GetJointIndicesPrimvar(), binding.GetJointWeightsPrimvar()
    if not isinstance(indices.Get() if indices else None, Vt.IntArray) or not isinstance(weights.Get() if weights else None, Vt.FloatArray):
        return None  # influences of another type (an unregistered value): nothing this mutation knows how to edit
    if how == 0 and indices:
        values = list(indices.Get() or [0])
        values[rng.randrange(len(values))] = rng.choice((-1, 999))
        indices.Set(values)
    elif how == 1 and weights:
        values = list(weights.Get() or [1.0])
        values[rng.randrange(len(values))] = rng.choice(BAD_FLOATS)
        weights.Set(values)
    elif indices:
        indices.Set(list(indices.Get() or [0])[:-1])
    return mesh


def render_settings(stage, rng):
    prim = stage.DefinePrim("/Render/FuzzSettings", "RenderSettings")
    how = rng.randrange(3)
    if how == 0:
        prim.CreateAttribute("passkit:profile", Sdf.ValueTypeNames.String).Set(rng.choice(("nope", "", "../x.toml")))
    elif how == 1:
        prim.CreateAttribute("passkit:pipeline", Sdf.ValueTypeNames.String).Set(rng.choice(("nope", "")))
    else:
        prim.CreateAttribute("passkit:post:exposure", Sdf.ValueTypeNames.String).Set("loud")
    return prim


USD_KINDS = {f.__name__: f for f in (points, topology, primvars, transforms, lights, cameras, materials, skinning, render_settings)}
BYTE_KINDS = ("truncate", "flip")


def make_case(index: int, seed: int, folder: Path) -> Case:
    """Case ``index`` of the run seeded ``seed``: the same inputs give the same file."""
    rng = random.Random(seed * 1_000_003 + index)
    source = SEEDS[rng.randrange(len(SEEDS))]
    kinds = [*USD_KINDS, *BYTE_KINDS]
    kind = kinds[rng.randrange(len(kinds))]
    stage = Usd.Stage.Open(str(source))
    stage.SetEditTarget(stage.GetRootLayer())
    suffix = ".usdc" if kind in BYTE_KINDS and rng.random() < 0.5 else ".usda"
    path = folder / f"case_{index:05d}_{kind}{suffix}"
    if kind in BYTE_KINDS:
        stage.Export(str(path))  # flattened: asset paths anchored, no sublayer to resolve
        data = bytearray(path.read_bytes())
        if kind == "truncate":
            data = data[: rng.randrange(max(1, len(data)))]
        else:
            for _ in range(rng.randint(1, 8)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        path.write_bytes(bytes(data))
        return Case(index, kind, source.name, path.name, str(path))
    target = USD_KINDS[kind](stage, rng)
    stage.Export(str(path))
    return Case(index, kind, source.name, str(target.GetPath()) if target is not None else "", str(path))


# -- running one case ----------------------------------------------------------------------------


class _Timeout(BaseException):
    pass


def _alarm(signum, frame):
    raise _Timeout


def run_case(case: Case, profile: str, out: Path, time_limit: float = TIME_LIMIT_S) -> Outcome:
    from passkit.cli import main
    from passkit.core.output.image import read_image

    out.mkdir(parents=True, exist_ok=True)
    image = out / f"case_{case.index:05d}.exr"
    digest = hashlib.sha256(Path(case.path).read_bytes()).hexdigest()
    stderr = io.StringIO()
    start = time.perf_counter()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, time_limit)
    status, detail = "", ""
    try:
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["render", case.path, "-o", str(image), "--profile", profile, "--frame", "1"])
    except _Timeout:
        status, detail = "hang", f"past {time_limit:g} s"
    except BaseException as err:  # noqa: BLE001 - anything escaping the CLI is the finding
        status, detail = "crash", f"{type(err).__name__}: {err}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    seconds = time.perf_counter() - start
    lines = [ln for ln in stderr.getvalue().splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("passkit: error:")]
    leftovers = [p.name for p in out.iterdir() if p.name != image.name]
    if not status:
        if hashlib.sha256(Path(case.path).read_bytes()).hexdigest() != digest:
            status, detail = "modified", "the input stage changed"
        elif rc == 0:
            if not image.is_file():
                status, detail = "crash", "exit 0 without an image"
            else:
                pixels, _ = read_image(str(image))
                status = "rendered" if np.isfinite(pixels).all() else "crash"
                detail = f"{sum(ln.startswith('passkit: warning:') for ln in lines)} warnings" if status == "rendered" else "non-finite pixels"
        elif rc in (2, 3):
            names = Path(case.path).name in errors[0] or "/" in errors[0] if errors else False
            if image.exists() or leftovers:
                status, detail = "partial", ", ".join([image.name] * image.exists() + leftovers)
            elif len(errors) != 1 or any("Traceback" in ln for ln in lines):
                status, detail = "crash", f"{len(errors)} error lines"
            elif not names:
                status, detail = "vague", errors[0]
            else:
                status, detail = "refused", errors[0][len("passkit: error: "):]
        else:
            status, detail = "crash", f"exit {rc}: {lines[-1] if lines else ''}"
    for p in out.iterdir():
        p.unlink()
    return Outcome(case.index, case.kind, status, detail[:300], seconds)


FAILURES = ("crash", "hang", "partial", "vague", "modified")


class Worker:
    """A child process that runs cases one after another (``fuzz.py --worker``), restarted after it dies.

    A case that kills it (a segfault in native code, which no Python handler survives) or outlives
    ``time_limit`` plus a margin is that case's outcome; the next case gets a fresh child.
    """

    def __init__(self, profile: Path, out: Path, time_limit: float):
        self.args = [sys.executable, str(Path(__file__).resolve()), "--worker", str(profile), str(out), str(time_limit)]
        self.time_limit = time_limit
        self.proc: subprocess.Popen | None = None

    def _start(self) -> None:
        self.proc = subprocess.Popen(self.args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, bufsize=1)

    def run(self, case: Case) -> Outcome:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        start = time.perf_counter()
        self.proc.stdin.write(json.dumps(asdict(case)) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], self.time_limit + 30)
        line = self.proc.stdout.readline() if ready else ""
        if line:
            return Outcome(**json.loads(line))
        if not ready:
            self.proc.kill()
            self.proc.wait()
            self.proc = None
            return Outcome(case.index, case.kind, "hang", "the worker did not answer", time.perf_counter() - start)
        code = self.proc.wait()
        self.proc = None
        what = f"signal {-code} ({signal.Signals(-code).name})" if code < 0 else f"exit {code}"
        return Outcome(case.index, case.kind, "crash", f"the process died: {what}", time.perf_counter() - start)

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait()


def worker(profile: str, out: str, time_limit: float) -> int:
    """The child side of :class:`Worker`: one case per line in, one outcome per line out."""
    for line in sys.stdin:
        case = Case(**json.loads(line))
        print(json.dumps(asdict(run_case(case, profile, Path(out), time_limit))), flush=True)
    return 0


def run(cases: int, seed: int, keep: Path | None = None, time_limit: float = TIME_LIMIT_S) -> dict:
    """Cases ``0 .. cases - 1`` of the run seeded ``seed``: outcomes by kind, and every failure."""
    return {"cases": cases, "seed": seed, **run_pairs([(seed, i) for i in range(cases)], keep, time_limit)}


def run_pairs(pairs: list[tuple[int, int]], keep: Path | None = None, time_limit: float = TIME_LIMIT_S) -> dict:
    """The cases named by (seed, index), e.g. the ones earlier runs found (tests/test_fuzz.py)."""
    folder = Path(tempfile.mkdtemp(prefix="passkit-fuzz-")) if keep is None else keep
    folder.mkdir(parents=True, exist_ok=True)
    profile = folder / "fuzz_profile.toml"
    profile.write_text(PROFILE)
    outcomes = []
    child = Worker(profile, folder / "out", time_limit)
    try:
        for seed, index in pairs:
            case = make_case(index, seed, folder)
            outcomes.append((case, child.run(case)))
            if keep is None:
                Path(case.path).unlink()
    finally:
        child.close()
        if keep is None:
            shutil.rmtree(folder, ignore_errors=True)
    by_kind: dict[str, Counter] = defaultdict(Counter)
    for _, outcome in outcomes:
        by_kind[outcome.kind][outcome.status] += 1
    return {
        "by_kind": {k: dict(v) for k, v in sorted(by_kind.items())},
        "failures": [{**asdict(c), **asdict(o)} for c, o in outcomes if o.status in FAILURES],
        "seconds_p95": float(np.percentile([o.seconds for _, o in outcomes], 95)) if outcomes else 0.0,
    }


def markdown(results: dict) -> str:
    statuses = ["rendered", "refused", *FAILURES]
    lines = [
        f"# Fuzz: {results['cases']} cases, seed {results['seed']}",
        "",
        "| kind | " + " | ".join(statuses) + " |",
        "|---|" + "---:|" * len(statuses),
    ]
    total = Counter()
    for kind, counts in results["by_kind"].items():
        total.update(counts)
        lines.append(f"| {kind} | " + " | ".join(str(counts.get(s, 0)) for s in statuses) + " |")
    lines.append("| **all** | " + " | ".join(str(total.get(s, 0)) for s in statuses) + " |")
    lines += ["", f"95th percentile seconds per case: {results['seconds_p95']:.2f}", ""]
    for f in results["failures"][:50]:
        lines.append(f"* case {f['index']} ({f['kind']} of {f['seed_file']}, {f['target']}): {f['status']}: {f['detail']}")
    return "\n".join(lines) + "\n"


def main() -> int:
    if sys.argv[1:2] == ["--worker"]:
        return worker(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--keep", type=Path, help="write the case files here and keep them")
    args = parser.parse_args()
    results = run(args.cases, args.seed, args.keep)
    write_results(ROOT / "benchmarks" / "results", "fuzz", results, markdown)
    return 1 if results["failures"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
