"""Deprecated name of :mod:`passkit.drawstate` (plugin API 1.1), kept for one release: import ``passkit.drawstate``."""

import warnings

import passkit.drawstate as _renamed

warnings.warn("passkit.state is deprecated: import passkit.drawstate (the same names)", DeprecationWarning, stacklevel=2)


def __getattr__(name: str):
    return getattr(_renamed, name)
