"""Which faces of a mesh are drawn, and how a back face is shaded, as Storm (usdrecord) does.

``usdrecord`` renders with ``UsdImagingGLRenderParams.cullStyle`` left at
``CULL_STYLE_NOTHING``: both faces of every mesh are drawn, whatever its
``doubleSided``. ``doubleSided`` decides the shading of a back face (Storm's
``MeshNormal.Fragment.DoubleSided`` / ``SingleSided`` mixins):

* ``doubleSided = 1``: the shading normal is flipped toward the viewer, so the back
  is lit like a front facing the other way;
* ``doubleSided = 0`` (the schema's default): the normal is kept, so a back face
  seen by the viewer has its normal pointing away and shows only what lights
  behind the surface (and the ambient along that normal) give it: under a camera
  light, black.

Setting ``scene.cull_back_faces`` (false by default) culls the back faces of
single-sided meshes instead, in every geometry pass of both pipelines (depth,
G-buffer, shading, shadow casters), as Storm does under
``CULL_STYLE_BACK_UNLESS_DOUBLE_SIDED``; a stage asks for it with
``passkit:scene:cull_back_faces`` on its render settings prim, a profile in its
``[settings]``.
"""

from __future__ import annotations

from passkit.passes import Setting

SETTINGS = (
    Setting(
        "scene.cull_back_faces",
        False,
        "Cull the back faces of single-sided meshes (doubleSided = 0) in every geometry pass. "
        "false (default, as usdrecord): both faces are drawn; a single-sided back face keeps its normal (dark under a camera light).",
        kind=bool,
    ),
)


def mesh_cull(double_sided: bool, cull_back_faces: bool) -> str | None:
    """The GL face culling for one mesh: ``"back"`` for a single-sided mesh when culling is asked, else None."""
    return "back" if cull_back_faces and not double_sided else None


def flips_back_normal(double_sided: bool) -> bool:
    """Whether a back face is shaded with the normal flipped toward the viewer (Storm: only double-sided meshes)."""
    return bool(double_sided)
