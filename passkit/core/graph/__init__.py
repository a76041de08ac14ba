"""The render graph without GL: compiling a pipeline (:mod:`.compile`), its load/store plan
(:mod:`.loadstore`), the program check of ``passkit check`` (:mod:`.validate`) and its text/dot views
(:mod:`.describe`)."""
