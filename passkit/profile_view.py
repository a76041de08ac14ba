"""A device profile as passes see it: the read-only view the core's resolved profile satisfies.

Its own module so that the modules below the pass contract (:mod:`passkit.hdr`,
:mod:`passkit.display`) can name it without importing :mod:`passkit.contract`,
which re-exports it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

__all__ = ["ProfileView"]


@runtime_checkable
class ProfileView(Protocol):
    """A device profile as passes see it.

    ``caps``: capability name -> value (booleans, limits such as ``max_texture_size``);
    ``backbuffer`` and ``internal``: (width, height) pixels; ``settings``: the
    profile's setting defaults.
    """

    name: str
    description: str
    caps: Mapping[str, Any]
    backbuffer: tuple[int, int]
    internal: tuple[int, int]
    settings: Mapping[str, Any]
