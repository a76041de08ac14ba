"""The plugin contract: pluggy hook specifications of project ``passkit``.

A plugin is a module (or object) with functions marked ``@passkit.hookimpl``,
named after the hooks below, and registered in the ``passkit`` entry-point
group of its distribution::

    [project.entry-points.passkit]
    myplugin = "my_package"

passkit's own plugins (``passkit_forward``, ``passkit_post``, ...) are
registered exactly this way, and declare the plugin API they are written for
(``PASSKIT_API = "1.2"``, see :data:`API_VERSION`). Every hook is called
with no arguments and returns a list; pluggy collects the lists of all
plugins. A ``@passkit.hookimpl`` function whose name is no hook below is an
error naming the closest hook. Hooks are small
and declarative: plugins *describe* passes, pipelines, profiles and stage
modifiers, and the core decides when to use them. A stage file never names
Python code: only installed plugins run.
"""

from __future__ import annotations

from pathlib import Path

import pluggy

from passkit.modifiers import StageModifier
from passkit.passes import Pass, Pipeline

__all__ = ["API_VERSION", "passkit_passes", "passkit_pipelines", "passkit_profiles", "passkit_stage_modifiers"]

hookspec = pluggy.HookspecMarker("passkit")

#: The version of this contract, ``"MAJOR.MINOR"`` (exported as ``passkit.API_VERSION``).
#: The minor number grows when hooks or the classes they return gain something a
#: plugin may use; the major number when something a plugin may rely on changes or
#: goes. A plugin declares the version it is written for as a ``PASSKIT_API``
#: attribute of the module its entry point names; it loads when the major numbers
#: agree and its minor number is not newer than this one (docs/plugins.md).
API_VERSION = "1.2"


@hookspec
def passkit_passes() -> list[type[Pass]]:
    """Pass classes this plugin provides (each with a unique dotted ``name``)."""


@hookspec
def passkit_pipelines() -> list[Pipeline]:
    """Named pipelines: ordered pass lists with default settings, or extensions of a registered pipeline.

    ``Pipeline(name, passes)`` lists every pass; ``Pipeline(name, passes, extends=BASE,
    before=..., after=..., replace=..., remove=...)`` is the pipeline ``BASE`` (any
    plugin's, an extension too) with those edits, then ``passes``. Extensions resolve
    once every plugin's pipelines are collected, so a pass the base gains reaches them;
    an unknown base or anchor pass, or a cycle, is an error naming the pipeline and this
    plugin (docs/plugins.md, "Extending a pipeline").
    """


@hookspec
def passkit_profiles() -> list[Path]:
    """Paths of device-profile TOML files; the file stem is the profile name."""


@hookspec
def passkit_stage_modifiers() -> list[StageModifier]:
    """Stage modifiers, run on the session layer before extraction, in dependency order."""
