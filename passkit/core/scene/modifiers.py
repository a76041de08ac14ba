"""Running stage modifiers: dependency order, session layer, input layers untouched."""

from __future__ import annotations

import time as time_module
from collections.abc import Iterable

from pxr import Tf, Usd

from passkit.errors import PasskitError
from passkit.modifiers import StageModifier


def order_modifiers(modifiers: Iterable[StageModifier]) -> list[StageModifier]:
    """Writers of an aspect before its readers; registration order breaks ties; cycles are errors."""
    mods = list(modifiers)
    after: dict[str, set[str]] = {m.name: set() for m in mods}
    for reader in mods:
        for writer in mods:
            if writer is not reader and set(writer.writes) & set(reader.reads):
                after[reader.name].add(writer.name)
    ordered: list[StageModifier] = []
    done: set[str] = set()
    while len(ordered) < len(mods):
        ready = [m for m in mods if m.name not in done and after[m.name] <= done]
        if not ready:
            stuck = sorted(m.name for m in mods if m.name not in done)
            raise PasskitError(f"stage modifiers depend on each other in a cycle: {', '.join(stuck)}")
        ordered.append(ready[0])
        done.add(ready[0].name)
    return ordered


def apply_modifiers(stage: Usd.Stage, modifiers: Iterable[StageModifier], time: Usd.TimeCode, settings, timings: dict[str, float] | None = None) -> list[str]:
    """Run every modifier that applies, with the session layer as edit target; returns their names.

    ``timings``, when given, receives each modifier's milliseconds (``applies`` and ``modify``) by name.
    """
    session = stage.GetSessionLayer()
    if not session.HasTimeCodesPerSecond() and stage.GetTimeCodesPerSecond() != session.timeCodesPerSecond:
        # the session layer's time codes are the stage's (its default, 24, would scale every sample a
        # modifier writes by the ratio, with rounding); authored there it also stays the stage's rate
        session.timeCodesPerSecond = stage.GetTimeCodesPerSecond()
    ran = []
    for mod in order_modifiers(modifiers):
        start = time_module.perf_counter()
        if not mod.applies(stage, settings):
            if timings is not None:
                timings[mod.name] = (time_module.perf_counter() - start) * 1e3
            continue
        inputs = [layer for layer in stage.GetUsedLayers() if layer != session]
        before = {layer.identifier: layer.dirty for layer in inputs}
        try:
            # the session layer's own edit target carries its time offset: the stage's timeCodesPerSecond
            # over the session layer's default 24, so a sample set at time code T lands at T
            with Usd.EditContext(stage, stage.GetEditTargetForLocalLayer(session)):
                mod.modify(stage, time, settings)
        except (PasskitError, Tf.ErrorException):  # a Tf error is OpenUSD failing to read the stage: the CLI names the file
            raise
        except Exception as err:
            raise PasskitError(f"stage modifier '{mod.name}' failed: {type(err).__name__}: {err}") from err
        touched = [
            layer.identifier
            for layer in inputs
            if layer.dirty and not before.get(layer.identifier, False)
        ]
        if touched:
            raise PasskitError(f"stage modifier '{mod.name}' edited input layer {touched[0]}; modifiers may only edit the session layer")
        ran.append(mod.name)
        if timings is not None:
            timings[mod.name] = (time_module.perf_counter() - start) * 1e3
    return ran
