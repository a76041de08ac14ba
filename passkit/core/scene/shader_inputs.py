"""A UsdShade surface's inputs as passkit reads them: UsdPreviewSurface's defaults and where an input's value comes from.

Shared by the UsdPreviewSurface reader (:mod:`.material`) and the MaterialX
surfaces mapped onto it (:mod:`.mtlx.surface`).
"""

from __future__ import annotations

from pxr import UsdShade

from passkit.model import TextureInput


# UsdPreviewSurface defaults (UsdPreviewSurface specification, v2.5).
PREVIEW_DEFAULTS = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "emissiveColor": (0.0, 0.0, 0.0),
    "useSpecularWorkflow": 0,
    "specularColor": (0.0, 0.0, 0.0),
    "metallic": 0.0,
    "roughness": 0.5,
    "opacity": 1.0,
    "opacityThreshold": 0.0,
    "occlusion": 1.0,
    "normal": (0.0, 0.0, 1.0),
    "clearcoat": 0.0,
    "clearcoatRoughness": 0.01,
    "ior": 1.5,
    "displacement": 0.0,
}
COLOR_INPUTS = ("diffuseColor", "emissiveColor", "specularColor", "normal")


def value_source(shader: UsdShade.Shader, name: str, time):
    """``("value", v)``, ``("output", shader, output_name)`` or ``None`` for a shader input."""
    inp = shader.GetInput(name)
    if not inp:
        return None
    attrs = inp.GetValueProducingAttributes(False)
    if not attrs:
        return None
    attr = attrs[0]
    if UsdShade.Output.IsOutput(attr):
        return ("output", UsdShade.Shader(attr.GetPrim()), UsdShade.Output(attr).GetBaseName())
    if not attr.HasAuthoredValue() and not attr.HasValue():
        return None
    value = attr.Get(time)
    if value is None:
        return None
    return ("value", value)


def authored_value(shader: UsdShade.Shader, name: str, time, default):
    src = value_source(shader, name, time)
    if src is not None and src[0] == "value":
        return src[1]
    return default


class SurfaceInput:
    """One surface input, resolved: a constant, and maybe a texture or a per-vertex primvar."""

    def __init__(self, value, texture: TextureInput | None = None, primvar: str | None = None, key=None):
        self.value = value
        self.texture = texture
        self.primvar = primvar
        self.key = key  # mesh-dependent part of the material's cache key
