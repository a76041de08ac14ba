"""``passkit check`` for the stage itself: OpenUSD's own validators (``pxr.UsdValidation``).

:func:`validate_stage` runs every validator registered with
``UsdValidation.ValidationRegistry`` (usd-core's core, UsdGeom, UsdShade,
UsdSkel, UsdLux, UsdPhysics, UsdMedia and UsdUtils validators, plus any a USD
plugin registers), except :data:`EXCLUDED`, on the stage as opened: the
authored variant selections, every time sample (the default
``UsdValidationTimeRange``). This is what ``usdchecker --skipVariants`` runs.
Each problem becomes one :class:`Finding`; the caller logs them as warnings:
a finding never fails ``passkit check``.

Each validator runs in its own ``ValidationContext`` so that one that raises
(a plugin's Python validator, or a C++ one whose Tf error reaches Python as
``Tf.ErrorException``) is one finding naming it, and the others still run.
Tf warnings and status messages the validators post while running are dropped:
they restate the findings (UsdUtils prints "Failed to resolve reference" twice
for each dependency that ``MissingReferenceValidator`` reports).
"""

from __future__ import annotations

from dataclasses import dataclass

from pxr import Tf, Usd, UsdValidation

from passkit.core.scene.mtlx.compose import mtlx_artifact
from passkit.core.scene.stage_file import tf_message

#: Registered validators passkit does not run, and why.
EXCLUDED = {
    "usdValidation:CompositionErrorTest": "its findings are the stage's composition errors, "
    "which opening the stage already reports as warnings",
    "usdUtilsValidators:RootPackageValidator": "UsdzPackageValidator checks the root package as well "
    "(usdchecker runs one or the other)",
}


@dataclass(frozen=True)
class Finding:
    """One problem a validator found: ``site`` is a prim or property path, or a layer (``""``: none)."""

    validator: str
    site: str
    message: str

    def __str__(self) -> str:
        return ": ".join(part for part in (self.validator, self.site, self.message) if part)


def validator_names() -> list[str]:
    """The validators :func:`validate_stage` runs, sorted."""
    registered = UsdValidation.ValidationRegistry().GetAllValidatorMetadata()
    return sorted(m.name for m in registered if not m.isSuite and m.name not in EXCLUDED)


def validate_stage(stage: Usd.Stage) -> list[Finding]:
    """Every finding of every validator of :func:`validator_names` on ``stage``, validator by validator."""
    findings: list[Finding] = []
    for validator in UsdValidation.ValidationRegistry().GetOrLoadValidatorsByName(validator_names()):
        name = validator.GetMetadata().name
        with Tf.DiagnosticTrap() as trap:
            try:
                errors = UsdValidation.ValidationContext([validator]).Validate(stage)
            except Exception as err:  # a failing validator is one finding, never a crash of check
                findings.append(Finding(name, "", f"the validator failed: {type(err).__name__}: {tf_message(str(err))}"))
                errors = []
            trap.ClearWarnings()
            trap.ClearStatuses()
        found = [Finding(name, _sites(e), " ".join(e.GetMessage().split())) for e in errors if not e.HasNoError()]
        found = [f for f in found if not mtlx_artifact(f.validator, f.message)]  # docs/usd_validation.md
        findings += sorted(found, key=lambda f: (f.site, f.message))  # prims are validated in parallel
    return findings


def _sites(error: UsdValidation.ValidationError) -> str:
    return ", ".join(filter(None, map(_site, error.GetSites())))


def _site(site: UsdValidation.ValidationErrorSite) -> str:
    """The most specific place a site names: property path, prim path, spec path in a layer, or layer."""
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    layer = site.GetLayer()
    if not layer:
        return ""
    spec = site.GetPropertySpec() or site.GetPrimSpec()
    return f"{spec.path} in {layer.identifier}" if spec else layer.identifier
