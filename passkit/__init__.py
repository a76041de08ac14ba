"""passkit: render USD stages with a plugin-built pass pipeline under a declared device profile.

Public API::

    import passkit
    result = passkit.render("stages/basic.usda", "out.png", profile="iphone4s")
    print(result.report.frame_ms, result.report.passes)

Plugin authors use :class:`passkit.Pass`, :class:`passkit.Pipeline`,
:class:`passkit.Setting`, :class:`passkit.StageModifier` and the
``@passkit.hookimpl`` marker; the hooks are documented in
:mod:`passkit.hookspecs`. ``passkit.API_VERSION`` is the version of that
plugin contract (``"MAJOR.MINOR"``); a plugin module declares the version it
is written for as ``PASSKIT_API`` (docs/plugin_discovery.md).
"""

from importlib.metadata import PackageNotFoundError, version

import pluggy

from passkit.errors import CapabilityError, PasskitError
from passkit.hookspecs import API_VERSION
from passkit.modifiers import StageModifier
from passkit.passes import Pass, Pipeline, Setting

try:
    __version__ = version("passkit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+source"

hookimpl = pluggy.HookimplMarker("passkit")


def render(*args, **kwargs):
    """Render a stage to an image; see :func:`passkit.core.renderer.render`."""
    from passkit.core.renderer import render as _render

    return _render(*args, **kwargs)


__all__ = [
    "API_VERSION",
    "CapabilityError",
    "Pass",
    "PasskitError",
    "Pipeline",
    "Setting",
    "StageModifier",
    "__version__",
    "hookimpl",
    "render",
]
