"""The floor: what the frame's passes cost with nothing but their minimal work, on this machine.

    python benchmarks/floor.py [--stage S] [--profile P] [--frames N]

``benchmarks/run.py`` measures it in the same run as the real frame and prints
them side by side: per pass, real ms / floor ms shows how far each pass is from
this machine's limit for its targets and triangles.

The floor walks the *compiled* graph of the real pipeline (same passes, same
render targets at the same sizes and formats, the same aliasing: the graph's own
``GraphResources`` allocates them through ``Device``) and replaces each pass by
the least work of its kind, drawn into that pass's own framebuffers:

``fullscreen``
    a pass without mesh programs (deferred lights, shadow mask, blur, bloom,
    present): one full-screen triangle with a constant-colour fragment shader
    per colour framebuffer, i.e. one write of every target texel.
``geometry``
    a pass with a ``mesh`` program and colour targets (G-buffer, material,
    forward shading, blended surfaces): per colour framebuffer, clear and draw
    what the real pass draws, with a constant-colour fragment shader, the same
    view-projection (frustum culling included) and the same depth rule (a pass
    that creates its depth clears and writes it with ``<``; one that tests
    another pass's depth tests ``<=`` without writes). What the pass draws is
    recorded from one real frame on the floor's own allocation (before the
    timing): its ``SceneGeometry.draw`` calls become the opaque and masked parts
    of the visible meshes, its ``draw_blended`` calls the blended parts, back to
    front and blended over (premultiplied), and a pass that drew nothing in
    that frame (``forward.transparent`` on a stage without blended surfaces)
    has a floor of nothing; so has a full-screen pass that drew nothing
    (``shlight.dome`` without a DomeLight).
``casters``
    a depth-only mesh pass (the shadow map): the pass's own ``execute`` with
    every program swapped for the shared vertex path and an empty fragment
    shader, so the submission is the pass's own (same cascades, same casters
    per cascade, merged static casters). With a depth-texture atlas the real
    fragment shader is already empty, so this floor equals the pass; it is
    listed so the table accounts for it.

Trivial shaders go through passkit's shader translation (``load_program`` on the
core search path plus a temporary folder holding the two fragment shaders).
Each floor pass is timed with finish-and-clock (``glFinish``, clock, pass,
``glFinish``, clock), medians over ``frames``; ``floor_frame_ms`` is the median
of unsynchronised floor frames, comparable with ``bench``'s ``frame_ms``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import moderngl

from passkit.core.gpu.device import Device
from passkit.core.gpu.frame import GraphResources, PassContext, execute
from passkit.core.shader.dialect import CORE_SHADER_DIR
from passkit.core.gpu.geometry import SceneGeometry, attach_variants
from passkit.model import gl_matrix
from passkit.core.graph.compile import CompiledGraph, PassNode
from passkit.core.renderer import Session
from passkit.core.shader.dialect import load_program

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_STAGE = ROOT / "stages" / "iphone_demo.usda"
MESH_VERTEX = ("mesh", "mesh.vert.glsl")

FLAT_FRAG = "// floor: constant colour, the least a colour pass can write\nvoid main() {\n    FRAG_COLOR = vec4(0.5, 0.5, 0.5, 1.0);\n}\n"
EMPTY_FRAG = "// floor: depth only, nothing written\nvoid main() {\n}\n"


class DrawRecorder:
    """A ``SceneGeometry`` that notes which scene draws each pass calls, by the pass owning the program drawn with, and forwards every call."""

    def __init__(self, geometry: SceneGeometry, owners: dict[int, str]):
        self._geometry, self._owners = geometry, owners  # owners: id(program) -> pass name
        self.calls: dict[str, set[str]] = {}

    def __getattr__(self, name):
        return getattr(self._geometry, name)

    def _note(self, call: str, program) -> None:
        self.calls.setdefault(self._owners.get(id(program), ""), set()).add(call)

    def draw(self, program, *args, **kwargs):
        self._note("draw", program)
        return self._geometry.draw(program, *args, **kwargs)

    def draw_blended(self, program, *args, **kwargs):
        self._note("draw_blended", program)
        return self._geometry.draw_blended(program, *args, **kwargs)

    def fullscreen(self, program):
        self._note("fullscreen", program)
        return self._geometry.fullscreen(program)

    def shape(self, *args, **kwargs):
        return _RecordedShape(self._geometry.shape(*args, **kwargs), self)


class _RecordedShape:
    """An ``InstancedShape`` whose draws note the pass drawing it (light volumes)."""

    def __init__(self, shape, recorder: DrawRecorder):
        self._shape, self._recorder = shape, recorder

    def __getattr__(self, name):
        return getattr(self._shape, name)

    def draw(self, program, *args, **kwargs):
        self._recorder._note("shape", program)
        return self._shape.draw(program, *args, **kwargs)

    def draw_each(self, program, *args, **kwargs):
        self._recorder._note("shape", program)
        return self._shape.draw_each(program, *args, **kwargs)


def pass_kind(node: PassNode) -> str:
    mesh = any(decl.vertex in MESH_VERTEX for decl in node.programs.values())
    colour = any(color for color, _ in node.framebuffers.values())
    if mesh:
        return "geometry" if colour else "casters"
    return "fullscreen" if colour else "none"


class Floor:
    """The floor frame of one compiled graph, on its own allocation of the graph's targets."""

    def __init__(self, session: Session, graph: CompiledGraph, shader_dir: Path):
        self.session, self.graph = session, graph
        self.device = Device(session.profile)
        self.gl = self.device.gl
        self.resources = GraphResources(graph, self.device)
        self.geometry = SceneGeometry(self.device)
        caps = dict(session.profile.caps)
        search = [shader_dir, CORE_SHADER_DIR]

        def compile_(vertex: str, fragment: str, defines=None) -> moderngl.Program:
            vs, fs = load_program(vertex, fragment, search, defines or {}).translate("glsl_330", caps, pass_name="floor", profile=session.profile.name)
            return self.device.program("floor", f"{vertex}+{fragment}", vs, fs)

        def mesh_program(fragment: str) -> moderngl.Program:
            prog = compile_("mesh", fragment)
            attach_variants(prog, lambda defines: compile_("mesh", fragment, defines), "the floor")
            return prog

        self.flat_mesh = mesh_program("floor_flat")
        self.empty_mesh = mesh_program("floor_empty")
        self.flat_fullscreen = compile_("fullscreen", "floor_flat")
        self.kinds = {node.name: pass_kind(node) for node in graph.passes}
        for node in graph.passes:  # casters: the pass's own submission with trivial programs
            if self.kinds[node.name] == "casters":
                for name, decl in node.programs.items():
                    self.resources.programs[node.name, name] = self.empty_mesh if decl.vertex in MESH_VERTEX else compile_(decl.vertex, "floor_empty")
        self.draws: dict[str, set[str]] = {}  # pass -> the draws it made in the recorded frame ("draw", "draw_blended", "fullscreen", "shape")

    def record(self, scene) -> None:
        """Run one real frame on the floor's allocation and note the draws each pass makes (:class:`DrawRecorder`)."""
        owners = {id(prog): name for (name, _), prog in self.resources.programs.items()}
        recorder = DrawRecorder(self.geometry, owners)
        execute(self.graph, self.resources, recorder, scene)
        self.draws = recorder.calls

    def describe(self, node: PassNode) -> str:
        kind = self.kinds[node.name]
        fbs = [(color, depth) for color, depth in node.framebuffers.values()]
        size = lambda name: "{}x{}".format(*self.graph.resources[name].size)  # noqa: E731
        targets = [c for c, _ in fbs if c]
        if kind in ("fullscreen", "geometry") and node.name not in self.draws:
            return "nothing (the real pass drew nothing in this frame)"
        if kind == "fullscreen":
            n = len(targets)
            return f"{n} full-screen triangle{'s' if n > 1 else ''}, flat shader: " + ", ".join(f"{'+'.join(c)} {size(c[0])}" for c in targets)
        if kind == "geometry":
            draws = self.draws[node.name]
            what = " and ".join(w for call, w in (("draw", "the visible opaque and masked parts"), ("draw_blended", "the blended parts, back to front, blended")) if call in draws)
            return ", ".join(f"{what}, flat shader: {'+'.join(c)} {size(c[0])}" + (f", depth {'<' if d in node.creates else '<= (no writes)'}" if d else "") for c, d in fbs if c)
        if kind == "casters":
            return "the pass's own caster submission, empty fragment shader, into " + ", ".join(f"{d} {size(d)}" for _, d in fbs if d)
        return "nothing"

    def run_pass(self, node: PassNode, scene, view_proj) -> None:
        gl = self.gl
        kind = self.kinds[node.name]
        gl.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        if kind == "fullscreen":
            if node.name not in self.draws:
                return
            for fb, (color, _depth) in node.framebuffers.items():
                if color:
                    self.resources.framebuffers[node.name, fb].use()
                    self.geometry.fullscreen(self.flat_fullscreen)
        elif kind == "geometry":
            draws = self.draws.get(node.name, set())
            if not draws:
                return
            for fb, (color, depth) in node.framebuffers.items():
                if not color:
                    continue
                fbo = self.resources.framebuffers[node.name, fb]
                fbo.use()
                owns = depth is not None and depth in node.creates
                fbo.depth_mask = owns
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                if depth is not None:
                    gl.enable(moderngl.DEPTH_TEST)
                    gl.depth_func = "<" if owns else "<="
                self.flat_mesh["u_view_proj"].write(gl_matrix(view_proj))
                if "draw" in draws:
                    self.geometry.draw(self.flat_mesh, scene, materials=False, view_proj=view_proj)
                if "draw_blended" in draws:
                    gl.enable(moderngl.BLEND)
                    gl.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
                    self.geometry.draw_blended(self.flat_mesh, scene, scene.camera.view, view_proj)
                    gl.disable(moderngl.BLEND)
                gl.disable(moderngl.DEPTH_TEST)
                gl.depth_func = "<"
                fbo.depth_mask = True
        elif kind == "casters":
            node.execute(PassContext(node, self.resources, self.geometry, scene))
            gl.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            gl.polygon_offset = 0.0, 0.0

    def frame(self, scene, view_proj, timed: bool) -> tuple[dict[str, float], float]:
        gl = self.gl
        per_pass: dict[str, float] = {}
        gl.finish()
        start = time.perf_counter()
        for node in self.graph.passes:
            if timed:
                gl.finish()
                t0 = time.perf_counter()
                self.run_pass(node, scene, view_proj)
                gl.finish()
                per_pass[node.name] = (time.perf_counter() - t0) * 1e3
            else:
                self.run_pass(node, scene, view_proj)
        gl.finish()
        return per_pass, (time.perf_counter() - start) * 1e3

    def release(self) -> None:
        self.device.release()


def run(stage: Path = DEFAULT_STAGE, profile: str | None = "iphone4s", pipeline: str | None = "lpp", frames: int = 50, warmup: int = 5,
        overrides: dict | None = None, log=print) -> dict:
    session = Session(str(stage), profile, pipeline, None, dict(overrides or {}))
    graph = session.compile()
    scene = session.scene_at(session.default_time())
    w, h = session.profile.backbuffer
    view_proj = scene.camera.projection(w / h) @ scene.camera.view
    with tempfile.TemporaryDirectory(prefix="passkit-floor-") as tmp:
        (Path(tmp) / "floor_flat.frag.glsl").write_text(FLAT_FRAG)
        (Path(tmp) / "floor_empty.frag.glsl").write_text(EMPTY_FRAG)
        floor = Floor(session, graph, Path(tmp))
        try:
            floor.record(scene)
            for _ in range(warmup):
                floor.frame(scene, view_proj, timed=False)
            samples: dict[str, list[float]] = {}
            for _ in range(frames):
                for name, ms in floor.frame(scene, view_proj, timed=True)[0].items():
                    samples.setdefault(name, []).append(ms)
            frame_ms = [floor.frame(scene, view_proj, timed=False)[1] for _ in range(frames)]
            passes = {
                node.name: {"kind": floor.kinds[node.name], "floor_ms": statistics.median(samples[node.name]), "does": floor.describe(node)}
                for node in graph.passes
            }
        finally:
            floor.release()
    out = {
        "scene": str(stage), "profile": session.profile.name, "pipeline": session.pipeline.name, "frames": frames,
        "render_target_bytes": graph.total_bytes, "passes": passes,
        "floor_frame_ms": statistics.median(frame_ms), "floor_passes_sum_ms": sum(p["floor_ms"] for p in passes.values()),
    }
    log(f"  floor ({session.pipeline.name}, {session.profile.name}): frame {out['floor_frame_ms']:.2f} ms; " + "  ".join(f"{k} {v['floor_ms']:.2f}" for k, v in passes.items()))
    return out


def markdown(floor: dict, real: dict | None = None) -> str:
    """The floor table; with ``real`` (a ``bench`` result of the same stage, profile and pipeline) side by side."""
    lines = [
        "| pass | floor kind | the floor draws | real ms | floor ms | real / floor |",
        "|---|---|---|---|---|---|",
    ]
    rp = real["passes_ms"] if real else {}
    for name, p in floor["passes"].items():
        r = rp.get(name, float("nan"))
        ratio = r / p["floor_ms"] if p["floor_ms"] > 0 else float("nan")
        lines.append(f"| {name} | {p['kind']} | {p['does']} | {r:.2f} | {p['floor_ms']:.2f} | {ratio:.2f} |")
    if real:
        total = sum(rp.values())
        lines.append(f"| sum of passes (finish timing) | | | {total:.2f} | {floor['floor_passes_sum_ms']:.2f} | {total / floor['floor_passes_sum_ms']:.2f} |")
        lines.append(f"| **frame** (unsynchronised median) | | | {real['frame_ms']:.2f} | {floor['floor_frame_ms']:.2f} | {real['frame_ms'] / floor['floor_frame_ms']:.2f} |")
    else:
        lines.append(f"| **frame** (unsynchronised median) | | | | {floor['floor_frame_ms']:.2f} | |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", type=Path, default=DEFAULT_STAGE)
    ap.add_argument("--profile", default="iphone4s")
    ap.add_argument("--pipeline", default="lpp")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--json", type=Path, help="also write the result as JSON")
    args = ap.parse_args(argv)
    res = run(args.stage, args.profile, args.pipeline, args.frames)
    if args.json:
        from passkit.core.output.image import write_text_atomic

        write_text_atomic(str(args.json), json.dumps(res, indent=2))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
