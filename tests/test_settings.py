"""Settings: one precedence rule (pass default < pipeline < profile < stage < --set), typed, with named sources."""

from __future__ import annotations

import pytest

from passkit import PasskitError, Pipeline, Setting
from passkit.core.registry import build_registry
from passkit.core.renderer import Session
from passkit.core.config.settings import Settings, parse_assignments, resolve_settings

from conftest import make_stage


@pytest.fixture
def registry():
    """The installed plugins plus a pipeline with its own default exposure."""
    reg = build_registry()
    forward = reg.pipelines["forward"]
    reg.pipelines["tests.exposed"] = Pipeline("tests.exposed", forward.passes, settings={"post.exposure": 1.0})
    return reg


def profile_toml(tmp_path, body, name="exposed"):
    path = tmp_path / f"{name}.toml"
    path.write_text(f'inherits = "desktop"\n{body}')
    return path


EXPOSED_PROFILE = "[settings.post]\nexposure = 2.0\n"


# --------------------------------------------------------------------------- precedence


def test_precedence_default_pipeline_profile_stage_set(tmp_path, registry):
    plain = make_stage(tmp_path, "plain.usda")
    staged = make_stage(tmp_path, "staged.usda", settings={"post.exposure": 3.0})
    prof = profile_toml(tmp_path, EXPOSED_PROFILE)

    s = Session(str(plain), "desktop", "forward", registry=registry).settings
    assert (s["post.exposure"], s.origin("post.exposure")) == (0.0, "default")

    s = Session(str(plain), "desktop", "tests.exposed", registry=registry).settings
    assert (s["post.exposure"], s.origin("post.exposure")) == (1.0, "pipeline 'tests.exposed'")

    s = Session(str(plain), str(prof), "tests.exposed", registry=registry).settings
    assert s["post.exposure"] == 2.0
    assert s.origin("post.exposure") == f"profile {prof.resolve()}"

    s = Session(str(staged), str(prof), "tests.exposed", registry=registry).settings
    assert s["post.exposure"] == 3.0
    assert s.origin("post.exposure") == f"{staged}: /Render/Settings"

    s = Session(str(staged), str(prof), "tests.exposed", overrides={"post.exposure": "4"}, registry=registry).settings
    assert s["post.exposure"] == 4.0 and isinstance(s["post.exposure"], float)
    assert s.origin("post.exposure") == "--set"


def test_each_layer_only_overrides_its_own_keys(tmp_path, registry):
    staged = make_stage(tmp_path, "staged.usda", settings={"post.exposure": 3.0})
    s = Session(str(staged), "iphone4s", "forward", overrides={"post.exposure": "-1"}, registry=registry).settings
    # gamma comes from the iphone4s profile; exposure from --set over the stage
    assert s["post.gamma"] == 2.0 and s.origin("post.gamma").startswith("profile ")
    assert s["post.exposure"] == -1.0


def test_profile_settings_follow_the_profile(tmp_path, registry):
    plain = make_stage(tmp_path)
    assert Session(str(plain), "desktop", "forward", registry=registry).settings["post.gamma"] == "srgb"
    assert Session(str(plain), "iphone4s", "forward", registry=registry).settings["post.gamma"] == 2.0


def test_stage_profile_is_used_without_an_explicit_one(tmp_path, registry):
    staged = make_stage(tmp_path, profile="desktop")
    assert Session(str(staged), None, "forward", registry=registry).profile.name == "desktop"
    assert Session(str(staged), "iphone4", "forward", registry=registry).profile.name == "iphone4"  # --profile wins
    bare = make_stage(tmp_path, "bare.usda", render_settings=False)
    assert Session(str(bare), None, "forward", registry=registry).profile.name == "iphone4s"  # the default


def test_stage_resolution_replaces_the_back_buffer(tmp_path, registry):
    staged = make_stage(tmp_path, resolution=(240, 160))
    prof = Session(str(staged), "iphone4s", "forward", registry=registry).profile
    assert prof.backbuffer == (240, 160)
    assert prof.internal == (180, 150)  # 360x300 scaled by the same ratio per axis


def test_stage_pipeline_attribute_selects_the_pipeline(tmp_path, registry):
    staged = make_stage(tmp_path, extra_settings_lines=('string passkit:pipeline = "tests.exposed"',))
    session = Session(str(staged), "desktop", None, registry=registry)
    assert session.pipeline.name == "tests.exposed"
    assert session.settings["post.exposure"] == 1.0  # and its defaults apply
    assert Session(str(staged), "desktop", "forward", registry=registry).pipeline.name == "forward"  # --pipeline wins


# --------------------------------------------------------------------------- unknown keys, per source


def test_unknown_key_from_pipeline(tmp_path, registry):
    registry.pipelines["tests.typo"] = Pipeline("tests.typo", registry.pipelines["forward"].passes, settings={"post.exposur": 1.0})
    with pytest.raises(PasskitError, match=r"^pipeline 'tests.typo': unknown setting 'post.exposur' \(did you mean post.exposure\?\)$"):
        Session(str(make_stage(tmp_path)), "desktop", "tests.typo", registry=registry)


def test_unknown_key_from_profile(tmp_path, registry):
    prof = profile_toml(tmp_path, '[settings]\n"post.exposur" = 1.0\n', name="typo")
    with pytest.raises(PasskitError) as info:
        Session(str(make_stage(tmp_path)), str(prof), "forward", registry=registry)
    assert str(info.value).startswith(f"profile {prof.resolve()}: unknown setting 'post.exposur'")


def test_unknown_key_from_stage(tmp_path, registry):
    staged = make_stage(tmp_path, settings={"post.exposur": 1.0})
    with pytest.raises(PasskitError) as info:
        Session(str(staged), "desktop", "forward", registry=registry)
    assert str(info.value).startswith(f"{staged}: /Render/Settings: unknown setting 'post.exposur'")


def test_unknown_key_from_set(tmp_path, registry):
    with pytest.raises(PasskitError, match=r"^--set: unknown setting 'post.exposur' \(did you mean post.exposure\?\)$"):
        Session(str(make_stage(tmp_path)), "desktop", "forward", overrides={"post.exposur": "1"}, registry=registry)


def test_unknown_key_without_near_match_has_no_hint():
    with pytest.raises(PasskitError) as info:
        resolve_settings({"post.exposure": Setting("post.exposure", 0.0, "", kind=float)}, [("--set", {"zzz": "1"})])
    assert str(info.value) == "--set: unknown setting 'zzz'"


# --------------------------------------------------------------------------- types


def test_set_type_error(tmp_path, registry):
    with pytest.raises(PasskitError, match=r"^--set: setting 'post.exposure': expected a float, got 'abc'$"):
        Session(str(make_stage(tmp_path)), "desktop", "forward", overrides={"post.exposure": "abc"}, registry=registry)


def test_stage_type_error_names_the_stage(tmp_path, registry):
    staged = make_stage(tmp_path, settings={"post.exposure": "bright"})
    with pytest.raises(PasskitError) as info:
        Session(str(staged), "desktop", "forward", registry=registry)
    assert str(info.value).startswith(f"{staged}: /Render/Settings: setting 'post.exposure'")


def test_profile_type_error_names_the_profile(tmp_path, registry):
    prof = profile_toml(tmp_path, '[settings]\n"post.exposure" = true\n', name="boolexp")
    with pytest.raises(PasskitError) as info:
        Session(str(make_stage(tmp_path)), str(prof), "forward", registry=registry)
    assert str(info.value).startswith(f"profile {prof.resolve()}: setting 'post.exposure'")


@pytest.mark.parametrize("raw, expected", [("srgb", "srgb"), ("SRGB", "srgb"), (" sRGB ", "srgb"), ("2.2", 2.2), ("1", 1.0), (2, 2.0), (1.8, 1.8)])
def test_gamma_accepts_srgb_or_a_positive_number(raw, expected):
    setting = build_registry().declared_settings()["post.gamma"]
    assert setting.coerce(raw, "--set") == expected


@pytest.mark.parametrize("raw", ["0", "-2", "abc", "", True, None, "nan-ish"])
def test_gamma_rejects_everything_else(raw):
    setting = build_registry().declared_settings()["post.gamma"]
    with pytest.raises(PasskitError, match=r"^--set: setting 'post.gamma': expected 'srgb' or a positive number"):
        setting.coerce(raw, "--set")


def test_gamma_from_each_source(tmp_path, registry):
    staged = make_stage(tmp_path, settings={"post.gamma": 2.5})
    assert Session(str(staged), "desktop", "forward", registry=registry).settings["post.gamma"] == 2.5
    s = Session(str(staged), "desktop", "forward", overrides={"post.gamma": "srgb"}, registry=registry).settings
    assert s["post.gamma"] == "srgb"
    with pytest.raises(PasskitError, match="post.gamma"):
        Session(str(staged), "desktop", "forward", overrides={"post.gamma": "-1"}, registry=registry)


# --------------------------------------------------------------------------- Setting.coerce


@pytest.mark.parametrize("raw, expected", [("true", True), ("Yes", True), ("1", True), ("off", False), ("0", False), (False, False)])
def test_bool_setting(raw, expected):
    assert Setting("t.flag", False, "", kind=bool).coerce(raw, "--set") is expected


@pytest.mark.parametrize(
    "kind, raw",
    [(bool, "maybe"), (int, "1.5"), (int, 1.5), (int, True), (float, False), (float, "x")],
)
def test_typed_setting_rejects(kind, raw):
    with pytest.raises(PasskitError, match=r"^src: setting 't.k': expected"):
        Setting("t.k", kind(0), "", kind=kind).coerce(raw, "src")


def test_int_setting_accepts_integral_values():
    s = Setting("t.n", 1, "", kind=int)
    assert s.coerce("3", "x") == 3
    assert s.coerce(4.0, "x") == 4


def test_choices_and_bounds():
    c = Setting("t.mode", "a", "", choices=("a", "b"))
    assert c.coerce("b", "x") == "b"
    with pytest.raises(PasskitError, match=r"^x: setting 't.mode' must be one of a, b, got 'c'$"):
        c.coerce("c", "x")
    bounded = Setting("t.n", 1, "", kind=int, minimum=1, maximum=8)
    assert bounded.coerce("8", "x") == 8
    with pytest.raises(PasskitError, match=r"must be within \[1, 8\], got '9'"):
        bounded.coerce("9", "x")
    with pytest.raises(PasskitError, match=r"must be within"):
        bounded.coerce(0, "x")


# --------------------------------------------------------------------------- --set parsing and the Settings mapping


def test_parse_assignments():
    assert parse_assignments(["post.exposure=1", " post.gamma = srgb ", "a.b=x=y"]) == {
        "post.exposure": "1",
        "post.gamma": "srgb",
        "a.b": "x=y",
    }
    assert parse_assignments([]) == {}
    assert parse_assignments(["a.b="]) == {"a.b": ""}


@pytest.mark.parametrize("item", ["post.exposure", "=1", " =1", ""])
def test_parse_assignments_rejects(item):
    with pytest.raises(PasskitError, match=r"^--set: expected KEY=VALUE, got "):
        parse_assignments([item])


def test_settings_mapping():
    declared = {"a.x": Setting("a.x", 1, "", kind=int), "a.y": Setting("a.y", "s", "")}
    s = resolve_settings(declared, [("layer one", {"a.x": "2"}), ("layer two", {"a.x": 3})])
    assert isinstance(s, Settings)
    assert dict(s) == {"a.x": 3, "a.y": "s"}
    assert len(s) == 2
    assert s.origin("a.x") == "layer two" and s.origin("a.y") == "default"
    with pytest.raises(KeyError, match="not declared"):
        s["a.z"]
