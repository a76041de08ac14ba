"""passkit's USD API schemas (``passkit.schema``, ``docs/attributes.md`` section 1).

* Registration: after ``import passkit`` the schemas are OpenUSD's (fallbacks, documentation,
  ``canOnlyApplyTo``); a process with only ``PXR_PLUGINPATH_NAME`` has them too; a schema
  registry built before ``import passkit`` is a clear error.
* Drift: ``schema.usda``, the usdGenSchema output, the registry, passkit's reading and the
  docs agree.
* Every sample stage renders pixel-identically with the API schemas and with raw attributes.
* Bad input: ``passkit check`` warns once naming the prim, and the render uses the fallback.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender
from scenes import sphere_light, tiny_profile, y_up_stage

import passkit.schema
from passkit.cli import main
from passkit.core.capture import capture
from passkit.core.registry import build_registry
from passkit.core.scene.extract import extract_scene
from passkit.errors import PasskitError
from passkit.schema import PLUGIN_DIR, fallback, properties, schemas
from passkit.schema import values
from passkit.schema.check import check_stage
from passkit.schema.generate import DOCS, main as generate
from passkit.schema.reference import markdown

ROOT = Path(__file__).resolve().parents[1]
STAGES = sorted((ROOT / "stages").glob("*.usda"))
NAMES = [s.name for s in schemas()]


def _run(code: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, timeout=120, check=False)


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    return {**env, **extra}


# --------------------------------------------------------------------------- registration


def test_apply_api_after_import_gives_the_schema_fallback_and_documentation():
    stage = Usd.Stage.CreateInMemory()
    light = UsdLux.SphereLight.Define(stage, "/L").GetPrim()
    assert light.ApplyAPI("PasskitLightAPI") and light.HasAPI("PasskitLightAPI")
    exponent, rng = light.GetAttribute("passkit:falloffExponent"), light.GetAttribute("passkit:range")
    assert exponent.Get() == 1.0 and not exponent.HasAuthoredValue() and exponent.GetTypeName() == "float"
    assert rng and rng.GetTypeName() == "float" and not rng.HasValue()  # no fallback: derived from the colour
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("PasskitLightAPI")
    doc = definition.GetPropertyDefinition("passkit:range").GetDocumentation()
    assert doc.startswith("Distance at which the light's range falloff") and doc == rng.GetCustomDataByKey("userDocBrief")
    assert passkit.schema.schema("PasskitLightAPI").property_named("passkit:range").doc.startswith(doc)


def test_only_pxr_plugin_path_loads_the_same_schemas_without_passkit():
    path = subprocess.run([sys.executable, "-m", "passkit", "schema", "path"], capture_output=True, text=True, check=True).stdout.strip()
    assert Path(path) == PLUGIN_DIR and (Path(path) / "plugInfo.json").is_file()
    proc = _run("""
        import sys
        from pxr import Usd, UsdLux
        stage = Usd.Stage.CreateInMemory()
        light = UsdLux.SphereLight.Define(stage, "/L").GetPrim()
        assert light.ApplyAPI("PasskitLightAPI"), "ApplyAPI failed"
        attr = light.GetAttribute("passkit:falloffExponent")
        print(attr.Get(), attr.GetCustomDataByKey("userDocBrief"), light.GetAttribute("passkit:range").GetTypeName())
        assert "passkit" not in sys.modules
    """, _env(PXR_PLUGINPATH_NAME=path))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("1.0 Exponent of the range falloff") and proc.stdout.strip().endswith("float")


def test_a_schema_registry_built_before_import_passkit_is_a_clear_error():
    opened_first = """
        from pxr import Usd
        Usd.Stage.CreateInMemory().DefinePrim("/L", "SphereLight")  # builds OpenUSD's schema registry
        import passkit
        print("imported")
    """
    proc = _run(opened_first, _env())
    assert proc.returncode != 0 and "imported" not in proc.stdout
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("passkit.schema.SchemaRegistrationError: OpenUSD's schema registry was built before passkit registered its schemas")
    assert "import passkit before opening any stage" in last and f"PXR_PLUGINPATH_NAME={PLUGIN_DIR}" in last
    proc = _run(opened_first, _env(PXR_PLUGINPATH_NAME=str(PLUGIN_DIR)))  # the advice works
    assert proc.returncode == 0 and proc.stdout.strip() == "imported", proc.stderr


# --------------------------------------------------------------------------- one source of truth


def test_generated_files_and_docs_agree_with_schema_usda():
    """Fails if resources/ or docs/attributes.md is not what `python -m passkit.schema.generate` makes of schema.usda."""
    assert generate(["--check"]) == 0
    assert markdown() in DOCS.read_text()


def test_the_registry_declares_what_schema_usda_declares():
    registry = Usd.SchemaRegistry()
    for s in schemas():
        definition = registry.FindAppliedAPIPrimDefinition(s.name)
        assert definition is not None, s.name
        assert sorted(definition.GetPropertyNames()) == sorted(p.name for p in s.properties)
        assert tuple(registry.GetAPISchemaCanOnlyApplyToTypeNames(s.name)) == s.applies_to
        for p in s.properties:
            if p.is_relationship:
                assert definition.GetRelationshipDefinition(p.name), p.name
                continue
            attr = definition.GetAttributeDefinition(p.name)
            assert str(attr.GetTypeName()) == p.type_name and (attr.GetVariability() == Sdf.VariabilityUniform) == p.uniform, p.name
            assert fallback(p.name) == p.default, p.name


def _extracted(tmp_path: Path, api: bool):
    """A plane mesh and a SphereLight with no passkit values authored, extracted with or without the API schemas."""
    path = y_up_stage(tmp_path, sphere_light("L", (0, 1, 0)).replace("    float passkit:range = 3.0\n    float passkit:falloffExponent = 1.0\n", ""))
    stage = Usd.Stage.Open(str(path))
    if api:
        stage.GetPrimAtPath("/Plane").ApplyAPI("PasskitShadowCasterAPI")
        stage.GetPrimAtPath("/Plane").ApplyAPI("PasskitTerrainAPI")
        stage.GetPrimAtPath("/L").ApplyAPI("PasskitLightAPI")
    return extract_scene(stage, Usd.TimeCode.Default())


@pytest.mark.parametrize("api", [False, True], ids=["raw", "api"])
def test_extraction_reads_the_schema_fallbacks(tmp_path, api):
    scene = _extracted(tmp_path, api)
    mesh, light = scene.meshes[0], scene.lights[0]
    assert mesh.casts_shadow is fallback("passkit:castsShadow") is True
    assert mesh.terrain is fallback("passkit:terrain") is False
    assert light.falloff_exponent == fallback("passkit:falloffExponent") == 1.0
    assert fallback("passkit:range") is None and light.range == pytest.approx(math.sqrt(256 * float(np.max(light.color))))


def test_every_passkit_property_read_in_code_is_a_schema_property():
    """The `passkit:` names the readers ask for are all declared (the renames of a schema edit cannot be missed)."""
    readers = ["passkit/core/scene/lights.py", "passkit/core/scene/extract.py", "passkit/terrain.py", "passkit/stage.py",
               "plugins/footik/rigs.py", "plugins/shlight/__init__.py"]
    import re

    named = set()
    for rel in readers:
        named |= set(re.findall(r'"(passkit:[A-Za-z:]+)"', (ROOT / rel).read_text()))
    named = {n for n in named if not n.startswith(("passkit:shlight:", "passkit:post:"))}  # settings, not schema properties
    assert named and named <= set(properties()), named - set(properties())


@pytest.mark.parametrize("name", NAMES)
def test_the_documented_example_applies_the_schema(name):
    s = passkit.schema.schema(name)
    assert f"```python\n{s.example}\n```" in DOCS.read_text()
    scope: dict = {}
    exec(compile(s.example, f"<{name} example>", "exec"), scope)
    stage = scope["stage"]
    assert any(p.HasAPI(name) for p in stage.Traverse()), f"the {name} example applies it to no prim"
    assert check_stage(stage) == []  # and authors what the schema declares, as it declares it


# --------------------------------------------------------------------------- authoring and reading


def test_apply_api_authors_with_the_schema_types_and_refuses_the_wrong_prim():
    stage = Usd.Stage.CreateInMemory()
    walker = UsdGeom.Xform.Define(stage, "/Walker").GetPrim()
    with pytest.raises(PasskitError, match=r"^/Walker: API schema 'PasskitFootIKAPI' can only be applied to .*SkelRoot"):
        passkit.schema.apply_api(walker, "PasskitFootIKAPI")
    light = UsdLux.DiskLight.Define(stage, "/Disk").GetPrim()
    with pytest.raises(PasskitError, match="PasskitLightAPI has no property passkit:reach"):
        passkit.schema.apply_api(light, "PasskitLightAPI", {"passkit:reach": 2})
    assert not light.HasAPI("PasskitLightAPI")  # nothing authored by a refused call
    passkit.schema.apply_api(light, "PasskitLightAPI", {"passkit:range": 2})
    spec = stage.GetRootLayer().GetAttributeAtPath("/Disk.passkit:range")
    assert spec.typeName == Sdf.ValueTypeNames.Float and spec.default == 2.0 and not spec.custom
    with pytest.raises(PasskitError, match="no passkit API schema 'PasskitFogAPI'"):
        passkit.schema.apply_api(light, "PasskitFogAPI")


def test_values_read_the_types_of_one_kind_and_warn_once_about_others():
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(textwrap.dedent("""\
        #usda 1.0
        def SkelRoot "Walker" (prepend apiSchemas = ["PasskitFootIKAPI"])
        {
            uniform float[] passkit:footik:ankleHeight = [0.1, 0.2]
            uniform string[] passkit:footik:legs = ["a", "b", "c"]
            int passkit:footik:enable = 0
        }
        def Scope "Env"
        {
            color3f[] passkit:sh:ambient = [(1, 2, 3)]
            double passkit:glossinessOverride = 8
        }
    """))
    stage = Usd.Stage.Open(layer)
    walker, env = stage.GetPrimAtPath("/Walker"), stage.GetPrimAtPath("/Env")
    warned = []

    def warn(key, msg, *args):
        warned.append(msg % args)

    assert list(values.value(walker, "passkit:footik:ankleHeight", warn=warn)) == pytest.approx([0.1, 0.2])  # also read: float[]
    assert list(values.value(walker, "passkit:footik:legs", warn=warn)) == ["a", "b", "c"]  # string[] for token[]
    assert values.value(env, "passkit:sh:ambient", warn=warn)[0] == Gf.Vec3f(1, 2, 3)  # color3f[] is float3[]
    assert values.value(env, "passkit:glossinessOverride", warn=warn) == 8.0  # double for float
    assert not warned
    assert values.value(walker, "passkit:footik:enable", warn=warn) is True  # an int is not a bool: the fallback
    assert warned == ["/Walker: passkit:footik:enable is authored as int, not bool (PasskitFootIKAPI); read as its fallback"]


# --------------------------------------------------------------------------- API schemas and raw attributes render alike


def _without_passkit_apis(stage_path: Path, folder: Path, size=(96, 64)) -> tuple[Path, Path, int]:
    """Two small copies of a sample stage: as authored (API schemas) and with every passkit API schema removed
    (raw attributes, as stages were authored before the schemas); and how many API schemas were removed."""
    copies = []
    for name in ("api", "raw"):
        layer = Sdf.Layer.CreateAnonymous(".usda")
        src = Sdf.Layer.FindOrOpen(str(stage_path))
        for key in src.pseudoRoot.ListInfoKeys():
            if key not in ("subLayers", "subLayerOffsets"):
                layer.pseudoRoot.SetInfo(key, src.pseudoRoot.GetInfo(key))
        layer.subLayerPaths.append(str(stage_path.resolve()))
        stage = Usd.Stage.Open(layer)
        UsdRender.Settings(stage.GetPrimAtPath(str(src.pseudoRoot.GetInfo("renderSettingsPrimPath")))).GetResolutionAttr().Set(Gf.Vec2i(*size))
        removed = 0
        if name == "raw":
            for prim in stage.Traverse():
                for api in NAMES:
                    if prim.HasAPI(api):
                        assert prim.RemoveAPI(api) and not prim.HasAPI(api)
                        removed += 1
        copy = folder / f"{stage_path.stem}_{name}.usda"
        assert layer.Export(str(copy))
        copies.append(copy)
    return copies[0], copies[1], removed


@pytest.fixture(scope="module")
def registry():
    return build_registry()


@pytest.mark.gl
@pytest.mark.parametrize("stage", STAGES, ids=[p.stem for p in STAGES])
def test_each_sample_stage_renders_pixel_identically_with_api_schemas_and_raw_attributes(stage, tmp_path, registry):
    api, raw, removed = _without_passkit_apis(stage, tmp_path)
    assert removed >= 1, f"{stage.name} applies no passkit API schema"
    profile = tiny_profile(tmp_path, inherits="iphone4s")
    a = capture(str(api), profile=str(profile), registry=registry)
    b = capture(str(raw), profile=str(profile), registry=registry)
    assert a.refused is None and b.refused is None, (a.message, b.message)
    assert a.image.shape == (64, 96, 3) and a.image.std() > 1e-3
    assert a.image.tobytes() == b.image.tobytes(), f"{stage.name}: max difference {np.abs(a.image - b.image).max()}"


def test_sample_stages_author_every_passkit_property_through_its_schema():
    for stage_path in STAGES:
        assert check_stage(Usd.Stage.Open(str(stage_path))) == [], stage_path.name


# --------------------------------------------------------------------------- passkit check and bad input


def _check(path: Path, capsys) -> list[str]:
    assert main(["check", str(path), "--profile", "desktop"]) == 0
    return [line for line in capsys.readouterr().err.splitlines() if line.startswith("passkit: warning:")]


def _render(path: Path, tmp_path: Path, registry) -> np.ndarray:
    result = capture(str(path), profile=str(tiny_profile(tmp_path)), registry=registry)
    assert result.refused is None, result.message
    return result.image


@pytest.mark.gl
@pytest.mark.slow
def test_a_string_range_warns_once_naming_the_light_and_renders_with_the_derived_range(tmp_path, capsys, registry):
    good = y_up_stage(tmp_path, sphere_light("L", (0, 1, 0)).replace("    float passkit:range = 3.0\n", ""))
    reference = _render(good, tmp_path, registry)
    text = good.read_text().replace('def SphereLight "L"\n', 'def SphereLight "L" (prepend apiSchemas = ["PasskitLightAPI"])\n')
    bad = tmp_path / "bad.usda"
    bad.write_text(text.replace("    float passkit:falloffExponent", '    string passkit:range = "far"\n    float passkit:falloffExponent'))
    warnings = _check(bad, capsys)
    about = [w for w in warnings if "/L" in w]
    assert about == [f"passkit: warning: {bad}: passkit:schema: /L.passkit:range: authored as string; PasskitLightAPI declares float, "
                     "so passkit reads its fallback (none: derived from the light's colour: `max(sqrt(256 * max(colour)), 1e-3)` m, "
                     "where an inverse-square light of that colour falls to 1/256 of its brightest channel (2.5))"], warnings
    assert np.array_equal(_render(bad, tmp_path, registry), reference)


@pytest.mark.gl
@pytest.mark.slow
def test_a_light_api_on_a_mesh_warns_once_naming_the_mesh_and_changes_nothing(tmp_path, capsys, registry):
    good = y_up_stage(tmp_path, sphere_light("L", (0, 1, 0)))
    reference = _render(good, tmp_path, registry)
    bad = tmp_path / "mesh_light.usda"
    bad.write_text(good.read_text().replace('prepend apiSchemas = ["MaterialBindingAPI"]', 'prepend apiSchemas = ["MaterialBindingAPI", "PasskitLightAPI"]'))
    warnings = _check(bad, capsys)
    about = [w for w in warnings if "/Plane" in w]
    assert len(about) == 1 and about[0].startswith(f"passkit: warning: {bad}: passkit:schema: /Plane: PasskitLightAPI is applied to a Mesh, "
                                                   "which it does not apply to"), warnings
    assert np.array_equal(_render(bad, tmp_path, registry), reference)


def test_check_findings_name_the_property_and_say_each_problem(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    raw = UsdLux.SphereLight.Define(stage, "/Raw").GetPrim()
    raw.CreateAttribute("passkit:range", Sdf.ValueTypeNames.Float).Set(-2.0)
    raw.CreateAttribute("passkit:falloffExponent", Sdf.ValueTypeNames.Float).Set(0.0)  # documented: a step
    applied = passkit.schema.apply_api(UsdLux.SphereLight.Define(stage, "/Applied").GetPrim(), "PasskitLightAPI", {"passkit:range": 1.0})
    exponent = applied.GetAttribute("passkit:falloffExponent")
    exponent.Set(2.0, 1)
    exponent.Set(80.0, 5)
    mesh = UsdGeom.Mesh.Define(stage, "/Mesh").GetPrim()
    mesh.CreateAttribute("passkit:shadowProxy", Sdf.ValueTypeNames.String).Set("/Proxy")
    settings = passkit.schema.apply_api(UsdRender.Settings.Define(stage, "/Settings").GetPrim(), "PasskitRenderSettingsAPI")
    settings.CreateAttribute("passkit:footik:enable", Sdf.ValueTypeNames.Bool).Set(False)  # a free-form setting: not checked
    settings.CreateAttribute("passkit:profile", Sdf.ValueTypeNames.Token).Set("desktop")  # a token is read as well
    found = {f.site: f.message for f in check_stage(stage)}
    assert found == {
        "/Raw.passkit:range": "-2 is outside its documented range (> 0); authored without PasskitLightAPI applied "
                              '(passkit.schema.apply_api, or prim.ApplyAPI("PasskitLightAPI"))',
        "/Raw.passkit:falloffExponent": 'authored without PasskitLightAPI applied (passkit.schema.apply_api, or prim.ApplyAPI("PasskitLightAPI"))',
        "/Applied.passkit:falloffExponent": "80 at time 5 is outside its documented range (0 to 64)",
        "/Mesh.passkit:shadowProxy": "authored as an attribute; PasskitShadowCasterAPI declares a relationship, so passkit ignores it; "
                                     'authored without PasskitShadowCasterAPI applied (passkit.schema.apply_api, or prim.ApplyAPI("PasskitShadowCasterAPI"))',
    }


def test_schema_show_prints_types_fallbacks_and_docs(capsys):
    assert main(["schema", "show", "PasskitLightAPI"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("PasskitLightAPI (applies to BoundableLightBase, NonboundableLightBase (and their subtypes))\n")
    assert "  passkit:range: float; fallback none: derived from the light's colour" in out
    assert "  passkit:falloffExponent: float; fallback 1; valid 0 to 64\n      Exponent of the range falloff" in out
    assert "PasskitTerrainAPI" not in out
    assert main(["schema", "show"]) == 0
    everything = "\n" + capsys.readouterr().out
    assert all(f"\n{name} (applies to" in everything for name in NAMES)
    assert main(["schema", "show", "PasskitFogAPI"]) == 2
    assert capsys.readouterr().err.startswith("passkit: error: no passkit API schema 'PasskitFogAPI' (there are PasskitLightAPI,")
