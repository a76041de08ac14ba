"""MaterialX on usd-core: ``.mtlx`` arcs composed through converted layers, ``ND_*`` surfaces read as passkit's surface.

* :mod:`passkit.core.scene.mtlx.compose`: repoints ``.mtlx`` arcs (no MaterialX import unless a stage has one);
* :mod:`passkit.core.scene.mtlx.convert`: a ``.mtlx`` -> an anonymous USD layer (imports MaterialX);
* :mod:`passkit.core.scene.mtlx.surface`: ``ND_*`` surface shaders and node graphs -> passkit surface inputs (no MaterialX import).

See ``docs/materialx.md``.
"""
