"""passkit: render USD stages with a plugin-built pass pipeline under a declared device profile.

Public API::

    import passkit
    result = passkit.render("stages/basic.usda", "out.png", profile="iphone4s")
    print(result.report.frame_ms, result.report.passes)

Plugin authors import from ``passkit`` alone (``docs/plugins.md``): the
classes they subclass or return (:class:`Pass`, :class:`Pipeline`,
:class:`Setting`, :class:`StageModifier`), the ``@passkit.hookimpl`` marker
for the hooks of :mod:`passkit.hookspecs`, resource declarations
(:class:`Size`, :data:`FORMATS`, :data:`BACKBUFFER`, :data:`SCENE` and its
encoding :func:`scene_format`), the errors, and the protocols of what a pass
is handed (:class:`Builder`, :class:`Context`, :class:`SettingsView`,
:class:`ProfileView`; :mod:`passkit.contract`). Shared numeric helpers live
in public modules beside this one (:mod:`passkit.lighting`, :mod:`passkit.sh`,
:mod:`passkit.depth`, :mod:`passkit.shadows`, :mod:`passkit.display`, ...):
:data:`PUBLIC_MODULES` lists every module of the plugin API, and each one's
``__all__`` the names a plugin may import from it (docs/plugins.md shows the
same list; tests hold the docs, the shipped plugins and the ``passkit plugin
new`` template to it). None of these import ``passkit.core``; the core
implements them.
``passkit.API_VERSION`` is the version of this plugin contract
(``"MAJOR.MINOR"``); a plugin module declares the version it is written for
as ``PASSKIT_API`` (docs/plugins.md).

Importing passkit registers its USD schemas (``PasskitLightAPI`` and the rest,
:mod:`passkit.schema`, ``docs/attributes.md`` section 1) with OpenUSD, which
must happen before any stage is opened: a schema registry already built
without them is a :class:`passkit.schema.SchemaRegistrationError`.
"""


#: The modules of the plugin API, the only ones a plugin imports from (``from passkit.x import y`` with ``y`` in
#: ``passkit.x.__all__``); everything else, ``passkit.core`` above all, is the implementation and may change.
PUBLIC_MODULES = (
    "passkit",
    "passkit.hookspecs",
    "passkit.passes",
    "passkit.modifiers",
    "passkit.contract",
    "passkit.resources",
    "passkit.hdr",
    "passkit.drawstate",
    "passkit.profile_view",
    "passkit.errors",
    "passkit.model",
    "passkit.stage",
    "passkit.schema.values",
    "passkit.meshes",
    "passkit.triangulate",
    "passkit.textures",
    "passkit.terrain",
    "passkit.vectors",
    "passkit.lighting",
    "passkit.falloff",
    "passkit.surface_model",
    "passkit.preview",
    "passkit.sh",
    "passkit.dome",
    "passkit.depth",
    "passkit.color",
    "passkit.packing",
    "passkit.shadows",
    "passkit.display",
)

import pluggy

from passkit.schema import register_schemas

register_schemas()  # before any module below can open a stage

from passkit.contract import Builder, Context, Geometry, ProfileView, SettingsView, Shape, Stencil
from passkit.errors import CapabilityError, PasskitError
from passkit.hdr import LDR_RANGE, SCENE, scene_encoding, scene_format
from passkit.hookspecs import API_VERSION
from passkit.modifiers import StageModifier
from passkit.model import CameraMatrices, basis_from_direction
from passkit.passes import FullscreenDraw, Pass, Pipeline, Setting, declare_fullscreen
from passkit.resources import BACKBUFFER, FORMATS, SCENE_DEPTH, Encoding, Format, Size, format_info
from passkit.drawstate import DEFAULT_STATE, DrawState

from passkit._version import __version__

hookimpl = pluggy.HookimplMarker("passkit")


def render(*args, **kwargs):
    """Render a stage to an image; see :func:`passkit.core.renderer.render`."""
    from passkit.core.renderer import render as _render

    return _render(*args, **kwargs)


__all__ = [
    "API_VERSION",
    "BACKBUFFER",
    "FORMATS",
    "LDR_RANGE",
    "PUBLIC_MODULES",
    "SCENE",
    "SCENE_DEPTH",
    "Builder",
    "CameraMatrices",
    "CapabilityError",
    "Context",
    "DEFAULT_STATE",
    "DrawState",
    "Encoding",
    "Format",
    "FullscreenDraw",
    "Geometry",
    "Pass",
    "PasskitError",
    "Pipeline",
    "ProfileView",
    "Setting",
    "SettingsView",
    "Shape",
    "Size",
    "StageModifier",
    "Stencil",
    "__version__",
    "basis_from_direction",
    "declare_fullscreen",
    "format_info",
    "hookimpl",
    "render",
    "scene_encoding",
    "scene_format",
]
