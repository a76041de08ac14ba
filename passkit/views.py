"""Deprecated name of :mod:`passkit.display` (plugin API 1.1), kept for one release: import ``passkit.display``."""

import warnings

import passkit.display as _renamed

warnings.warn("passkit.views is deprecated: import passkit.display (the same names)", DeprecationWarning, stacklevel=2)


def __getattr__(name: str):
    return getattr(_renamed, name)
