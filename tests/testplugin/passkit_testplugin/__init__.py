"""passkit-testplugin: a third-party passkit plugin, installed by the test suite with pip.

It provides, through ``@passkit.hookimpl``:

* pipeline ``testplugin.mrt_demo``: ``testplugin.mrt`` draws two colour
  targets through ONE framebuffer (MRT, ``FRAG_DATA(0)``/``FRAG_DATA(1)``);
  ``testplugin.resolve`` combines them into the back buffer. Needs
  ``max_draw_buffers >= 2``: refused under iphone4s, fine on desktop.
  ``testplugin_b`` declares a plugin-supplied display view
  (:func:`blue_mask_view`: its B channel as grey).
* pipeline ``testplugin.glsl330_demo``: ``testplugin.bits`` draws a
  one-pixel checkerboard with ``uint`` bit operations, GLSL 3.30 only, so
  ``passkit check`` fails under an ES 1.00 profile.
* pipeline ``testplugin.lpp_stamped``: passkit's ``lpp`` pipeline, then
  ``testplugin.stamp`` (magenta over the left quarter of the back buffer),
  declared as an extension (``extends="lpp"``), so it never lists lpp's
  passes and gains whatever lpp gains (docs/plugins.md, "Extending a pipeline").
* profile ``testplugin_tiny`` (desktop caps, 64x48).
* stage modifiers ``testplugin.tag`` (writes ``tags``) and
  ``testplugin.reader`` (reads ``tags``), registered reader first, so only
  dependency ordering makes the reader see the tag.

Like every built-in plugin it declares the plugin API it is written for,
``PASSKIT_API`` (docs/plugins.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import passkit
from passkit import Pass, Pipeline, Setting, StageModifier
from passkit.resources import BACKBUFFER, Size

HERE = Path(__file__).resolve().parent
SHADERS = HERE / "shaders"

MRT_A = "testplugin_a"
MRT_B = "testplugin_b"
TAG_PRIM = "/PasskitTestplugin"
TAG_ATTR = "testplugin:tag"
SEEN_ATTR = "testplugin:seen"

#: names of the modifiers in the order they ran (for in-process tests)
RUN_LOG: list[str] = []


def blue_mask_view(pixels, info):
    """Display view of ``testplugin_b``: channel B (1 in the upper half) as grey."""
    return np.repeat(pixels[..., 2:3], 3, axis=-1)


class MrtPass(Pass):
    name = "testplugin.mrt"
    description = "Two rgba8 colour targets written in one draw (MRT)."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        builder.create(MRT_A, "rgba8", Size.internal(), view="color")
        builder.create(MRT_B, "rgba8", Size.internal(), view=blue_mask_view)
        builder.framebuffer("mrt", color=[MRT_A, MRT_B], clear=True)
        builder.program("mrt", "fullscreen", "mrt")

    def execute(self, ctx):  # a pass without data may take the context alone
        ctx.clear("mrt", color=(0.0, 0.0, 0.0, 1.0))
        ctx.draw_fullscreen(ctx.program("mrt"))


class ResolvePass(Pass):
    name = "testplugin.resolve"
    description = "The two MRT targets -> back buffer."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        return passkit.declare_fullscreen(builder, "resolve", BACKBUFFER, inputs=[("u_a", MRT_A), ("u_b", MRT_B)], overwrite=False)

    def execute(self, ctx, draw):
        draw.run(ctx)


class BitsPass(Pass):
    name = "testplugin.bits"
    description = "A one-pixel checkerboard from uint bit operations (GLSL 3.30 only)."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        return passkit.declare_fullscreen(builder, "bits", BACKBUFFER, overwrite=False)

    def execute(self, ctx, draw):
        draw.run(ctx)


class StampPass(Pass):
    name = "testplugin.stamp"
    description = "Magenta over the left quarter (u < STAMP_U) of the presented image."
    shader_dir = SHADERS

    def setup(self, builder, settings, profile):
        return passkit.declare_fullscreen(builder, "stamp", BACKBUFFER, overwrite=False)  # drawn over what the back buffer holds

    def execute(self, ctx, draw):
        draw.run(ctx)


#: the stamp covers u < STAMP_U of the back buffer (stamp.frag.glsl), in STAMP_RGB
STAMP_U = 0.25
STAMP_RGB = (1.0, 0.0, 1.0)


class TagModifier(StageModifier):
    name = "testplugin.tag"
    description = "Authors testplugin:tag on an over prim of the session layer."
    reads = ()
    writes = ("tags",)
    settings = (Setting("testplugin.tag_value", "tagged", "Value the tag modifier authors.", kind=str),)

    def modify(self, stage, time, settings):
        RUN_LOG.append(self.name)
        prim = stage.OverridePrim(TAG_PRIM)
        from pxr import Sdf

        attr = prim.CreateAttribute(TAG_ATTR, Sdf.ValueTypeNames.String, custom=True)
        attr.Set(str(settings["testplugin.tag_value"]))


class ReaderModifier(StageModifier):
    name = "testplugin.reader"
    description = "Copies testplugin:tag to testplugin:seen ('missing' if the tag is not there yet)."
    reads = ("tags",)
    writes = ()

    def modify(self, stage, time, settings):
        RUN_LOG.append(self.name)
        from pxr import Sdf

        prim = stage.OverridePrim(TAG_PRIM)
        tag = prim.GetAttribute(TAG_ATTR)
        value = tag.Get() if tag and tag.HasAuthoredValue() else None
        prim.CreateAttribute(SEEN_ATTR, Sdf.ValueTypeNames.String, custom=True).Set(value or "missing")


PASSKIT_API = "1.2"  # the passkit plugin API this plugin is written for (docs/plugins.md)


@passkit.hookimpl
def passkit_passes():
    return [MrtPass, ResolvePass, BitsPass, StampPass]


@passkit.hookimpl
def passkit_pipelines():
    return [
        Pipeline(
            "testplugin.mrt_demo",
            ("testplugin.mrt", "testplugin.resolve"),
            description="MRT: two colour attachments in one framebuffer, resolved to the back buffer.",
        ),
        Pipeline(
            "testplugin.glsl330_demo",
            ("testplugin.bits",),
            description="A GLSL 3.30-only shader (uint bit operations).",
        ),
        Pipeline(
            "testplugin.lpp_stamped",
            (StampPass.name,),
            extends="lpp",
            description="passkit's light pre-pass, then a magenta stamp over the left quarter of the presented image.",
        ),
    ]


@passkit.hookimpl
def passkit_profiles():
    return [HERE / "testplugin_tiny.toml"]


@passkit.hookimpl
def passkit_stage_modifiers():
    # Deliberately the "wrong" order: the reader first. Dependency order must win.
    return [ReaderModifier(), TagModifier()]
