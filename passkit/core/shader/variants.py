"""Material variants: which shader features one material on one mesh needs, and their GPU bindings.

Every program whose vertex shader is ``mesh.vert.glsl`` is compiled on demand
in *variants*, one per set of defines (``material_features.glsl``,
``material.glsl``, ``mesh.vert.glsl``): ``SKINNED`` and ``INSTANCED`` from the
mesh, and the ``MAT_*`` features of :func:`material_variant` from the material.
A material without textures, per-vertex primvars, cut-out or occlusion has no
feature and draws with the base variant, the program as declared, reading only
``u_diffuse``, ``u_specular``, ``u_emissive``, ``u_surface`` and ``u_f90``
(:func:`constant_uniforms`).

Usages (what a pass draws the material for):

``surface``
    shading passes: every feature;
``clip``
    depth-only passes (``materials=False``): only what a masked (cut-out)
    material needs to discard its fragments.

Texture units: a variant samples at most the profile's ``max_texture_units``
minus the samplers its pass uses itself. Inputs that read the same image with
the same wrap modes and coordinates share one unit; when a material still
needs more, inputs are dropped in :data:`~passkit.model.TEXTURE_INPUTS`
order (occlusion first, diffuse colour last) and drawn as their constant (the
texture's mean), with one warning naming material, pass and profile. Material
textures sit on GL units :data:`MATERIAL_UNIT_BASE` and up, above any unit a
pass binds.

Texture-coordinate transforms (``UsdTransform2d``) are evaluated per vertex:
up to :data:`MAX_ST_SETS` distinct transforms per material (the vertex stage's
``u_mat_st`` rows, the varyings ``v_uv`` and ``v_uv_x``); a fourth warns and
shares the first set's.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from passkit.model import TEXTURE_INPUTS, Material, Mesh, TextureInput
from passkit.surface_model import glossiness_from_roughness

log = logging.getLogger("passkit")

#: vertex uniform vectors ``mesh.vert.glsl`` keeps for everything but the palette
#: (u_model 4 + u_normal_matrix 3 + u_view_proj 4 = 11, rounded up for passes' additions)
SKIN_RESERVED_VECTORS = 16

#: first GL texture unit of material textures (passes bind their own resources below it)
MATERIAL_UNIT_BASE = 8
MAX_ST_SETS = 3
#: texture input -> the define prefix the shader uses
INPUT_DEFINE = {
    "diffuseColor": "MAT_DIFFUSE",
    "emissiveColor": "MAT_EMISSIVE",
    "specularColor": "MAT_SPECULAR",
    "metallic": "MAT_METALNESS",
    "roughness": "MAT_ROUGHNESS",
    "opacity": "MAT_OPACITY",
    "normal": "MAT_NORMAL",
    "occlusion": "MAT_OCCLUSION",
}
_UV_SETS = ("v_uv", "v_uv_x.xy", "v_uv_x.zw")
_CLIP_INPUTS = ("opacity",)
_IDENTITY_ST = np.array([[1, 0, 0], [0, 1, 0]], np.float32)


@dataclass(frozen=True)
class Variant:
    """One material's features for one usage: the defines (the program variant) and what to bind.

    ``textures`` are the sampler slots in order (``u_mat_tex[i]``), ``st_rows``
    the ``u_mat_st`` vertex uniform bytes (empty without transforms), ``params``
    the bytes of ``u_mat_params`` and ``u_mat_occlusion``.
    """

    defines: tuple[tuple[str, object], ...]
    textures: tuple[TextureInput, ...] = ()
    st_rows: bytes = b""
    params: tuple[tuple[str, bytes], ...] = ()
    dropped: tuple[str, ...] = ()  # inputs whose textures did not fit the texture units


BASE = Variant(defines=())


def _st_sets(inputs: dict[str, TextureInput], where: str) -> tuple[list[np.ndarray], dict[str, int]]:
    """The distinct transforms of the inputs (identity where none) and each input's set index."""
    sets: list[np.ndarray] = []
    index: dict[str, int] = {}
    for name, tex in inputs.items():
        st = _IDENTITY_ST if tex.st is None else np.asarray(tex.st, np.float32)
        found = next((i for i, s in enumerate(sets) if np.allclose(s, st, atol=1e-7)), None)
        if found is None:
            if len(sets) < MAX_ST_SETS:
                sets.append(st)
                found = len(sets) - 1
            else:
                log.warning("material %s: more than %d texture-coordinate transforms; %s uses the first one's", where, MAX_ST_SETS, name)
                found = 0
        index[name] = found
    if all(np.allclose(s, _IDENTITY_ST) for s in sets):
        return [], {name: 0 for name in index}
    return sets, index


def material_variant(material: Material, mesh: Mesh, usage: str, units: int) -> Variant:
    """The variant that draws ``material`` on ``mesh`` for ``usage`` with ``units`` free texture units."""
    clip = usage == "clip"
    if clip and not material.masked:
        return BASE
    wanted = [n for n in TEXTURE_INPUTS if n in material.textures and (not clip or n in _CLIP_INPUTS)]
    if mesh.uvs is None:
        wanted = []  # no texture coordinates: every input takes its constant
    if "normal" in wanted and (mesh.tangents is None or clip):
        wanted.remove("normal")
    dropped: list[str] = []

    def slots_of(names):
        keys: list[tuple] = []
        for n in names:
            k = material.textures[n].key()
            if k not in keys:
                keys.append(k)
        return keys

    while len(slots_of(wanted)) > max(units, 0):
        dropped.append(wanted.pop(0))  # TEXTURE_INPUTS order: least visible first
    inputs = {n: material.textures[n] for n in reversed(TEXTURE_INPUTS) if n in wanted}
    defines: dict[str, object] = {}
    keys = slots_of(inputs)
    textures: list[TextureInput] = []
    for k in keys:
        textures.append(next(t for t in inputs.values() if t.key() == k))
    sets, set_of = _st_sets(inputs, material.path or mesh.path)
    for name, tex in inputs.items():
        prefix = INPUT_DEFINE[name]
        defines[f"{prefix}_TEX"] = keys.index(tex.key())
        defines[f"{prefix}_SWZ"] = tex.channels
        defines[f"{prefix}_UV"] = _UV_SETS[set_of[name]]
        defines[f"{prefix}_BORDER"] = border_define(tex)
    if textures:
        defines["MAT_TEXTURES"] = len(textures)
    if sets:
        defines["MAT_ST_SETS"] = len(sets)
    colors = mesh.colors is not None
    vertex_color = colors and "diffuseColor" in material.primvars and not clip
    vertex_opacity = colors and "opacity" in material.primvars and (material.masked or material.blended)
    if vertex_color:
        defines["MAT_VERTEX_COLOR"] = 1
    if vertex_opacity:
        defines["MAT_VERTEX_OPACITY"] = 1
    if vertex_color or vertex_opacity:
        defines["MAT_COLORS"] = 1
    if "normal" in inputs:
        defines["MAT_TANGENTS"] = 1
    per_pixel_base = "diffuseColor" in inputs or vertex_color
    if not clip and not material.use_specular_workflow and (per_pixel_base or "metallic" in inputs):
        defines["MAT_PER_PIXEL_METALLIC"] = 1
    if not clip and ("occlusion" in inputs or material.occlusion < 1.0):
        defines["MAT_AO"] = 1
    if material.masked:
        defines["MAT_MASKED"] = 1
    if material.blended and not clip:
        defines["MAT_BLENDED"] = 1  # opacity per pixel (u_mat_params.z, a texture or v_color.a) for the over blend
    if not clip and material.model == "simple":
        defines["MAT_SIMPLE"] = 1  # Storm's fallback surface: its simple lighting, whatever surface.model says
    if not defines:
        return BASE
    defines["MAT_PARAMS"] = 1
    params = (
        ("u_mat_params", np.array([material.metallic, material.roughness, material.opacity, material.opacity_threshold], np.float32).tobytes()),
        ("u_mat_occlusion", np.float32(material.occlusion).tobytes()),
    )
    st_rows = b"".join(np.asarray(s, np.float32).tobytes() for s in sets)
    return Variant(tuple(sorted(defines.items())), tuple(textures), st_rows, params, tuple(dropped))


def palette_joints(max_vertex_uniform_vectors: int) -> int:
    """Joints one palette holds: 3 vec4 rows each, in what the vertex budget leaves after the other uniforms.

    128 vectors (iphone4s, iphone4, ipad2) -> 37 joints; 256 (desktop) -> 80.
    """
    return max(1, (int(max_vertex_uniform_vectors) - SKIN_RESERVED_VECTORS) // 3)


def variant_defines(skinned: bool, instanced: bool, material_defines, max_vertex_uniform_vectors: int) -> dict[str, object]:
    """Every define of a mesh-program variant: ``SKINNED`` (with ``MAX_JOINTS``), ``INSTANCED`` and the material's."""
    defines = dict(material_defines)
    if skinned:
        defines["SKINNED"] = 1
        defines["MAX_JOINTS"] = palette_joints(max_vertex_uniform_vectors)
    if instanced:
        defines["INSTANCED"] = 1
    return defines


def scene_variants(scene, units: int, caps) -> list[dict[str, object]]:
    """The distinct variant defines a mesh program needs to draw ``scene`` with ``units`` free texture units
    (both usages, every part), as ``SceneGeometry.draw`` would pick them; the base variant left out."""
    found: dict[tuple, dict[str, object]] = {}
    for mesh in scene.meshes:
        instanced = mesh.instances is not None and bool(caps["instancing"])
        for part in mesh.parts:
            for usage in ("surface", "clip"):
                variant = material_variant(part.material, mesh, usage, units)
                defines = variant_defines(mesh.skin is not None, instanced, variant.defines, caps["max_vertex_uniform_vectors"])
                if defines:
                    found.setdefault(tuple(sorted(defines.items())), defines)
    return list(found.values())


def constant_uniforms(material: Material, variant: Variant) -> list[tuple[str, bytes]]:
    """The constants every variant reads (``u_diffuse`` is the base colour under per-pixel metallic; material.glsl)."""
    per_pixel = any(k == "MAT_PER_PIXEL_METALLIC" for k, _ in variant.defines)
    diffuse = material.base_color if per_pixel and material.base_color is not None else material.diffuse_color
    f90 = np.ones(3, np.float32) if material.f90 is None else np.asarray(material.f90, np.float32)
    return [
        ("u_diffuse", np.asarray(diffuse, np.float32).tobytes()),
        ("u_specular", np.asarray(material.specular_color, np.float32).tobytes()),
        ("u_emissive", np.asarray(material.emissive_color, np.float32).tobytes()),
        ("u_surface", np.array([material.glossiness, material.roughness, material.clearcoat, material.clearcoat_roughness], np.float32).tobytes()),
        ("u_f90", np.array([*f90, coat_f0(material.ior)], np.float32).tobytes()),
    ]


def coat_f0(ior: float) -> float:
    """``((1 - ior) / (1 + ior))^2``: the metallic workflow's dielectric F0 and the clearcoat's (0.04 at ior 1.5)."""
    return ((1.0 - ior) / (1.0 + ior)) ** 2 if ior != -1.0 else 1.0


# --------------------------------------------------------------------------- numpy twin


def border_define(tex: TextureInput) -> str:
    """``MAT_<INPUT>_BORDER``: the texture's width and height in texels on the axes whose wrap is ``black``, else 0."""
    h, w = tex.texture.pixels.shape[:2]
    return f"vec2({float(w if tex.wrap[0] == 'black' else 0):.1f}, {float(h if tex.wrap[1] == 'black' else 0):.1f})"


def surface(material: Material, *, base=None, metallic=None, specular=None, roughness=None, emissive=None, opacity=None, occlusion=None) -> dict[str, np.ndarray]:
    """The shader's ``Surface`` from per-pixel input values (each (N, C) or None for the constant).

    Numpy twin of ``material_surface()`` in ``material.glsl``, normal aside: ``diffuse``,
    ``specular`` (F0), ``f90``, ``emissive``, ``roughness``, ``gloss``, ``coat``, ``opacity``,
    ``occlusion``.
    """
    b = np.asarray(material.base_color if base is None else base, np.float64).reshape(-1, 3)
    if material.use_specular_workflow:
        diffuse = b if base is not None else np.asarray(material.diffuse_color, np.float64).reshape(1, 3)
        spec = np.asarray(material.specular_color if specular is None else specular, np.float64).reshape(-1, 3)
        f90 = np.ones((1, 3))
    elif base is None and metallic is None:  # the constants, as the material derived them
        diffuse = np.asarray(material.diffuse_color, np.float64).reshape(1, 3)
        spec = np.asarray(material.specular_color, np.float64).reshape(1, 3)
        f90 = np.ones((1, 3)) if material.f90 is None else np.asarray(material.f90, np.float64).reshape(1, 3)
    else:
        m = np.asarray(material.metallic if metallic is None else metallic, np.float64).reshape(-1, 1)
        r2 = coat_f0(material.ior)
        f90 = 1.0 + (b - 1.0) * m
        diffuse = b * (1 - m)
        spec = r2 * f90 + (f90 - r2 * f90) * m
    r = np.asarray(material.roughness if roughness is None else roughness, np.float64).reshape(-1)
    gloss = np.array([material.glossiness]) if roughness is None else np.array([glossiness_from_roughness(x) for x in r])
    return {
        "diffuse": diffuse,
        "specular": spec,
        "f90": f90,
        "emissive": np.asarray(material.emissive_color if emissive is None else emissive, np.float64).reshape(-1, 3),
        "roughness": r,
        "gloss": gloss,
        "coat": (float(material.clearcoat), float(material.clearcoat_roughness), coat_f0(material.ior)),
        "opacity": np.asarray(material.opacity if opacity is None else opacity, np.float64).reshape(-1),
        "occlusion": np.asarray(material.occlusion if occlusion is None else occlusion, np.float64).reshape(-1),
    }


def perturb_normal(normal: np.ndarray, tangent: np.ndarray, texel: np.ndarray) -> np.ndarray:
    """(N, 3) shading normals from a tangent-space normal map (twin of ``material_normal`` in ``material.glsl``).

    ``normal`` (N, 3) unit geometric normals, ``tangent`` (N, 4) tangents with the
    bitangent sign in w (:func:`passkit.meshes.vertex_tangents`), ``texel``
    (N, 3) the map's values in [-1, 1]: ``t`` made orthogonal to ``n``,
    ``b = cross(n, t) * w``, ``n' = normalize(t x + b y + n z)``.
    """
    n = np.asarray(normal, np.float64)
    t4 = np.asarray(tangent, np.float64)
    m = np.asarray(texel, np.float64)
    t = t4[:, :3] - n * np.sum(n * t4[:, :3], axis=1, keepdims=True)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-20)
    b = np.cross(n, t) * t4[:, 3:4]
    out = t * m[:, :1] + b * m[:, 1:2] + n * m[:, 2:3]
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-20)
