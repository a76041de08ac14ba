"""The ``passkit`` command line (contract in the README, "CLI").

Exit status: 0 success; 2 bad input or usage; 3 capability violation.
Errors are one line on stderr starting ``passkit: error:``; ``--debug``
shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import signal
import sys
import threading
from typing import Sequence

from passkit.errors import PasskitError

PREFIX = "passkit"


class _Usage(PasskitError):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits 2 with a usage dump; we want our one-line form
        command = self.prog.removeprefix("passkit").strip()
        raise _Usage(f"{command}: {message}" if command else message)


class _StderrHandler(logging.Handler):
    """``passkit: warning: ...`` and ``passkit: info: ...`` lines on stderr, each distinct message
    once per run (frame ranges repeat them); ``passkit: debug: ...`` too with ``--debug``."""

    def __init__(self):
        super().__init__()
        self.seen: set[str] = set()

    def emit(self, record):
        message = record.getMessage()
        if message in self.seen:
            return
        self.seen.add(message)
        level = "warning" if record.levelno >= logging.WARNING else "info" if record.levelno >= logging.INFO else "debug"
        print(f"{PREFIX}: {level}: {message}", file=sys.stderr)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="passkit", description="Render USD stages with a plugin-built pass pipeline under a device profile.")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error, and debug log lines")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name: str, text: str) -> argparse.ArgumentParser:
        """A subcommand whose one-line summary (``passkit --help``) is also its own --help description."""
        return sub.add_parser(name, help=text, description=text)

    def common(sp, *, settings=True):
        sp.add_argument("scene", help="USD stage (.usda, .usdc, .usdz)")
        sp.add_argument(
            "--profile",
            help="profile name or path to a TOML file (default: the render settings' passkit:profile, else iphone4s)",
        )
        sp.add_argument(
            "--pipeline",
            help="pipeline name (default: the render settings' passkit:pipeline, else the profile's pipeline "
            "(lpp for every built-in profile), else forward)",
        )
        if settings:
            sp.add_argument(
                "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                help="a declared setting (`passkit passes` lists them), over the stage's, the profile's and the pipeline's; repeatable",
            )

    r = command("render", "render a stage to an image")
    common(r)
    r.add_argument(
        "-o", "--output",
        help="output image (.png .jpg .tif .exr; default: <stage stem>.png in the current folder); '#' or %%04d for frame ranges",
    )
    camera_help = "camera prim path (default: the render settings' camera, else the stage's only camera, else a camera framing the scene)"
    r.add_argument("--camera", metavar="PRIM", help=camera_help)
    when = r.add_mutually_exclusive_group()
    when.add_argument("--frame", type=float, metavar="T", help="time code (default: the stage's startTimeCode, 0 when none is authored, as usdrecord)")
    when.add_argument("--frames", metavar="A:B[:S]", help="time codes A to B inclusive, step S (default 1)")
    when.add_argument("--default-time", action="store_true", help="render USD's default time code (values without time samples; usdrecord's --defaultTime)")
    r.add_argument(
        "--aov", action="append", default=[], metavar="NAME",
        help="also write graph resource NAME (OUT.NAME.png beside OUT; a layer of an .exr); repeatable",
    )
    r.add_argument("--save-modified", metavar="FILE", help="after the last frame, export the stage with the stage modifiers' session-layer edits (flattened) to FILE")

    c = command(
        "check",
        "validate without rendering: the stage (OpenUSD's validators and passkit's schemas, as warnings), then the pipeline and every "
        "shader program under the profile (GLSL ES 1.00 limits for iOS profiles)",
    )
    common(c)

    g = command("graph", "print the compiled render graph: passes in execution order, resources, memory")
    common(g)
    g.add_argument("--dot", metavar="FILE", help="also write the graph as Graphviz dot to FILE")
    g.add_argument("--json", action="store_true", help="print JSON instead of text")
    g.add_argument("--aov", action="append", default=[], metavar="NAME", help="keep resource NAME as an output (its passes are not culled)")

    pr = command("profiles", "list device profiles, or show one")
    pr.add_argument("action", nargs="?", choices=["show"], help="show NAME: every resolved field of one profile")
    pr.add_argument("name", nargs="?", help="profile name or path to a TOML file")
    pr.add_argument("--json", action="store_true", help="print JSON instead of text")

    ps = command("passes", "list the passes and stage modifiers with their settings (a shared setting once), and the pipelines")
    ps.add_argument("--json", action="store_true", help="print JSON instead of text")

    command("plugins", "list the discovered plugins with the plugin API version each declares")

    pl = command("plugin", "plugin authoring: 'plugin new NAME' writes a ready plugin distribution")
    pl_actions = pl.add_subparsers(dest="plugin_action", metavar="ACTION", required=True, parser_class=_Parser)
    new_text = (
        "write the distribution passkit-NAME: entry point NAME -> package passkit_NAME, a full-screen pass NAME.example "
        "(shader, numpy twin, setting), pipeline NAME.demo (lpp, then the example), tests, README (docs/plugin_new.md)"
    )
    pn = pl_actions.add_parser("new", help=new_text, description=new_text)
    pn.add_argument("name", metavar="NAME", help="plugin name: a lowercase Python identifier such as glow or my_fx")
    pn.add_argument("--dir", metavar="DIR", help="folder to write, new or empty (default: ./passkit-NAME)")

    b = command("bench", "time frames: per-pass ms, frame ms, fps, CPU ms; --animated: the sequence loop")
    common(b)
    b.add_argument("--camera", metavar="PRIM", help=camera_help)
    b.add_argument("--animated", action="store_true", help="time the whole per-frame loop over a frame range (modifiers, sync, draw, read-back)")
    b.add_argument(
        "--frames", metavar="N | A:B[:S]",
        help="frames in each timing loop, all of the stage's start time code (default 100); with --animated, the time codes "
        "(default: the stage's time range, step 1)",
    )
    b.add_argument("--write", action="store_true", help="with --animated: also write each frame as a PNG (to a temporary folder), as render does")
    b.add_argument("--json", dest="json_file", metavar="FILE", help="also write the results as JSON to FILE")
    b.add_argument("--trace", metavar="FILE", help="write a Chrome trace (trace-event JSON) of one frame's passes, finish timing")
    from passkit.matrix.command import add_parser as add_matrix_parser

    add_matrix_parser(sub)
    from passkit.view.command import add_parser as add_view_parser

    add_view_parser(sub)
    from passkit.schema.command import add_parser as add_schema_parser

    add_schema_parser(sub)
    return p


def parse_frames(text: str) -> list[float]:
    parts = text.split(":")
    try:
        nums = [float(x) for x in parts]
    except ValueError:
        raise PasskitError(f"--frames: expected A:B[:STEP], got {text!r}") from None
    if len(nums) not in (2, 3) or (len(nums) == 3 and nums[2] <= 0) or nums[1] < nums[0]:
        raise PasskitError(f"--frames: expected A:B[:STEP] with A <= B and STEP > 0, got {text!r}")
    start, end, step = nums[0], nums[1], nums[2] if len(nums) == 3 else 1.0
    count = int((end - start) / step + 1e-9) + 1
    return [start + i * step for i in range(count)]


def _progress():
    """A progress bar on stderr (a terminal only), with the frame rate over the last frames."""
    if not sys.stderr.isatty():
        return None
    import time
    from collections import deque

    stamps: deque = deque(maxlen=25)

    def show(done: int, total: int) -> None:
        stamps.append((time.perf_counter(), done))
        width = 30
        fill = int(width * done / total)
        (t0, d0), (t1, d1) = stamps[0], stamps[-1]
        rate = f", {(d1 - d0) / (t1 - t0):.1f} fps" if t1 > t0 and d1 > d0 else ""
        sys.stderr.write(f"\r{PREFIX}: [{'#' * fill}{'.' * (width - fill)}] {done}/{total}{rate}  ")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _session(args):
    from passkit.core.renderer import Session
    from passkit.core.config.settings import parse_assignments

    return Session(args.scene, args.profile, args.pipeline, getattr(args, "camera", None), parse_assignments(args.sets))


@contextlib.contextmanager
def _terminate_as_exception():
    """SIGTERM raises :class:`passkit.errors.Terminated` in the main thread while the block runs (SIGINT already
    raises KeyboardInterrupt), so a render stops between whole frames; the previous handler comes back after."""
    from passkit.errors import Terminated

    def terminate(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, terminate) if threading.current_thread() is threading.main_thread() else None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def cmd_render(args) -> int:
    from passkit.core.renderer import render
    from passkit.core.config.settings import parse_assignments

    times = parse_frames(args.frames) if args.frames else ([args.frame] if args.frame is not None else None)
    with _terminate_as_exception():
        result = render(
            args.scene,
            args.output,
            profile=args.profile,
            pipeline=args.pipeline,
            camera=args.camera,
            times=times,
            aovs=args.aov,
            save_modified=args.save_modified,
            default_time=args.default_time,
            overrides=parse_assignments(args.sets),
            progress=_progress(),
        )
    for path in result.outputs:
        print(path)
    return 0


class _RestatedByFindings(logging.Filter):
    """Drops OpenUSD's diagnostics (``passkit.core.scene.stage_file.usd_diagnostics``: ``...: OpenUSD: ...``) that name a prim a
    validator finding names: reading the scene for ``check`` makes UsdShade say again what its validator said
    ("Found material bindings on prim at path (/World/Ball) but MaterialBindingAPI is not applied")."""

    def __init__(self, findings):
        super().__init__()
        sites = {site.strip() for f in findings for site in f.site.split(",")}
        self.prims = tuple(site.split(".")[0] for site in sites if site.startswith("/"))

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if ": OpenUSD: " not in message:
            return True
        return not any(f"{p})" in message or f"{p}>" in message or f"{p} " in message or message.endswith(p) for p in self.prims)


def cmd_check(args) -> int:
    from passkit.core.graph.loadstore import api_note
    from passkit.core.scene.usdcheck import validate_stage
    from passkit.core.graph.validate import validate_programs
    from passkit.schema.check import AlreadyReported, check_stage, merged

    session = _session(args)
    findings = merged(validate_stage(session.stage), check_stage(session.stage))  # OpenUSD's validators and passkit's schemas
    for finding in findings:  # warnings, never a failure
        logging.getLogger(PREFIX).warning("%s: %s", args.scene, finding)
    graph = session.compile()
    logger = logging.getLogger(PREFIX)
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))  # the scene is read for its material variants, not rendered: no render info lines
    reported = AlreadyReported(findings)
    restated = _RestatedByFindings(findings)
    logger.addFilter(reported)
    logger.addFilter(restated)
    try:
        scene = session.scene_at(session.default_time())
    finally:
        logger.setLevel(level)
        logger.removeFilter(reported)
        logger.removeFilter(restated)
    count, variants = validate_programs(graph, scene)
    print(
        f"ok: pipeline '{graph.pipeline.name}' under profile '{graph.profile.name}' "
        f"({graph.profile.caps['shading_language']}): {len(graph.passes)} passes, {count} programs "
        f"(+{variants} skinned and material variants), {graph.total_bytes / 1024:.0f} KiB of render targets"
    )

    print(api_note(graph))
    return 0


def cmd_graph(args) -> int:
    from passkit.core.graph.describe import to_dot, to_text

    from passkit.core.output.image import write_text_atomic

    graph = _session(args).compile(args.aov)
    if args.dot:
        write_text_atomic(args.dot, to_dot(graph))
    print(json.dumps(graph.as_dict(), indent=2) if args.json else to_text(graph))
    return 0


def cmd_profiles(args) -> int:
    from passkit.core.registry import build_registry

    reg = build_registry()
    if args.action == "show":
        if not args.name:
            raise PasskitError("profiles show: name a profile")
        prof = reg.profiles.resolve(args.name)
        data = prof.as_dict()
        if args.json:
            print(json.dumps(data, indent=2))
        else:
            print(f"{prof.name}: {prof.description}\n  file: {prof.path}\n  source: {prof.source}")
            print(f"  resolution: backbuffer {prof.backbuffer[0]}x{prof.backbuffer[1]}, internal {prof.internal[0]}x{prof.internal[1]}")
            for key, value in prof.caps.items():
                print(f"  caps.{key} = {json.dumps(value)}")
            for key, value in prof.settings.items():
                print(f"  settings.{key} = {json.dumps(value)}")
        return 0
    profiles = [reg.profiles.resolve(n) for n in reg.profiles.names()]
    if args.json:
        print(json.dumps([p.as_dict() for p in profiles], indent=2))
    else:
        for p in profiles:
            print(f"{p.name:12} {p.backbuffer[0]}x{p.backbuffer[1]} (internal {p.internal[0]}x{p.internal[1]})  {p.description}")
    return 0


def cmd_passes(args) -> int:
    from passkit.core.registry import CoreSettings, build_registry

    reg = build_registry()
    declared = reg.declared_settings()  # one definition per key, or the error naming the conflict
    owners = [
        ("core", CoreSettings.name, "passkit", CoreSettings),
        *(("pass", name, reg.provider[f"pass:{name}"], cls) for name, cls in sorted(reg.passes.items())),
        *(("modifier", name, reg.provider[f"modifier:{name}"], mod) for name, mod in sorted(reg.modifiers.items())),
    ]
    declared_by: dict[str, list[str]] = {}
    for _, name, _, owner in owners:
        for s in owner.settings:
            declared_by.setdefault(s.key, []).append(name)
    rows = [
        {"name": name, "kind": kind, "plugin": plugin, "description": owner.description, "settings": [s.key for s in owner.settings]}
        for kind, name, plugin, owner in owners
    ]
    settings = {
        key: {"default": declared[key].default, "doc": declared[key].doc, "declared_by": names} for key, names in declared_by.items()
    }
    pipes = {name: list(p.passes) for name, p in sorted(reg.pipelines.items())}
    if args.json:
        print(json.dumps({"passes": rows, "settings": settings, "pipelines": pipes}, indent=2, default=str))
        return 0

    def show(key: str) -> None:
        print(f"    {key} = {declared[key].default!r}: {declared[key].doc}")

    shared: dict[tuple[str, ...], list[str]] = {}  # the owners -> the keys they all declare, listed once below
    for row in rows:
        kind = "(stage modifier) " if row["kind"] == "modifier" else ""
        print(f"{row['name']:24} [{row['plugin']}] {kind}{row['description']}")
        others: dict[tuple[str, ...], int] = {}
        for key in row["settings"]:
            names = tuple(declared_by[key])
            if len(names) == 1:
                show(key)
                continue
            others[names] = others.get(names, 0) + 1
            if row["name"] == names[0]:
                shared.setdefault(names, []).append(key)
        for names, count in others.items():
            peers = ", ".join(n for n in names if n != row["name"])
            print(f"    + {count} setting{'s' if count > 1 else ''} shared with {peers} (listed below)")
    for names, keys in shared.items():
        print(f"settings shared by {', '.join(names)}:")
        for key in keys:
            show(key)
    for name, passes in pipes.items():
        base = f" (extends {reg.extends[name]})" if name in reg.extends else ""
        print(f"pipeline {name}{base}: {' -> '.join(passes)}")
    return 0


def cmd_plugins(args) -> int:
    from passkit.core.registry import API_ATTRIBUTE, API_VERSION, discover

    pm, found = discover()
    for name, where in found.items():
        api = getattr(pm.get_plugin(name), API_ATTRIBUTE, None)
        print(f"{name:12} {where}  API {api or 'undeclared'}")
    print(f"passkit plugin API {API_VERSION}")
    return 0


def cmd_plugin(args) -> int:
    from passkit.scaffold import new_plugin

    folder = new_plugin(args.name, args.dir)
    print(f"wrote {folder}: distribution passkit-{args.name}, package passkit_{args.name}, pass {args.name}.example, pipeline {args.name}.demo")
    print(f"next: pip install -e {folder} && passkit render {folder / 'tests' / 'data' / 'demo.usda'} --pipeline {args.name}.demo -o demo.png")
    return 0


def cmd_bench(args) -> int:
    from pathlib import Path

    from passkit.core.bench import bench
    from passkit.core.config.settings import parse_assignments

    for target in (args.json_file, args.trace):
        if target and not Path(target).parent.is_dir():
            raise PasskitError(f"{target}: output folder {Path(target).parent} does not exist")
    if args.animated:
        return _bench_animated(args)
    if args.write:
        raise PasskitError("bench: --write needs --animated")
    try:
        frames = 100 if args.frames is None else int(args.frames)
    except ValueError:
        raise PasskitError(f"bench: --frames must be a count (A:B ranges need --animated), got {args.frames!r}") from None
    if frames < 1:
        raise PasskitError("bench: --frames must be >= 1")
    res = bench(
        args.scene, profile=args.profile, pipeline=args.pipeline, camera=args.camera, frames=frames,
        overrides=parse_assignments(args.sets), trace=args.trace,
    )
    print(f"{res['scene']}: pipeline {res['pipeline']}, profile {res['profile']}, {res['triangles']} triangles, {res['lights']} lights, {res['renderer']}")
    print(f"frame {res['frame_ms']:.2f} ms median (p5 {res['frame_ms_p5']:.2f}, p95 {res['frame_ms_p95']:.2f}), {res['fps']:.1f} fps")
    print(f"CPU {res['cpu_ms']:.2f} ms/frame issuing (Python + driver), {res['python_ms']:.2f} ms in Python and state calls alone; work {res['work_ms']:.2f} ms/frame over every thread")
    print(f"render targets {res['render_target_bytes'] / 1024:.0f} KiB; per pass ({res['timing']} timing; issuing CPU of unsynchronised frames; work over every thread):")
    for name, ms in res["passes_ms"].items():
        counts = "".join(f"  {k} {v}" for k, v in res["counters"].get(name, {}).items())
        cpu, work = res["passes_cpu_ms"].get(name), res["passes_work_ms"].get(name)
        cpu_text = f"  (CPU {cpu:6.3f} ms)" if cpu is not None else ""
        cpu_text += f"  (work {work:6.3f} ms)" if work is not None else ""
        print(f"  {name:24} {ms:8.3f} ms{cpu_text}{counts}")
    if args.json_file:
        from passkit.core.output.image import write_text_atomic

        write_text_atomic(args.json_file, json.dumps(res, indent=2))
    if args.trace:
        print(f"trace of one frame ({len(res['passes_ms'])} passes, finish timing): {args.trace}")
    return 0


def cmd_matrix(args) -> int:
    from passkit.matrix.command import command

    return command(args)


def cmd_view(args) -> int:
    from passkit.view.command import command

    return command(args)


def cmd_schema(args) -> int:
    from passkit.schema.command import command

    return command(args)


def _bench_animated(args) -> int:
    from passkit.core.bench import bench_animated
    from passkit.core.config.settings import parse_assignments

    if args.trace:
        raise PasskitError("bench: --trace times one static frame; leave out --animated")
    times = parse_frames(args.frames) if args.frames else None
    res = bench_animated(
        args.scene, times=times, profile=args.profile, pipeline=args.pipeline, camera=args.camera,
        write=args.write, overrides=parse_assignments(args.sets),
    )
    print(f"{res['scene']}: pipeline {res['pipeline']}, profile {res['profile']}, time codes {res['time_codes'][0]:g}..{res['time_codes'][1]:g}, {res['renderer']}")
    print(f"{res['frames']} frames after the first ({res['first_frame_ms']:.0f} ms): {res['frame_ms']:.2f} ms a frame, {res['fps']:.1f} fps"
          + (", writing PNGs" if res["write"] else "") + f"; median frame {res['frame_ms_median']:.2f} ms")
    print(f"per frame (median): modifiers {res['modifiers_ms']:.2f} ms, sync {res['sync_ms']:.2f} ms, draw {res['draw_ms']:.2f} ms, read-back {res['readback_ms']:.2f} ms")
    if res["modifier_ms"]:
        print("modifiers (median): " + ", ".join(f"{name} {ms:.2f} ms" for name, ms in res["modifier_ms"].items()) + f"; physics_ms {res['physics_ms']:.2f}")
    print(f"full extractions {res['full_extractions']}, meshes uploaded per frame {res['uploads_per_frame']:.2f}, GL objects alive {res['gl_objects']['first']} after the first frame, {res['gl_objects']['last']} after the last")
    if args.json_file:
        from passkit.core.output.image import write_text_atomic

        write_text_atomic(args.json_file, json.dumps(res, indent=2))
    return 0


COMMANDS = {
    "matrix": cmd_matrix,
    "render": cmd_render,
    "check": cmd_check,
    "graph": cmd_graph,
    "profiles": cmd_profiles,
    "passes": cmd_passes,
    "plugins": cmd_plugins,
    "plugin": cmd_plugin,
    "bench": cmd_bench,
    "view": cmd_view,
    "schema": cmd_schema,
}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    logger = logging.getLogger("passkit")
    handler = _StderrHandler()
    saved = logger.propagate, logger.level
    logger.addHandler(handler)
    logger.propagate = False  # warnings go to stderr in our one-line form only
    logger.setLevel(logging.DEBUG if debug else logging.INFO)
    args = None
    try:
        args = _parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except PasskitError as err:
        if debug:
            raise
        print(f"{PREFIX}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"{PREFIX}: error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (| head): not an error of ours
        # what is still buffered would fail again at exit: point stdout at /dev/null (Python's documented recipe)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as err:
        from pxr import Tf

        if debug or not isinstance(err, Tf.ErrorException):
            raise
        # OpenUSD failed reading a value (a damaged .usdc yields these at any read): a bad file, not a bug
        from passkit.core.scene.stage_file import tf_error_line

        where = getattr(args, "scene", None) or "the stage"
        print(f"{PREFIX}: error: {where}: OpenUSD could not read it: {tf_error_line(err)}", file=sys.stderr)
        return 2
    finally:  # in-process callers (tests, embedding) get the logger back as it was
        logger.removeHandler(handler)
        logger.propagate, _ = saved
        logger.setLevel(saved[1])


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
