"""USD scene extraction: a ``Usd.Stage`` at a time code -> :class:`~passkit.model.Scene`."""

from passkit.model import Camera, Light, Material, Mesh, MeshPart, Scene, Texture

__all__ = ["Camera", "Light", "Material", "Mesh", "MeshPart", "Scene", "Texture"]
