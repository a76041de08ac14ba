"""Device profiles: the built-ins, user TOML files with inheritance, and every error naming file and key."""

from __future__ import annotations

import re

import pytest

from passkit import PasskitError
from passkit.core.config.profile import CAPS, ProfileRegistry, builtin_profile_paths, flatten_settings


@pytest.fixture
def profiles():
    return ProfileRegistry()


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- built-ins


def test_builtin_names(profiles):
    assert set(builtin_profile_paths()) == {"desktop", "ipad2", "iphone4", "iphone4s"}
    assert profiles.names() == ["desktop", "ipad2", "iphone4", "iphone4s"]


def test_every_builtin_declares_every_capability(profiles):
    for name in profiles.names():
        prof = profiles.resolve(name)
        assert set(prof.caps) == set(CAPS), name
        for cap, (kind, _) in CAPS.items():
            assert isinstance(prof.caps[cap], kind), (name, cap)
        assert prof.source, name
        assert prof.path.endswith(f"{name}.toml")


def test_iphone4s(profiles):
    p = profiles.resolve("iphone4s")
    assert p.name == "iphone4s"
    assert p.backbuffer == (480, 320)
    assert p.internal == (360, 300)
    assert p.caps["max_draw_buffers"] == 1
    assert p.caps["color_half_float"] is True
    assert p.caps["color_float"] is False
    assert p.caps["shadow_samplers"] is True
    assert p.caps["depth_texture"] is True
    assert p.caps["instancing"] is False
    assert p.caps["max_texture_size"] == 4096
    assert p.caps["max_vertex_texture_units"] == 0
    assert p.caps["shading_language"] == "glsl_es_100"
    assert p.settings == {"post.gamma": 2.0, "csm.cascades": 4, "csm.size": 256}


def test_ipad2_inherits_iphone4s_caps(profiles):
    ipad, phone = profiles.resolve("ipad2"), profiles.resolve("iphone4s")
    assert ipad.name == "ipad2"
    assert ipad.caps == phone.caps
    assert ipad.backbuffer == (1024, 768)
    assert ipad.internal == (768, 640)
    assert ipad.settings == phone.settings
    assert ipad.description != phone.description


def test_iphone4_drops_half_float(profiles):
    p, parent = profiles.resolve("iphone4"), profiles.resolve("iphone4s")
    assert p.caps["color_half_float"] is False
    assert p.caps["shadow_samplers"] is False
    assert p.caps["max_texture_size"] == 2048
    assert {k: v for k, v in p.caps.items() if k not in ("color_half_float", "shadow_samplers", "max_texture_size")} == {
        k: v for k, v in parent.caps.items() if k not in ("color_half_float", "shadow_samplers", "max_texture_size")
    }
    assert (p.backbuffer, p.internal) == ((480, 320), (360, 300))


def test_desktop(profiles):
    p = profiles.resolve("desktop")
    assert p.caps["max_draw_buffers"] == 8
    assert p.backbuffer == (1280, 720)
    assert p.internal == (1280, 720)
    assert p.caps["shading_language"] == "glsl_330"
    assert p.caps["color_float"] is True and p.caps["instancing"] is True
    assert p.settings == {"post.gamma": "srgb", "csm.cascades": 4, "csm.size": 1024}


def test_as_dict_round_trip(profiles):
    d = profiles.resolve("ipad2").as_dict()
    assert d["resolution"] == {"backbuffer": [1024, 768], "internal": [768, 640]}
    assert d["caps"]["max_draw_buffers"] == 1
    assert d["name"] == "ipad2"


def test_with_resolution(profiles):
    p = profiles.resolve("iphone4s").with_resolution((64, 32))
    assert (p.backbuffer, p.internal) == ((64, 32), (64, 32))
    assert p.caps == profiles.resolve("iphone4s").caps


# --------------------------------------------------------------------------- user files


def test_user_profile_inherits_by_name(tmp_path, profiles):
    path = write(
        tmp_path / "mine.toml",
        'inherits = "iphone4s"\ndescription = "mine"\n\n[caps]\nmax_draw_buffers = 4\ncolor_float = true\n\n'
        "[resolution]\nbackbuffer = [200, 100]\ninternal = [100, 50]\n",
    )
    p = profiles.resolve(str(path))
    assert p.name == "mine"  # defaults to the file stem
    assert p.description == "mine"
    assert p.caps["max_draw_buffers"] == 4
    assert p.caps["color_float"] is True
    assert p.caps["shading_language"] == "glsl_es_100"  # inherited
    assert (p.backbuffer, p.internal) == ((200, 100), (100, 50))
    assert p.settings == {"post.gamma": 2.0, "csm.cascades": 4, "csm.size": 256}
    assert p.path == str(path.resolve())
    assert p.source == profiles.resolve("iphone4s").source  # inherited too


def test_user_profile_inherits_resolution(tmp_path, profiles):
    path = write(tmp_path / "caps_only.toml", 'name = "caps only"\ninherits = "desktop"\n[caps]\ninstancing = false\n')
    p = profiles.resolve(path)
    assert p.name == "caps only"
    assert (p.backbuffer, p.internal) == ((1280, 720), (1280, 720))
    assert p.caps["instancing"] is False


def test_user_profile_inherits_by_relative_path(tmp_path, profiles, monkeypatch):
    write(tmp_path / "base" / "base.toml", 'inherits = "desktop"\n[caps]\nmax_draw_buffers = 3\n[resolution]\nbackbuffer = [320, 200]\ninternal = [160, 100]\n')
    write(tmp_path / "base" / "mid.toml", 'inherits = "base.toml"\n[caps]\ncolor_float = false\n')  # beside itself
    child = write(tmp_path / "devices" / "child.toml", 'inherits = "../base/mid.toml"\n[caps]\ninstancing = false\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # relative to the file, not the working directory
    p = profiles.resolve(str(child))
    assert p.name == "child"
    assert p.caps["max_draw_buffers"] == 3
    assert p.caps["color_float"] is False
    assert p.caps["instancing"] is False
    assert p.caps["shading_language"] == "glsl_330"
    assert (p.backbuffer, p.internal) == ((320, 200), (160, 100))


def test_relative_profile_path_from_cwd(tmp_path, profiles, monkeypatch):
    write(tmp_path / "rel.toml", 'inherits = "iphone4"\n')
    monkeypatch.chdir(tmp_path)
    assert profiles.resolve("rel.toml").caps["color_half_float"] is False


def test_settings_tables_flatten_and_child_wins(tmp_path, profiles):
    path = write(
        tmp_path / "s.toml",
        'inherits = "iphone4s"\n\n[settings]\n"post.exposure" = 1.5\n"post.gamma" = "srgb"\n\n'
        "[settings.csm]\ncascades = 4\n\n[settings.csm.split]\nlambda = 0.5\n",
    )
    p = profiles.resolve(path)
    assert p.settings == {"post.exposure": 1.5, "post.gamma": "srgb", "csm.cascades": 4, "csm.size": 256, "csm.split.lambda": 0.5}


def test_flatten_settings():
    assert flatten_settings({"a": {"b": 1, "c": {"d": True}}, "e.f": "x"}) == {"a.b": 1, "a.c.d": True, "e.f": "x"}
    assert flatten_settings({}) == {}


def test_standalone_profile_without_inherits(tmp_path, profiles):
    caps = "\n".join(
        f"{k} = " + ({bool: "true", int: "16", str: '"glsl_330"'}[kind]) for k, (kind, _) in CAPS.items()
    )
    path = write(tmp_path / "solo.toml", f'name = "solo"\n[caps]\n{caps}\n[resolution]\nbackbuffer = [8, 8]\n')
    p = profiles.resolve(path)
    assert p.backbuffer == p.internal == (8, 8)
    assert p.caps["max_texture_size"] == 16
    assert p.settings == {}


def test_registry_add(tmp_path, profiles):
    path = write(tmp_path / "addme.toml", 'inherits = "desktop"\n')
    profiles.add(path)
    assert "addme" in profiles.names()
    assert profiles.resolve("addme").path == str(path.resolve())


# --------------------------------------------------------------------------- errors


def _error(profiles, path) -> str:
    with pytest.raises(PasskitError) as info:
        profiles.resolve(path)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "body, key",
    [
        ('inherits = "desktop"\ncolour = 1\n', "'colour'"),
        ('inherits = "desktop"\n[caps]\nmrt = 2\n', "'caps.mrt'"),
        ('inherits = "desktop"\n[caps]\nmax_draw_buffers = "two"\n', "'caps.max_draw_buffers' must be"),
        ('inherits = "desktop"\n[caps]\nmax_draw_buffers = true\n', "'caps.max_draw_buffers' must be"),
        ('inherits = "desktop"\n[caps]\nmax_texture_size = 4096.0\n', "'caps.max_texture_size' must be"),
        ('inherits = "desktop"\n[caps]\ncolor_float = 1\n', "'caps.color_float' must be a boolean"),
        ('inherits = "desktop"\n[caps]\nshading_language = "glsl_es_300"\n', "'caps.shading_language' must be one of"),
        ('inherits = "desktop"\n[caps]\nmax_texture_units = -1\n', "'caps.max_texture_units' must be >= 0"),
        ('inherits = "desktop"\nname = 3\n', "'name' must be a string"),
        ('inherits = 7\n', "'inherits' must be a string"),
        ('inherits = "desktop"\ncaps = 3\n', "'caps' must be a table"),
        ('inherits = "desktop"\n[resolution]\nbackbuffer = [480]\n', "'resolution.backbuffer' must be [width, height]"),
        ('inherits = "desktop"\n[resolution]\nbackbuffer = [0, 320]\n', "'resolution.backbuffer' must be [width, height]"),
        ('inherits = "desktop"\n[resolution]\nbackbuffer = [480.0, 320]\n', "'resolution.backbuffer' must be [width, height]"),
        ('inherits = "desktop"\n[resolution]\nbackbuffer = "480x320"\n', "'resolution.backbuffer' must be [width, height]"),
        ('inherits = "desktop"\n[resolution]\ninternal = [true, 2]\n', "'resolution.internal' must be [width, height]"),
        ('inherits = "desktop"\n[resolution]\ndisplay = [480, 320]\n', "'resolution.display'"),
        ('inherits = "iphone4"\n[resolution]\nbackbuffer = [4000, 320]\n', "exceeds caps.max_texture_size = 2048"),
        ('[caps]\nmax_draw_buffers = 1\n[resolution]\nbackbuffer = [4, 4]\n', "missing capabilities"),
    ],
    ids=lambda v: re.sub(r"\W+", "_", v)[:40],
)
def test_errors_name_file_and_key(tmp_path, profiles, body, key):
    path = write(tmp_path / "bad.toml", body)
    msg = _error(profiles, path)
    assert msg.startswith(f"{path.resolve()}: ")
    assert key in msg


def test_missing_backbuffer_without_parent(tmp_path, profiles):
    caps = "\n".join(f"{k} = " + ({bool: "true", int: "16", str: '"glsl_330"'}[kind]) for k, (kind, _) in CAPS.items())
    path = write(tmp_path / "nores.toml", f"[caps]\n{caps}\n")
    assert "missing key 'resolution.backbuffer'" in _error(profiles, path)


def test_malformed_toml(tmp_path, profiles):
    path = write(tmp_path / "broken.toml", 'inherits = "desktop\n[caps\n')
    msg = _error(profiles, path)
    assert msg.startswith(f"{path.resolve()}: malformed TOML")


def test_error_in_parent_names_the_parent(tmp_path, profiles):
    parent = write(tmp_path / "parent.toml", 'inherits = "desktop"\n[caps]\nwarp_drive = true\n')
    child = write(tmp_path / "child.toml", 'inherits = "parent.toml"\n')
    msg = _error(profiles, child)
    assert msg.startswith(f"{parent.resolve()}: ")
    assert "'caps.warp_drive'" in msg


def test_inheritance_cycle(tmp_path, profiles):
    a = write(tmp_path / "a.toml", 'inherits = "b.toml"\n')
    b = write(tmp_path / "b.toml", 'inherits = "a.toml"\n')
    msg = _error(profiles, a)
    assert "inheritance cycle" in msg
    assert str(a.resolve()) in msg and str(b.resolve()) in msg


def test_self_inheritance_is_a_cycle(tmp_path, profiles):
    me = write(tmp_path / "me.toml", 'inherits = "me.toml"\n')
    msg = _error(profiles, me)
    assert msg.startswith(f"{me.resolve()}: profile inheritance cycle")


def test_missing_file(tmp_path, profiles):
    missing = tmp_path / "nope.toml"
    msg = _error(profiles, str(missing))
    assert "profile file not found" in msg and str(missing) in msg


def test_missing_parent_file(tmp_path, profiles):
    child = write(tmp_path / "child.toml", 'inherits = "gone.toml"\n')
    msg = _error(profiles, child)
    assert "profile file not found" in msg and "gone.toml" in msg


def test_unknown_name_lists_known(profiles):
    msg = _error(profiles, "iphone5")
    assert "unknown profile 'iphone5'" in msg
    for name in ("desktop", "ipad2", "iphone4", "iphone4s"):
        assert name in msg


def test_unknown_parent_name(tmp_path, profiles):
    child = write(tmp_path / "child.toml", 'inherits = "pixel9"\n')
    assert "unknown profile 'pixel9'" in _error(profiles, child)


def test_profile_path_is_a_directory(tmp_path, profiles):
    folder = tmp_path / "dir.toml"
    folder.mkdir()
    assert "profile file not found" in _error(profiles, str(folder))
