"""A peer renderer: the same scene content drawn by pyrender (offscreen, EGL), timed like ours.

    python benchmarks/peer_pyrender.py --json OUT.json [--stage S] [--frames N]

``benchmarks/run.py`` runs this in a child process (pyrender makes its own EGL
context current, which must not meet passkit's moderngl context) and puts the
result beside passkit's numbers. pyrender is an optional extra
(``pip install -e '.[bench]'``), never a runtime dependency; when it cannot be
imported or cannot render here, the JSON records ``"ok": false`` and the exact
error, and the exit status is still 0.

Content: passkit's own extraction (``Session.scene_at``: the stage modifiers run,
foot IK included, then ``extract_scene``) at the stage's start time code. Every
extracted mesh (skinned ones posed on the CPU by ``Skin.skin_points`` /
``skin_normals``, the numpy twin of the GPU path) becomes a ``pyrender.Mesh``
of one ``Primitive`` per part at the mesh's world matrix, with a
``MetallicRoughnessMaterial`` (base colour = diffuse, metallic 0, passkit's
roughness). DistantLight -> ``DirectionalLight`` (its -Z the light's travel
direction, as in UsdLux), SphereLight -> ``PointLight``, DomeLight ->
``Scene.ambient_light``. pyrender's BRDF divides the diffuse term by pi and
passkit's light colour is "what a white Lambertian surface facing the light
shows", so intensity = pi * max(colour) and colour = colour / max(colour).
The camera is passkit's projection matrix (``Camera.projection`` at the back
buffer's aspect) and pose (inverse view). Rendered at the back-buffer size.

Differences recorded in the JSON (``limits``), not hidden:

* light cap: pyrender uniforms hold ``pyrender.constants.MAX_N_LIGHTS = 4``
  lights *per type* by default and keeps the 4 nearest to each mesh node
  beyond that; we raise it by setting the module global
  ``pyrender.renderer.MAX_N_LIGHTS`` (the name ``Renderer._compute_max_n_lights``
  reads; it was imported from ``pyrender.constants``) to the largest per-type
  count before the first render, and measure how many pixels the raise changes;
* point lights fall off as pyrender's ``intensity / d^2`` with no range:
  ``passkit:range`` / ``falloffExponent`` cannot be expressed, so the shading
  differs even with equal content;
* no point-light shadows (``RenderFlags.SHADOWS_POINT`` raises
  ``NotImplementedError``; the exact message is recorded); directional shadows
  are all-or-nothing (``SHADOWS_DIRECTIONAL`` maps every DistantLight at
  2048^2), so the shadowed variant does more shadow work than passkit (one
  light, 4 x 256^2 cascades);
* no frustum culling, no HDR post (bloom, tone map), one forward pass at the
  back-buffer size (passkit lights at the internal size and upsamples);
* ``OffscreenRenderer.render`` reads colour and depth back every frame: that
  read-back is the frame's synchronisation (passkit's frames end in ``glFinish``
  without a read-back), so it is inside pyrender's frame time;
* pyrender 0.1.45 predates NumPy 2: its shadow-map code uses ``np.infty``, so
  the alias is restored (``np.infty = np.inf``) when missing, and recorded in
  ``compat_shims``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
import traceback
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_STAGE = ROOT / "stages" / "iphone_demo.usda"


def _frame(direction):
    """A rotation whose +Z is ``direction`` (pyrender lights shine along their -Z)."""
    import numpy as np

    from passkit.model import basis_from_direction

    pose = np.eye(4)
    pose[:3, :3] = basis_from_direction(direction).T  # columns x, y, z
    return pose


def _colour(c) -> tuple[list[float], float]:
    import numpy as np

    c = np.asarray(c, np.float64)
    peak = float(c.max())
    if peak <= 0:
        return [1.0, 1.0, 1.0], 0.0
    return (c / peak).tolist(), math.pi * peak


def build(stage: Path):
    """(pyrender.Scene, camera node, passkit scene, back-buffer size) for ``stage``."""
    import numpy as np
    import pyrender

    from passkit.core.renderer import Session

    session = Session(str(stage))
    scene = session.scene_at(session.default_time())
    width, height = session.profile.backbuffer
    peer = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 1.0], ambient_light=np.asarray(scene.ambient, np.float64))
    materials = {}
    for m in scene.meshes:
        positions, normals = m.positions, m.normals
        if m.skin is not None:
            positions, normals = m.skin.skin_points(positions), m.skin.skin_normals(normals)
        prims = []
        for part in m.parts:
            if not part.indices.size:
                continue
            mat = part.material
            key = (id(mat), m.double_sided)
            if key not in materials:
                materials[key] = pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=[*np.asarray(mat.diffuse_color, float).tolist(), 1.0],
                    metallicFactor=0.0, roughnessFactor=float(mat.roughness), doubleSided=bool(m.double_sided),
                )
            prims.append(pyrender.Primitive(
                positions=np.asarray(positions, np.float32), normals=np.asarray(normals, np.float32),
                indices=np.asarray(part.indices, np.uint32).reshape(-1, 3), material=materials[key],
            ))
        if prims:
            peer.add(pyrender.Mesh(primitives=prims), pose=np.asarray(m.world, np.float64))
    for light in scene.lights:
        if light.kind == "distant":
            colour, intensity = _colour(light.color)
            peer.add(pyrender.DirectionalLight(color=colour, intensity=intensity), pose=_frame(light.direction))
        elif light.kind == "point":
            colour, intensity = _colour(light.color)
            pose = np.eye(4)
            pose[:3, 3] = light.position
            peer.add(pyrender.PointLight(color=colour, intensity=intensity), pose=pose)

    class PasskitCamera(pyrender.camera.Camera):
        """passkit's projection matrix as it is (pyrender looks down -Z, as passkit's view space)."""

        def __init__(self, projection, znear, zfar):
            super().__init__(znear=znear, zfar=zfar)
            self.projection = np.asarray(projection, np.float64)

        def get_projection_matrix(self, width=None, height=None):
            return self.projection

    cam = scene.camera
    node = peer.add(PasskitCamera(cam.projection(width / height), cam.near, cam.far), pose=np.linalg.inv(cam.view))
    return peer, node, scene, (width, height)


def time_frames(renderer, peer, flags: int, frames: int, warmup: int) -> dict:
    for _ in range(warmup):
        renderer.render(peer, flags=flags)
    ms, cpu = [], []
    for _ in range(frames):
        t0, c0 = time.perf_counter(), time.thread_time()
        renderer.render(peer, flags=flags)  # returns colour + depth read back: the sync point
        ms.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
    med = statistics.median(ms)
    q = statistics.quantiles(ms, n=20) if len(ms) >= 2 else [med, med]
    return {"frames": frames, "frame_ms": med, "frame_ms_p5": q[0], "frame_ms_p95": q[-1], "fps": 1000.0 / med, "cpu_ms": statistics.median(cpu)}


def _variant(out: dict, label: str, renderer, peer, flags: int, frames: int, warmup: int, log) -> None:
    try:
        out["variants"][label] = res = time_frames(renderer, peer, flags, frames, warmup)
        log(f"  pyrender {label:22} frame {res['frame_ms']:8.2f} ms  (issuing thread CPU {res['cpu_ms']:.2f} ms)")
    except Exception as err:  # noqa: BLE001 - recorded, the other variants go on
        out["variants"][label] = {"error": f"{type(err).__name__}: {err}"}
        log(f"  pyrender {label:22} failed: {type(err).__name__}: {err}")


def run(stage: Path = DEFAULT_STAGE, frames: int = 30, warmup: int = 3, shadows: bool = True, log=print) -> dict:
    out: dict = {"ok": False, "stage": str(stage), "python": platform.python_version(), "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM")}
    try:
        import pyrender
        import pyrender.constants
        import pyrender.renderer
    except Exception as err:  # noqa: BLE001 - the benchmark records why the peer is missing
        out["error"] = f"import pyrender: {type(err).__name__}: {err}"
        return out
    out["pyrender_version"] = getattr(pyrender, "__version__", "?")
    try:
        import numpy as np
        from OpenGL import GL

        out["compat_shims"] = []
        if not hasattr(np, "infty"):  # pyrender 0.1.45's shadow-map code uses the alias NumPy 2.0 removed
            np.infty = np.inf
            out["compat_shims"].append("numpy.infty = numpy.inf (pyrender 0.1.45 shadow mapping uses the alias NumPy 2.0 removed)")

        default_cap = pyrender.constants.MAX_N_LIGHTS
        peer, _, scene, (w, h) = build(stage)
        counts = {
            "directional": sum(1 for l in scene.lights if l.kind == "distant"),
            "point": sum(1 for l in scene.lights if l.kind == "point"),
            "ambient (DomeLight)": sum(1 for l in scene.lights if l.kind == "dome"),
        }
        out.update(width=w, height=h, triangles=scene.triangle_count, meshes=len(scene.meshes), lights=counts)
        renderer = pyrender.OffscreenRenderer(w, h)
        out["renderer"] = GL.glGetString(GL.GL_RENDERER).decode()
        flags = pyrender.RenderFlags.NONE
        capped, _ = renderer.render(peer, flags=flags)  # default cap: 4 per type, nearest to each mesh
        cap = max(default_cap, counts["directional"], counts["point"])
        pyrender.renderer.MAX_N_LIGHTS = cap  # the global _compute_max_n_lights reads
        full, _ = renderer.render(peer, flags=flags)  # new defines -> a new program with every light
        try:  # what the shader was compiled for (a private helper of pyrender's Renderer; informative only)
            in_shader = list(renderer._renderer._compute_max_n_lights(flags))
        except Exception as err:  # noqa: BLE001
            in_shader = f"unknown ({type(err).__name__}: {err})"
        changed = float(np.mean(np.any(np.abs(full.astype(int) - capped.astype(int)) > 2, axis=-1)))
        out["light_cap"] = {
            "default_per_type": default_cap,
            "raised_to": cap,
            "how": f"pyrender.renderer.MAX_N_LIGHTS = {cap} (default pyrender.constants.MAX_N_LIGHTS = {default_cap}, read by Renderer._compute_max_n_lights)",
            "shader_max_lights [directional, spot, point]": in_shader,
            "pixels_changed_by_raising_cap": changed,
        }
        log(f"  pyrender {out['pyrender_version']}: {counts}, cap {default_cap} -> {cap}; {100 * changed:.1f} % of pixels change with every light")
        out["variants"] = {}
        _variant(out, "no shadows", renderer, peer, flags, frames, warmup, log)
        if shadows:
            _variant(out, "directional shadows", renderer, peer, flags | pyrender.RenderFlags.SHADOWS_DIRECTIONAL, frames, warmup, log)
        try:
            renderer.render(peer, flags=flags | pyrender.RenderFlags.SHADOWS_POINT)
            out["point_shadows"] = "rendered"
        except Exception as err:  # noqa: BLE001 - recorded: the peer's documented limit
            out["point_shadows"] = f"{type(err).__name__}: {err}"
        renderer.delete()
        out["limits"] = [
            f"{default_cap} lights per type by default (nearest to each mesh node kept); raised to {cap} as above",
            "point lights: intensity / d^2, no range or falloff exponent (passkit: saturate(1 - d/range)^exponent)",
            f"point-light shadows: {out['point_shadows']}",
            "directional shadows are all-or-nothing: SHADOWS_DIRECTIONAL maps every DistantLight at 2048^2",
            "no frustum culling, no HDR post; one forward pass at the back-buffer size; colour + depth read back per frame",
        ]
        out["ok"] = True
    except Exception as err:  # noqa: BLE001 - recorded, the suite goes on
        out["error"] = f"{type(err).__name__}: {err}"
        out["traceback"] = traceback.format_exc(limit=6)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", type=Path, default=DEFAULT_STAGE)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--no-shadows", action="store_true", help="skip the SHADOWS_DIRECTIONAL variant")
    ap.add_argument("--json", type=Path, required=True, help="write the result here")
    args = ap.parse_args(argv)
    res = run(args.stage, args.frames, args.warmup, not args.no_shadows, log=lambda s: print(s, file=sys.stderr))
    from passkit.core.output.image import write_text_atomic

    write_text_atomic(str(args.json), json.dumps(res, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
