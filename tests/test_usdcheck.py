"""passkit.core.scene.usdcheck: OpenUSD's validators in ``passkit check``, as warnings."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from matrices import SAMPLE_STAGES

from passkit.core.scene.stage_file import open_stage
from passkit.core.scene.usdcheck import EXCLUDED, Finding, validate_stage, validator_names

STAGES = Path(__file__).resolve().parents[1] / "stages"
TIMEOUT_S = 300  # a bound for a hung child, not a speed: a loaded 2-core machine took a CLI call past 30 s


def faulty_stage(path: Path) -> Path:
    """A Y-up metre stage whose /World/Ball binds a material without MaterialBindingAPI and /World/Prop references a missing file."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    material = UsdShade.Material.Define(stage, "/World/Looks/Red")
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball").GetPrim()
    ball.CreateRelationship("material:binding").SetTargets([material.GetPath()])  # no MaterialBindingAPI
    UsdGeom.Xform.Define(stage, "/World/Prop").GetPrim().GetReferences().AddReference("./missing_prop.usda")
    stage.Save()
    return path


def test_the_validator_set_is_the_registry_minus_the_exclusions():
    names = validator_names()
    assert "usdShadeValidators:MaterialBindingApiAppliedValidator" in names
    assert "usdUtilsValidators:MissingReferenceValidator" in names
    assert not set(EXCLUDED) & set(names)
    assert names == sorted(names) and len(names) >= 20


@pytest.mark.parametrize("name", [p.name for p in SAMPLE_STAGES])
def test_sample_stages_are_clean(name):
    assert validate_stage(open_stage(STAGES / name)) == []


def test_binding_without_api_and_missing_reference_are_named(tmp_path):
    path = faulty_stage(tmp_path / "faulty.usda")
    findings = validate_stage(open_stage(path))
    assert findings == [
        Finding(
            "usdShadeValidators:MaterialBindingApiAppliedValidator",
            "/World/Ball",
            "Found material bindings but no MaterialBindingAPI applied on the prim </World/Ball>.",
        ),
        Finding(
            "usdUtilsValidators:MissingReferenceValidator",
            str(path),
            f"Found unresolvable external dependency '{tmp_path / 'missing_prop.usda'}'.",
        ),
    ]
    assert str(findings[0]).startswith("usdShadeValidators:MaterialBindingApiAppliedValidator: /World/Ball: Found")


def test_a_property_site_is_its_path(tmp_path):
    path = tmp_path / "shader.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetDefaultPrim(UsdShade.Material.Define(stage, "/Looks").GetPrim())
    reader = UsdShade.Shader.Define(stage, "/Looks/st")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")  # its Sdr definition says string
    stage.Save()
    [finding] = validate_stage(open_stage(path))
    assert finding.validator == "usdShadeValidators:ShaderSdrCompliance"
    assert finding.site == "/Looks/st.inputs:varname"
    assert "Expected 'string'; got 'token'" in finding.message


@pytest.mark.slow
def test_check_prints_findings_as_warnings_and_succeeds(tmp_path):
    path = faulty_stage(tmp_path / "faulty.usda")
    proc = subprocess.run(
        [sys.executable, "-m", "passkit", "check", str(path), "--pipeline", "forward"],
        capture_output=True, text=True, timeout=TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stderr
    ours = [line for line in proc.stderr.splitlines() if line.startswith("passkit:")]
    assert ours == [
        f"passkit: warning: {path}: Could not open asset @{tmp_path / 'missing_prop.usda'}@ for reference introduced by @{path}@</World/Prop>.",
        f"passkit: warning: {path}: usdShadeValidators:MaterialBindingApiAppliedValidator: /World/Ball: "
        "Found material bindings but no MaterialBindingAPI applied on the prim </World/Ball>.",
        f"passkit: warning: {path}: usdUtilsValidators:MissingReferenceValidator: {path}: "
        f"Found unresolvable external dependency '{tmp_path / 'missing_prop.usda'}'.",
    ]
    assert "Failed to resolve reference" not in proc.stderr  # UsdUtils' own Tf warnings are dropped
    assert proc.stdout.startswith("ok: pipeline 'forward'")


# A USD plugin's Python validators, registered in a child process (the registry is process-wide):
# one raises a Python exception, one a Tf error; check names each and still succeeds.
_FAILING_VALIDATORS = """
import sys
from pxr import Tf, UsdValidation
from passkit.cli import main

registry = UsdValidation.ValidationRegistry()

def python_error(stage, time_range):
    raise ValueError("no luck")

def tf_error(stage, time_range):
    Tf.RaiseRuntimeError("a Tf error")

for name, task in (("testPlugin:PythonError", python_error), ("testPlugin:TfError", tf_error)):
    registry.RegisterStageValidator(UsdValidation.ValidatorMetadata(name=name, doc="fails", keywords=["test"]), task)
sys.exit(main(["check", sys.argv[1], "--pipeline", "forward"]))
"""


@pytest.mark.slow
def test_a_failing_validator_is_one_warning_naming_it():
    stage = STAGES / "basic.usda"
    proc = subprocess.run([sys.executable, "-c", _FAILING_VALIDATORS, str(stage)], capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines() == [
        f"passkit: warning: {stage}: testPlugin:PythonError: the validator failed: ValueError: no luck",
        f"passkit: warning: {stage}: testPlugin:TfError: the validator failed: ErrorException: Python runtime error: a Tf error",
    ]
    assert proc.stdout.startswith("ok: pipeline 'forward'")
