"""The profile-driven test matrix: ``passkit matrix`` and the ``passkit.testing`` pytest plugin.

A matrix file (TOML, :mod:`passkit.matrix.spec`) names scenes, profiles,
pipelines, variants (settings) and frames; every combination is a *cell*
(:mod:`passkit.matrix.cells`) rendered in long-lived worker processes
(:mod:`passkit.matrix.worker`), compared with NVIDIA FLIP against a reference
image that inherits along the profiles' ``inherits`` chain
(:mod:`passkit.matrix.compare`, :mod:`passkit.matrix.references`), and
recorded with its outcome: ``pass``, ``fail``, ``new``, ``refused`` (with the
capability), ``error`` (with the message) or ``flaky``. The run writes
``results.json``, ``junit.xml`` and a self-contained ``report.html``
(:mod:`passkit.matrix.report`). The whole contract is in ``docs/matrix.md``.
"""
