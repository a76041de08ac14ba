"""passkit's engine room, in layers named for the stages of a frame.

==========  ==================================================================  ======================
layer       what it does                                                        may import (in core)
==========  ==================================================================  ======================
``config``  device profiles (TOML, inheritance) and the one settings rule       nothing
``scene``   USD in: open, stage modifiers, extraction to a Scene, sync          config
``shader``  the shading dialect, its glslang check, material variants, twins    config
``graph``   compile a pipeline: order, cull, validate, load/store plan; no GL   config, shader
``output``  image files (OpenImageIO), the writer thread                        config
``gpu``     the device, state, stencil, geometry upload, frame execution        every layer above
==========  ==================================================================  ======================

The modules directly in ``passkit.core`` compose the layers: :mod:`.renderer`
(one frame, stage to image), :mod:`.registry` (plugins and what they
register), :mod:`.capture` and :mod:`.bench`. Nothing in a layer imports
them, and no layer imports one outside its column (``tests/test_layers.py``).
The public plugin API (``passkit/*.py``) never imports ``passkit.core``.
"""
