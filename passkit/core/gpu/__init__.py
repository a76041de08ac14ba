"""The GL side: the device and its capability enforcement (:mod:`.device`), draw state (:mod:`.glstate`),
stencil (:mod:`.stencil`), scene geometry on the GPU (:mod:`.geometry`), the load/store actions applied
at run time (:mod:`.invalidate`) and frame execution (:mod:`.frame`)."""
