"""The types a plugin is handed: the builder, the pass context, the settings and profile views.

These are :class:`typing.Protocol` s. The core implements them
(``passkit.core.graph.compile.PassBuilder``, ``passkit.core.gpu.frame.PassContext``,
``passkit.core.config.settings.Settings``, ``passkit.core.config.profile.Profile``) and a
test holds each implementation to its protocol; a plugin types against these
and never imports ``passkit.core``. What is listed here is the stable
contract (``docs/plugins.md``); anything else on the objects is not.

Units and conventions: sizes are ``(width, height)`` in pixels; matrices are
numpy ``(4, 4)`` arrays in the column-vector convention (``clip = P @ V @
world``), passkit world space right-handed, +Y up, metres.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from passkit.profile_view import ProfileView

if TYPE_CHECKING:  # pragma: no cover
    import moderngl
    import numpy as np

    from passkit.model import CameraMatrices, Mesh, Scene, Texture
    from passkit.resources import Encoding, Size
    from passkit.drawstate import DrawState
    from passkit.display import View

__all__ = ["Builder", "Context", "Geometry", "ProfileView", "SettingsView", "Shape", "Stencil"]


@runtime_checkable
class SettingsView(Protocol):
    """Read-only resolved settings: ``settings["lpp.stencil"]``, typed by each :class:`passkit.Setting`."""

    def __getitem__(self, key: str) -> Any: ...

    def __iter__(self) -> Iterator[str]: ...

    def __len__(self) -> int: ...

    def origin(self, key: str) -> str:
        """Where the value came from: ``default``, ``pipeline``, ``profile``, ``stage`` or ``--set``."""
        ...


@runtime_checkable
class Builder(Protocol):
    """What ``Pass.setup(builder, settings, profile)`` declares through. No GL here.

    Resource names are frame-wide: a pass ``create`` s what it produces, ``read`` s
    and ``write`` s what others produce; the graph orders passes by these, culls
    passes whose results nobody reads, and allocates (and aliases) the targets.
    """

    @property
    def pass_name(self) -> str: ...

    def create(self, name: str, format: str, size: Size, *, view: View = "color", encoding: Encoding | None = None) -> str:
        """Declare a render target this pass produces (format: :data:`passkit.resources.FORMATS`; ``view``: how
        ``--aov`` shows it, :mod:`passkit.views`; ``encoding``: how it stores its values, ``None`` as they are)."""
        ...

    def read(self, name: str, *, compare: bool = False) -> str:
        """Declare a resource (or provided interface) this pass samples; returns the resource's name
        (``compare``: as a depth-compare shadow texture)."""
        ...

    def write(self, name: str) -> str:
        """Declare a resource another pass created that this pass draws into (after its creator)."""
        ...

    def provide(self, interface: str, resource: str) -> str:
        """Offer a resource this pass creates or writes under an interface name (:data:`passkit.resources.SCENE_DEPTH`)."""
        ...

    def format_of(self, name: str) -> str:
        """The format of a resource or interface an earlier pass declared."""
        ...

    def framebuffer(
        self, name: str, color: list[str] | tuple[str, ...] = (), depth: str | None = None, *, depth_writes: bool = True,
        clear: bool | str | list[str] | tuple[str, ...] = False, overwrite: bool | str | list[str] | tuple[str, ...] = False,
        samples_after: bool | str | list[str] | tuple[str, ...] = False,
    ) -> str:
        """Declare a framebuffer of this pass's resources (``depth_writes=False``: depth tested only).

        ``clear``, ``overwrite``, ``samples_after`` (``True`` or attachment names): what
        ``execute`` does to the attachments, from which the graph picks their load and
        store actions (``docs/loadstore.md``). Since API 1.1.
        """
        ...

    def program(self, name: str, vertex: str, fragment: str, defines: dict[str, Any] | None = None) -> str:
        """Declare a program from the pass's ``shader_dir`` (or the shared includes), with ``#define`` s."""
        ...

    def require(self, capability: str, detail: str) -> None:
        """Refuse the pass on a profile without ``capability`` (an exit-3 error naming both)."""
        ...

    def side_effect(self) -> None:
        """Keep this pass even if nothing reads what it produces."""
        ...

    def publish(self, name: str) -> str:
        """Declare per-frame data this pass provides (``ctx.publish(name, value)`` in ``execute``)."""
        ...

    def consume(self, name: str, *, optional: bool = False) -> str:
        """Declare per-frame data another pass provides; ordered after it like a resource."""
        ...


@runtime_checkable
class Shape(Protocol):
    """A small shape (light volume, quad) drawn once per row of per-instance ``vec4`` data."""

    def draw(self, program: moderngl.Program, data: np.ndarray) -> int:
        """Draw one instance per row of ``data`` ((N, 4 * names) float32); returns the draw calls issued."""
        ...

    def draw_each(self, program: moderngl.Program, data: np.ndarray, before: Any = None) -> int:
        """One draw per row, calling ``before(i)`` ahead of draw ``i`` (per-draw state such as a stencil bit)."""
        ...


@runtime_checkable
class Geometry(Protocol):
    """The frame's scene geometry on the GPU (``ctx.geometry``), drawn through ``mesh.vert`` programs.

    ``cull_back_faces`` is the ``scene.cull_back_faces`` setting: ``draw`` culls the back faces of
    single-sided meshes only when it is true (both faces are drawn otherwise, as usdrecord draws them).
    """

    cull_back_faces: bool

    def draw(self, program: moderngl.Program, scene: Scene, *, materials: bool = True, view_proj: np.ndarray | None = None) -> int:
        """Every opaque and masked part, frustum-culled by ``view_proj`` (world -> clip); the draw calls issued."""
        ...

    def draw_blended(self, program: moderngl.Program, scene: Scene, view: np.ndarray, view_proj: np.ndarray, before: Any = None) -> int:
        """The blended parts, back to front; ``before(mesh, copy)`` runs ahead of each copy."""
        ...

    def fullscreen(self, program: moderngl.Program) -> None:
        """One full-screen triangle (``fullscreen.vert``)."""
        ...

    def shape(self, key: str, positions: np.ndarray, indices: np.ndarray, instance_names: tuple[str, ...]) -> Shape:
        """A :class:`Shape`, uploaded once per ``key``."""
        ...

    def merged(self, meshes: list[Mesh]) -> Any:
        """Unskinned meshes merged into one world-space batch for depth-only passes (``.draw(program)``), kept per
        list of prim paths: the same meshes under new matrices (rigid bodies moving) rewrite its positions."""
        ...


@runtime_checkable
class Stencil(Protocol):
    """Stencil state (``ctx.stencil``); faces ``front``, ``back``, ``both``."""

    def func(self, compare: str, ref: int, mask: int = 0xFF, face: str = "both") -> None: ...

    def op(self, stencil_fail: str, depth_fail: str, depth_pass: str, face: str = "both") -> None: ...

    def write_mask(self, mask: int, face: str = "both") -> None: ...

    def clear(self, fbo: moderngl.Framebuffer, value: int = 0) -> None: ...

    def test(self) -> AbstractContextManager[None]:
        """The stencil test on for a block, GL defaults afterwards."""
        ...


@runtime_checkable
class Context(Protocol):
    """What ``Pass.execute(ctx, data)`` draws with: the GL objects the graph allocated for the pass.

    Since API 1.2 a pass reaches GL through these calls alone (``use``, ``clear``, ``set``,
    ``uniforms``, ``set_matrix``, ``bind``, ``bind_texture``, ``draw_fullscreen``, ``state``,
    ``geometry``): what ``program`` returns is a handle to hand back to them, not an object to
    call. ``gl`` and ``framebuffer`` (the moderngl objects) remain for plugins written for 1.1.
    """

    @property
    def pass_name(self) -> str: ...

    gl: moderngl.Context
    profile: ProfileView
    settings: SettingsView
    scene: Scene
    geometry: Geometry
    stencil: Stencil

    def texture(self, name: str) -> Any:
        """The GL texture (or renderbuffer) of a declared resource."""
        ...

    def framebuffer(self, name: str) -> moderngl.Framebuffer:
        """A framebuffer the pass declared."""
        ...

    def program(self, name: str) -> moderngl.Program:
        """A program the pass declared."""
        ...

    def size(self, name: str) -> tuple[int, int]:
        """(width, height) of a resource in pixels."""
        ...

    def set(self, program: moderngl.Program, name: str, value: Any) -> None:
        """Write a uniform if the program has it (optimised-out uniforms are skipped)."""
        ...

    def bind(self, program: moderngl.Program, sampler: str, resource: str, unit: int, *, filter: str = "linear") -> None:
        """Bind a declared resource to ``sampler`` on texture ``unit`` (``filter``: linear or nearest)."""
        ...

    def bind_compare(self, program: moderngl.Program, sampler: str, resource: str, unit: int) -> None:
        """Bind a depth resource declared with ``read(compare=True)`` as a shadow sampler."""
        ...

    def view_projection(self, aspect: float) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection) of the frame's camera for an aspect ratio (width / height)."""
        ...

    def state(self, state: DrawState | None = None, **fields: Any) -> None:
        """Declare the draw state of the pass's next draws (:class:`passkit.drawstate.DrawState`, fields replaced by
        keywords); every pass starts from :data:`passkit.drawstate.DEFAULT_STATE`."""
        ...

    def encoding(self, name: str) -> Encoding:
        """How a declared resource stores its values (its creator's :class:`passkit.resources.Encoding`)."""
        ...

    def publish(self, name: str, value: Any) -> None:
        """Provide this frame's value of declared per-frame data."""
        ...

    def consume(self, name: str) -> Any:
        """This frame's value of consumed per-frame data (None when optional and not provided)."""
        ...

    def count(self, name: str) -> AbstractContextManager[None]:
        """Count the samples the draws in the block write, in counting frames (benchmarks)."""
        ...

    @property
    def software_rasterizer(self) -> bool:
        """Whether a CPU rasteriser (llvmpipe) draws the frame, not a GPU: for a pass choosing between methods
        that draw the same pixels at different costs (``lpp.stencil = auto``). Since API 1.2."""
        ...

    def camera(self) -> CameraMatrices:
        """The frame camera's (view, projection) for the back buffer's aspect, the one every pass draws with. Since API 1.2."""
        ...

    def use(self, framebuffer: str, viewport: tuple[int, int, int, int] | None = None) -> None:
        """Draw into a declared framebuffer from now on, within ``viewport`` (x, y, width, height; default: all). Since API 1.2."""
        ...

    def clear(self, framebuffer: str, *, color: tuple[float, float, float, float] | None = None, depth: float | None = None, stencil: int | None = None) -> None:
        """:meth:`use` the framebuffer and clear what is named (colour attachments, writable depth, stencil). Since API 1.2."""
        ...

    def set_matrix(self, program: moderngl.Program, name: str, matrix: np.ndarray) -> None:
        """Write a (4, 4) column-vector matrix, or (N, 4, 4) of them, to a ``mat4`` uniform if the program has it. Since API 1.2."""
        ...

    def uniforms(self, program: moderngl.Program, **values: Any) -> None:
        """:meth:`set` for each keyword. Since API 1.2."""
        ...

    def bind_texture(self, program: moderngl.Program, sampler: str, texture: Texture, unit: int, *, wrap: tuple[str, str] = ("repeat", "repeat"), filter: str = "linear") -> None:
        """Bind an image the pass loaded (:class:`passkit.model.Texture`, uploaded once) to ``sampler`` on ``unit``. Since API 1.2."""
        ...

    def draw_fullscreen(self, program: moderngl.Program, rect: tuple[int, int, int, int] | None = None) -> None:
        """One full-screen triangle (``fullscreen.vert``) into the framebuffer in use; with ``rect`` (x, y, width,
        height pixels from the bottom left) only inside it. Since API 1.2."""
        ...
