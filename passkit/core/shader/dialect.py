"""Shader sources: loading, ``#include``, and translation of the passkit dialect.

Every passkit shader is written once, in a small macro dialect, and translated
to two languages:

``glsl_330``
    GLSL 3.30 core, what actually runs on the desktop GL context moderngl gives us;
``glsl_es_100``
    GLSL ES 1.00 (``#version 100``) plus the extensions the source needs, which
    ``passkit check`` validates with glslangValidator (:mod:`passkit.core.shader.check`).

Files and search path
---------------------
A program is ``<name>.vert.glsl`` + ``<name>.frag.glsl``; the files carry no
``#version`` (nor ``#extension``) line: the translator writes both. Files are
found on a search path: the pass's own ``shaders/`` folder first, then
:data:`CORE_SHADER_DIR` (``passkit/core/shader/glsl/``), which :func:`load_program`
appends when it is missing. ``#include "file.glsl"`` resolves on the same path.
Each file is included at most once per translation unit (a repeated include
becomes an empty line); an include cycle or a missing include is a
:class:`~passkit.errors.PasskitError` naming the files and the line.
``#include`` is handled before any other directive, so it is unconditional
(an ``#include`` inside ``#if 0`` is still included).

The dialect (macros the translator defines)
-------------------------------------------
========================  =========================  ===========================
dialect                   glsl_330                   glsl_es_100
========================  =========================  ===========================
``ATTRIBUTE`` (vertex)    ``in``                     ``attribute``
``VARYING`` (vertex)      ``out``                    ``varying``
``VARYING`` (fragment)    ``in``                     ``varying``
``FRAG_COLOR``            ``pk_FragColor``           ``gl_FragColor``
``FRAG_DATA(i)``          ``pk_FragData[i]``         ``gl_FragData[i]`` + ``GL_EXT_draw_buffers``
``TEXTURE2D(s, uv)``      ``texture(s, uv)``         ``texture2D(s, uv)``
``TEXTURECUBE(s, dir)``   ``texture(s, dir)``        ``textureCube(s, dir)``
``SHADOW2D(s, uvz)``      ``texture(s, uvz)``        ``shadow2DEXT(s, uvz)`` + ``GL_EXT_shadow_samplers``
========================  =========================  ===========================

``SHADOW2D`` samples a ``sampler2DShadow`` with ``vec3(uv, refDepth)`` and returns a float.

``INSTANCE_ATTRIBUTE vec4 i_name;`` (vertex stage) declares per-instance data: an
instanced vertex attribute (``in``, divisor 1) when the profile has ``instancing``,
else a ``uniform`` set before each draw: the documented per-draw path of
:meth:`passkit.core.gpu.geometry.InstancedShape.draw`. Only ``vec4`` instance data.

Fragment outputs in glsl_330: ``FRAG_COLOR`` is ``layout(location = 0) out vec4
pk_FragColor;``; ``FRAG_DATA(i)`` is the array ``layout(location = 0) out vec4
pk_FragData[N];`` whose element *i* has location *i* (colour attachment *i*), *N*
being 1 + the largest index the source writes. The index must be an integer
constant (a literal or a define) written in the code, not only inside a macro
parameter. A shader uses one of the two, not both; the
output is declared only when the source uses it.

Also defined: ``PK_GLSL_330`` or ``PK_GLSL_ES_100`` (1), ``PK_VERTEX`` or
``PK_FRAGMENT`` (1), ``PK_MAX_DRAW_BUFFERS``, ``PK_SHADOW_SAMPLERS`` and ``PK_INSTANCING`` (0/1)
from the capabilities, then the pass's ``defines`` as ``#define K V``
(``True``/``False`` -> ``1``/``0``, ``None`` -> empty).

Precision: the ES prelude sets ``precision highp float/int`` in the vertex
stage; in the fragment stage ``highp`` under ``#ifdef GL_FRAGMENT_PRECISION_HIGH``,
else ``mediump``; samplers (``sampler2D``, ``samplerCube``, and
``sampler2DShadow`` when the shadow extension is on) are ``lowp``. Sources may
write ``highp/mediump/lowp`` qualifiers; GLSL 3.30 accepts and ignores them.

Nothing else is rewritten: ``in``/``out``, ``texture()``, ``texelFetch``,
integer bit operations, ``layout`` ... written in a source pass through and
make the ES 1.00 validation fail, which is the point.

Extensions and capabilities
---------------------------
Detected in the active code (comments stripped, ``#if`` blocks evaluated as
far as the known macros allow; an undecidable condition counts as active):

* ``sampler2DShadow`` / ``SHADOW2D`` -> ``GL_EXT_shadow_samplers``, needs ``caps.shadow_samplers``;
* ``FRAG_DATA(i)`` (fragment) -> ``GL_EXT_draw_buffers``, needs ``caps.max_draw_buffers > i``
  (in particular > 1);
* ``dFdx``/``dFdy``/``fwidth`` (fragment) -> ``GL_OES_standard_derivatives``
  (available on every built-in profile: no capability).

The ES text gets ``#extension NAME : require`` for each. An unmet need is
recorded on the :class:`Translation` (``needs``); :meth:`ProgramSource.translate`
raises it as a :class:`~passkit.errors.CapabilityError` naming pass, shader
file and line, capability and profile.

Line map
--------
:class:`SourceUnit` keeps, for every line of the include-expanded text, the
``(file, line)`` it came from; :meth:`Translation.origin` maps a line of the
translated text (as a compiler reports it) back through the prelude offset.

Usage::

    prog = load_program("shade", "shade", [pass_dir / "shaders"], {"USE_FOG": True})
    vs, fs = prog.translate("glsl_330", profile.caps, pass_name="forward.shade", profile=profile.name)
    ctx.program(vertex_shader=vs, fragment_shader=fs)
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from passkit.errors import CapabilityError, PasskitError

Language = Literal["glsl_330", "glsl_es_100"]
Stage = Literal["vertex", "fragment"]

LANGUAGES: tuple[str, ...] = ("glsl_330", "glsl_es_100")
STAGE_SUFFIX: dict[str, str] = {"vertex": ".vert.glsl", "fragment": ".frag.glsl"}
#: The shared include folder, always last on a search path.
CORE_SHADER_DIR: Path = Path(__file__).resolve().parent / "glsl"

EXT_SHADOW = "GL_EXT_shadow_samplers"
EXT_DRAW_BUFFERS = "GL_EXT_draw_buffers"
EXT_DERIVATIVES = "GL_OES_standard_derivatives"

#: Macro value meaning "may or may not be defined on the device" (GL_FRAGMENT_PRECISION_HIGH).
UNKNOWN = "\0unknown"

_INCLUDE = re.compile(r"^\s*#\s*include\b(.*)$")
_INCLUDE_ARG = re.compile(r'^\s*"([^"]+)"\s*(//.*)?$')
_FORBIDDEN = re.compile(r"^\s*#\s*(version|extension)\b")
_DIRECTIVE = re.compile(r"^\s*#\s*(\w+)\s*(.*?)\s*$")
_IDENT = re.compile(r"^[A-Za-z_]\w*$")
_FRAG_DATA = re.compile(r"\bFRAG_DATA\s*\(([^()]*)\)")
_SHADOW_USE = re.compile(r"\b(sampler2DShadow|SHADOW2D)\b")
_DERIV_USE = re.compile(r"\b(dFdx|dFdy|fwidth)\b")
_FRAG_COLOR = re.compile(r"\bFRAG_COLOR\b")


# --------------------------------------------------------------------------- sources


@dataclass(frozen=True)
class SourceUnit:
    """One stage's source after ``#include`` expansion.

    ``line_map[i]`` is the ``(file, line)`` (1-based) of line ``i + 1`` of ``text``.
    """

    stage: Stage
    path: Path
    text: str
    line_map: tuple[tuple[Path, int], ...]
    files: tuple[Path, ...]  # every file read, main file first

    def origin(self, line: int) -> tuple[Path, int]:
        """``(file, line)`` of a 1-based line of the expanded text (clamped to the last line)."""
        if not self.line_map:
            return self.path, max(line, 1)
        return self.line_map[min(max(line, 1), len(self.line_map)) - 1]


@dataclass(frozen=True)
class Need:
    """A capability the translated stage requires and the given caps do not have."""

    capability: str
    detail: str
    file: Path
    line: int

    def error(self, pass_name: str, profile: str) -> CapabilityError:
        return CapabilityError.refuse(
            profile=profile or "?",
            pass_name=pass_name or "?",
            capability=self.capability,
            resource=f"{self.file.name}:{self.line}",
            detail=self.detail,
        )


@dataclass(frozen=True)
class Translation:
    """One stage translated to one language.

    Line ``n`` of ``text`` is line ``n - header_lines`` of ``unit.text``; the first
    ``header_lines`` lines are the prelude.
    """

    stage: Stage
    language: Language
    text: str
    header_lines: int
    unit: SourceUnit
    extensions: tuple[str, ...] = ()
    needs: tuple[Need, ...] = ()

    def origin(self, line: int) -> tuple[Path, int] | None:
        """``(file, line)`` of a 1-based line of ``text``; ``None`` for a prelude line."""
        if line <= self.header_lines:
            return None
        return self.unit.origin(line - self.header_lines)

    def require(self, pass_name: str = "", profile: str = "") -> None:
        """Raise the first unmet capability need as a :class:`CapabilityError`."""
        if self.needs:
            raise self.needs[0].error(pass_name, profile)


@dataclass(frozen=True)
class ProgramSource:
    """A vertex + fragment pair, include-expanded, with the pass's defines."""

    vertex: SourceUnit
    fragment: SourceUnit
    defines: dict[str, str] = field(default_factory=dict)  # formatted values
    search_path: tuple[Path, ...] = ()

    def unit(self, stage: Stage) -> SourceUnit:
        return self.vertex if stage == "vertex" else self.fragment

    def translation(self, stage: Stage, language: Language, caps: Mapping[str, Any]) -> Translation:
        """Translate one stage; unmet capabilities are recorded in ``needs``, not raised."""
        return _translate(self.unit(stage), language, _caps(caps), self.defines)

    def translate(self, language: Language, caps: Mapping[str, Any], *, pass_name: str = "", profile: str = "") -> tuple[str, str]:
        """``(vertex text, fragment text)`` in ``language``; raises :class:`CapabilityError` on an unmet need."""
        out = []
        for stage in ("vertex", "fragment"):
            tr = self.translation(stage, language, caps)  # type: ignore[arg-type]
            tr.require(pass_name, profile)
            out.append(tr.text)
        return out[0], out[1]


def _caps(caps: Any) -> Mapping[str, Any]:
    return getattr(caps, "caps", caps)  # a Profile works too


def find_shader(name: str, search_path: Sequence[Path]) -> Path:
    """The first ``folder / name`` on the search path that is a file."""
    for folder in search_path:
        candidate = Path(folder) / name
        if candidate.is_file():
            return candidate.resolve()
    raise PasskitError(f"shader '{name}' not found on the search path ({', '.join(str(p) for p in search_path) or 'empty'})")


def normalize_search_path(search_path: Sequence[Path]) -> tuple[Path, ...]:
    """The folders resolved, duplicates dropped, :data:`CORE_SHADER_DIR` last if missing."""
    out: list[Path] = []
    for p in [*search_path, CORE_SHADER_DIR]:
        p = Path(p).resolve()
        if p not in out:
            out.append(p)
    return tuple(out)


def expand(path: Path, search_path: Sequence[Path], stage: Stage) -> SourceUnit:
    """Read ``path`` and splice its ``#include``s (once each) into one text with a line map."""
    lines: list[str] = []
    line_map: list[tuple[Path, int]] = []
    seen: list[Path] = []

    def visit(file: Path, stack: tuple[Path, ...]) -> None:
        seen.append(file)
        try:
            text = file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise PasskitError(f"{file}: cannot read shader: {err}") from None
        for number, line in enumerate(text.splitlines(), start=1):
            if _FORBIDDEN.match(line):
                word = _FORBIDDEN.match(line).group(1)  # type: ignore[union-attr]
                raise PasskitError(f"{file.name}:{number}: shader files carry no #{word} line (the translator writes it)")
            m = _INCLUDE.match(line)
            if not m:
                # moderngl's ctx.program() splices any '#include "x"' it sees, comments included
                lines.append(line.replace("#include", "# include"))
                line_map.append((file, number))
                continue
            arg = _INCLUDE_ARG.match(m.group(1))
            if not arg:
                raise PasskitError(f'{file.name}:{number}: malformed #include (expected #include "file.glsl")')
            try:
                target = find_shader(arg.group(1), search_path)
            except PasskitError:
                raise PasskitError(
                    f"{file.name}:{number}: #include \"{arg.group(1)}\" not found on the search path "
                    f"({', '.join(str(p) for p in search_path)})"
                ) from None
            if target in stack:
                cycle = " -> ".join(p.name for p in (*stack, target))
                raise PasskitError(f"{file.name}:{number}: #include cycle: {cycle}")
            lines.append("")  # the directive's own line stays, empty, so the map stays 1:1
            line_map.append((file, number))
            if target not in seen:
                visit(target, (*stack, target))

    path = Path(path).resolve()
    visit(path, (path,))
    return SourceUnit(stage=stage, path=path, text="\n".join(lines) + "\n", line_map=tuple(line_map), files=tuple(seen))


def format_define(key: str, value: Any) -> str:
    """The replacement text of ``#define key value``."""
    if not isinstance(key, str) or not _IDENT.match(key) or key.startswith("GL_") or key.startswith("PK_"):
        raise PasskitError(f"shader define {key!r} is not a valid macro name (identifier, not GL_* or PK_*)")
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise PasskitError(f"shader define {key} = {value!r}: not a finite number")
        text = repr(value)
        return text if any(c in text for c in ".e") else text + ".0"
    if isinstance(value, str) and "\n" not in value:
        return value
    raise PasskitError(f"shader define {key} = {value!r}: expected bool, int, float, one-line str or None")


def load_program(vertex: str, fragment: str, search_path: Sequence[Path], defines: Mapping[str, Any] | None = None) -> ProgramSource:
    """Load and include-expand a program.

    ``vertex``/``fragment`` are file names (``"shade.vert.glsl"``) or bare names
    (``"shade"``, the stage suffix is added). ``search_path`` is the pass's own
    folder(s) first; :data:`CORE_SHADER_DIR` is appended when missing.
    """
    path = normalize_search_path(search_path)
    units = []
    for stage, name in (("vertex", vertex), ("fragment", fragment)):
        file_name = name if name.endswith(".glsl") else name + STAGE_SUFFIX[stage]
        units.append(expand(find_shader(file_name, path), path, stage))  # type: ignore[arg-type]
    formatted = {k: format_define(k, v) for k, v in (defines or {}).items()}
    return ProgramSource(vertex=units[0], fragment=units[1], defines=formatted, search_path=path)


# --------------------------------------------------------------------------- translation


def strip_comments(text: str) -> str:
    """``text`` with ``//`` and ``/* */`` comments blanked, line breaks kept."""

    def blank(m: re.Match[str]) -> str:
        return "\n" * m.group(0).count("\n") if m.group(0).startswith("/*") else ""

    return re.sub(r"/\*.*?\*/|//[^\n]*", blank, text, flags=re.S)


_BINOPS = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.FloorDiv: operator.floordiv,
    ast.Mod: operator.mod, ast.LShift: operator.lshift, ast.RShift: operator.rshift,
    ast.BitAnd: operator.and_, ast.BitOr: operator.or_, ast.BitXor: operator.xor,
}
_CMPOPS = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}


def eval_int(expr: str, macros: Mapping[str, str | None] | None = None) -> int | None:
    """Evaluate a preprocessor-style integer expression; ``None`` if it cannot be decided.

    ``macros`` maps known macros to their text (``None``: a function-like macro;
    :data:`UNKNOWN`: whether it is defined depends on the device). ``defined X``
    works; an identifier not in ``macros`` is 0, as in the C preprocessor.
    """
    macros = macros or {}

    undecided = False

    def defined(m: re.Match[str]) -> str:
        nonlocal undecided
        name = m.group(1) or m.group(2)
        undecided = undecided or macros.get(name) == UNKNOWN
        return " 1 " if name in macros else " 0 "

    text = re.sub(r"\bdefined\s*\(\s*(\w+)\s*\)|\bdefined\s+(\w+)", defined, expr)
    if undecided:
        return None
    for _ in range(16):
        unknown = False

        def sub(m: re.Match[str]) -> str:
            nonlocal unknown
            name = m.group(0)
            if name not in macros:
                return "0"
            value = macros[name]
            if value is None or value == UNKNOWN:
                unknown = True
                return "0"
            return f"({value or '0'})" if value != name else "0"

        new = re.sub(r"\b[A-Za-z_]\w*\b", sub, text)
        if unknown:
            return None
        if new == text:
            break
        text = new
    text = re.sub(r"\b(\d+)[uU]\b", r"\1", text)
    text = text.replace("&&", " and ").replace("||", " or ").replace("/", "//")
    text = re.sub(r"!(?!=)", " not ", text)
    try:
        return int(_eval_node(ast.parse(text.strip(), mode="eval").body))
    except (SyntaxError, ValueError, TypeError, ZeroDivisionError, KeyError, RecursionError):
        return None


def _eval_node(node: ast.AST) -> int:
    if isinstance(node, ast.Constant) and isinstance(node.value, int):
        return int(node.value)
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](_eval_node(node.left), _eval_node(node.right))
    if isinstance(node, ast.UnaryOp):
        v = _eval_node(node.operand)
        return {ast.USub: -v, ast.UAdd: v, ast.Not: int(not v), ast.Invert: ~v}[type(node.op)]  # type: ignore[index]
    if isinstance(node, ast.BoolOp):
        values = [_eval_node(v) for v in node.values]
        return int(all(values) if isinstance(node.op, ast.And) else any(values))
    if isinstance(node, ast.Compare):
        left = _eval_node(node.left)
        for op, right_node in zip(node.ops, node.comparators):
            right = _eval_node(right_node)
            if not _CMPOPS[type(op)](left, right):
                return 0
            left = right
        return 1
    if isinstance(node, ast.IfExp):
        return _eval_node(node.body) if _eval_node(node.test) else _eval_node(node.orelse)
    raise ValueError("unsupported")


def active_lines(text: str, macros: Mapping[str, str | None]) -> tuple[list[str], dict[str, str | None]]:
    """The lines of ``text`` with those in inactive ``#if`` branches blanked.

    Directives are blanked too, except active ``#define`` lines (their bodies may
    use the dialect). Tracks ``#define``/``#undef``; a condition it cannot decide
    makes every branch active (conservative). Returns the lines and the macros
    known at the end.
    """
    macros = dict(macros)
    out: list[str] = []
    # each frame: [parent_active, taken (a branch was definitely chosen), undecided, current_active]
    stack: list[list[bool]] = []
    active = True
    for line in text.split("\n"):
        m = _DIRECTIVE.match(line)
        if not m:
            out.append(line if active else "")
            continue
        word, rest = m.group(1), m.group(2)
        out.append(line if active and word == "define" else "")
        if word in ("if", "ifdef", "ifndef"):
            if word == "if":
                cond = eval_int(rest, macros)
            else:
                name = rest.split()[0] if rest.split() else ""
                cond = None if macros.get(name) == UNKNOWN else int((name in macros) == (word == "ifdef"))
            decided = cond is not None
            current = active and (not decided or bool(cond))
            stack.append([active, decided and bool(cond), not decided, current])
            active = current
        elif word in ("elif", "else") and stack:
            frame = stack[-1]
            parent, taken, undecided = frame[0], frame[1], frame[2]
            cond = 1 if word == "else" else eval_int(rest, macros)
            if taken:
                current = False
            elif cond is None or undecided:
                current = parent
                frame[2] = frame[2] or cond is None
            else:
                current = parent and bool(cond)
                frame[1] = bool(cond)
            frame[3] = current
            active = current
        elif word == "endif" and stack:
            active = stack.pop()[0]
        elif active and word == "define":
            dm = re.match(r"([A-Za-z_]\w*)(\()?\s*(.*)$", rest)
            if dm:
                macros[dm.group(1)] = None if dm.group(2) else dm.group(3)
        elif active and word == "undef":
            macros.pop(rest.strip(), None)
    return out, macros


def _first_line(lines: list[str], pattern: re.Pattern[str]) -> int | None:
    for i, line in enumerate(lines, start=1):
        if pattern.search(line):
            return i
    return None


def _base_macros(stage: Stage, language: Language, caps: Mapping[str, Any], defines: Mapping[str, str]) -> dict[str, str | None]:
    macros: dict[str, str | None] = {
        "__VERSION__": "100" if language == "glsl_es_100" else "330",
        "PK_GLSL_ES_100" if language == "glsl_es_100" else "PK_GLSL_330": "1",
        "PK_VERTEX" if stage == "vertex" else "PK_FRAGMENT": "1",
        "PK_MAX_DRAW_BUFFERS": str(int(caps.get("max_draw_buffers", 1))),
        "PK_SHADOW_SAMPLERS": "1" if caps.get("shadow_samplers") else "0",
        "PK_INSTANCING": "1" if caps.get("instancing") else "0",
    }
    if language == "glsl_es_100":
        macros["GL_ES"] = "1"
        if stage == "fragment":
            macros["GL_FRAGMENT_PRECISION_HIGH"] = UNKNOWN  # device-dependent
    macros.update(defines)
    return macros


def _translate(unit: SourceUnit, language: Language, caps: Mapping[str, Any], defines: Mapping[str, str]) -> Translation:
    if language not in LANGUAGES:
        raise PasskitError(f"unknown shading language {language!r} (expected {', '.join(LANGUAGES)})")
    stage = unit.stage
    macros = _base_macros(stage, language, caps, defines)
    code, _ = active_lines(strip_comments(unit.text), macros)
    needs: list[Need] = []
    extensions: list[str] = []

    def need(capability: str, detail: str, line: int) -> None:
        file, number = unit.origin(line)
        needs.append(Need(capability, detail, file, number))

    shadow_line = _first_line(code, _SHADOW_USE)
    if shadow_line:
        extensions.append(EXT_SHADOW)
        if not caps.get("shadow_samplers"):
            need("shadow_samplers", "sampler2DShadow / SHADOW2D need GL_EXT_shadow_samplers", shadow_line)

    draw_buffers = 0  # FRAG_DATA array size
    color_line = _first_line(code, _FRAG_COLOR) if stage == "fragment" else None
    if stage == "fragment":
        widest_line = 0
        for i, line in enumerate(code, start=1):
            in_macro = _DIRECTIVE.match(line) is not None  # a #define body: its parameters are not constants
            for m in _FRAG_DATA.finditer(line):
                index = eval_int(m.group(1), macros)
                names = re.findall(r"[A-Za-z_]\w*", m.group(1))
                if in_macro and (index is None or any(n not in macros for n in names)):
                    continue  # e.g. '#define OUT(i) FRAG_DATA(i)': counted where the literal index is
                if index is None or index < 0:
                    file, number = unit.origin(i)
                    raise PasskitError(f"{file.name}:{number}: FRAG_DATA({m.group(1).strip()}): the index must be a non-negative integer constant")
                if index + 1 > draw_buffers:
                    draw_buffers, widest_line = index + 1, i
        if draw_buffers:
            if color_line:
                file, number = unit.origin(color_line)
                raise PasskitError(f"{file.name}:{number}: a fragment shader writes FRAG_COLOR or FRAG_DATA(i), not both")
            extensions.append(EXT_DRAW_BUFFERS)
            limit = int(caps.get("max_draw_buffers", 1))
            if limit < 2 or draw_buffers > limit:
                need(
                    "max_draw_buffers",
                    f"FRAG_DATA({draw_buffers - 1}) writes {draw_buffers} colour targets through {EXT_DRAW_BUFFERS}; "
                    f"max_draw_buffers = {limit}",
                    widest_line,
                )
        if _first_line(code, _DERIV_USE):
            extensions.append(EXT_DERIVATIVES)

    header = _prelude(stage, language, extensions, draw_buffers, bool(color_line), macros, defines)
    text = "\n".join(header) + "\n" + unit.text
    return Translation(
        stage=stage,
        language=language,
        text=text,
        header_lines=len(header),
        unit=unit,
        extensions=tuple(extensions) if language == "glsl_es_100" else (),
        needs=tuple(needs),
    )


def _prelude(stage: Stage, language: Language, extensions: list[str], draw_buffers: int, frag_color: bool,
             macros: Mapping[str, str | None], defines: Mapping[str, str]) -> list[str]:
    es = language == "glsl_es_100"
    lines = ["#version 100" if es else "#version 330 core"]
    if es:
        lines += [f"#extension {ext} : require" for ext in extensions]
        if stage == "vertex":
            lines += ["precision highp float;", "precision highp int;"]
        else:
            lines += [
                "#ifdef GL_FRAGMENT_PRECISION_HIGH",
                "precision highp float;",
                "precision highp int;",
                "#else",
                "precision mediump float;",
                "precision mediump int;",
                "#endif",
            ]
        lines += ["precision lowp sampler2D;", "precision lowp samplerCube;"]
        if EXT_SHADOW in extensions:
            lines.append("precision lowp sampler2DShadow;")
    for name in ("PK_GLSL_ES_100", "PK_GLSL_330", "PK_VERTEX", "PK_FRAGMENT", "PK_MAX_DRAW_BUFFERS", "PK_SHADOW_SAMPLERS", "PK_INSTANCING"):
        if name in macros:
            lines.append(f"#define {name} {macros[name]}")
    if stage == "vertex":
        lines.append(f"#define ATTRIBUTE {'attribute' if es else 'in'}")
        lines.append(f"#define VARYING {'varying' if es else 'out'}")
        instanced = macros.get("PK_INSTANCING") == "1"
        lines.append(f"#define INSTANCE_ATTRIBUTE {('attribute' if es else 'in') if instanced else 'uniform'}")
    else:
        lines.append(f"#define VARYING {'varying' if es else 'in'}")
        lines.append(f"#define FRAG_COLOR {'gl_FragColor' if es else 'pk_FragColor'}")
        lines.append(f"#define FRAG_DATA(i) {'gl_FragData' if es else 'pk_FragData'}[i]")
        if not es and frag_color:
            lines.append("layout(location = 0) out vec4 pk_FragColor;")
        if not es and draw_buffers:
            lines.append(f"layout(location = 0) out vec4 pk_FragData[{draw_buffers}];")
    if es:
        lines += ["#define TEXTURE2D(s, uv) texture2D(s, uv)", "#define TEXTURECUBE(s, dir) textureCube(s, dir)",
                  "#define SHADOW2D(s, uvz) shadow2DEXT(s, uvz)"]
    else:
        lines += ["#define TEXTURE2D(s, uv) texture(s, uv)", "#define TEXTURECUBE(s, dir) texture(s, dir)",
                  "#define SHADOW2D(s, uvz) texture(s, uvz)"]
    lines += [f"#define {k} {v}".rstrip() for k, v in defines.items()]
    return lines
