"""Whether a device profile can hold a render target: the checks the graph runs at compile time, before any GL.

:class:`passkit.core.gpu.device.Device` repeats them when it creates each
resource, so nothing slips past a pass that creates resources some other way.
The table of requests and capabilities is in :mod:`passkit.core.gpu.device`.
"""

from __future__ import annotations

from passkit.core.config.profile import Profile
from passkit.errors import CapabilityError, PasskitError
from passkit.resources import format_info


def check_resource(profile: Profile, pass_name: str, resource: str, fmt: str, size: tuple[int, int], *, sampled: bool, compare: bool = False) -> None:
    """Raise :class:`CapabilityError` if ``profile`` cannot hold this render target."""
    f = format_info(fmt)
    caps = profile.caps
    refuse = lambda capability, detail: CapabilityError.refuse(  # noqa: E731
        profile=profile.name, pass_name=pass_name, resource=resource, capability=capability, detail=detail
    )
    if f.capability == "stencil_bits":
        if caps["stencil_bits"] < 8:
            raise refuse("stencil_bits", f"a stencil buffer needs stencil_bits >= 8, profile has {caps['stencil_bits']}")
    elif f.capability and not caps[f.capability]:
        raise refuse(f.capability, f"{fmt} render target")
    if f.depth and sampled and not caps["depth_texture"]:
        raise refuse("depth_texture", "sampling a depth attachment as a texture")
    if compare and not caps["shadow_samplers"]:
        raise refuse("shadow_samplers", "a depth-compare sampler (sampler2DShadow)")
    if compare and not f.depth:
        raise PasskitError(f"pass '{pass_name}': resource '{resource}': a depth-compare sampler needs a depth format, not {fmt}")
    limit = caps["max_texture_size"]
    if max(size) > limit:
        raise refuse("max_texture_size", f"{size[0]}x{size[1]} exceeds {limit}")


def check_framebuffer(profile: Profile, pass_name: str, name: str, color_count: int) -> None:
    """Raise :class:`CapabilityError` if a framebuffer has more colour attachments than the device allows."""
    limit = profile.caps["max_draw_buffers"]
    if color_count > limit:
        raise CapabilityError.refuse(
            profile=profile.name,
            pass_name=pass_name,
            resource=name,
            capability="max_draw_buffers",
            detail=f"{color_count} colour attachments in one framebuffer, the device allows {limit}",
        )
