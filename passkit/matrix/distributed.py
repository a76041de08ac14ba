"""``--scheduler tcp://HOST:PORT``: cells rendered on an existing ``dask.distributed`` cluster.

No shared file system is assumed. Each scene travels to the workers once,
as a zip of the files it depends on (``UsdUtils.ComputeAllDependencies``:
its layers, sublayers, references, payloads, textures), scattered to the
cluster and cached per worker by content hash; profiles travel resolved;
reference images travel in the tasks; the cells' images come back as bytes.
Workers need passkit and the plugins the matrix uses installed (``pip install
'passkit[distributed]'`` plus the plugins), and one thread each or several:
a worker process renders one cell at a time, through its one GL context.
"""

from __future__ import annotations

import hashlib
import io
import os
import tempfile
import zipfile
from dataclasses import replace
from pathlib import Path
from typing import Iterator

from passkit.errors import PasskitError
from passkit.matrix.worker import CellOutput, CellTask, run_group

#: Seconds to wait for the scheduler to answer.
CONNECT_TIMEOUT = 20


def _dependencies(path: Path) -> list[Path]:
    """The files ``path`` needs to render: itself and everything it composes or reads as an asset."""
    from pxr import UsdUtils

    layers, assets, _ = UsdUtils.ComputeAllDependencies(str(path))  # unresolved paths fail the same way locally
    files = {Path(layer.realPath) for layer in layers if layer.realPath}
    for asset in assets:
        text = str(asset)
        files.add(Path(text.split("[", 1)[0]))  # "pkg.usdz[inner.png]" travels as the package
    return sorted(f.resolve() for f in files | {path.resolve()} if f.is_file())


def pack_scene(path: str) -> tuple[str, bytes]:
    """(the stage's path inside the zip, the zip's bytes) of ``path`` and its dependencies."""
    scene = Path(path)
    if not scene.is_file():
        raise PasskitError(f"{path}: no such file")
    files = _dependencies(scene)
    root = Path(os.path.commonpath([str(f.parent) for f in files]))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for f in files:
            archive.write(f, f.relative_to(root).as_posix())
    return scene.resolve().relative_to(root).as_posix(), buffer.getvalue()


_unpacked: dict[str, str] = {}


def _unpack(data: bytes) -> str:
    """Extract a scene zip once per worker process (by content hash); the folder it went to."""
    digest = hashlib.sha256(data).hexdigest()
    folder = _unpacked.get(digest)
    if folder is None:
        folder = tempfile.mkdtemp(prefix=f"passkit-scene-{digest[:12]}-")
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            archive.extractall(folder)
        _unpacked[digest] = folder
    return folder


def run_packed_group(tasks: list[CellTask], packed: tuple[str, bytes]) -> list[CellOutput]:
    """The Dask task: unpack the scene, render the group, and name the user's paths in what it says."""
    inner, data = packed
    folder = _unpack(data)
    local = str(Path(folder) / inner)
    outputs = run_group([replace(t, scene_path=local) for t in tasks])
    original = {t.id: t.scene_label for t in tasks}
    for out in outputs:
        label = original[out.id]
        out.message = out.message.replace(local, label)
        out.warnings = [w.replace(local, label) for w in out.warnings]
    return outputs


class DaskCluster:
    """Cells sent to the ``dask.distributed`` scheduler at ``address``."""

    name = "dask"

    def __init__(self, address: str):
        try:
            import distributed
        except ImportError:
            raise PasskitError(f"--scheduler {address}: needs dask.distributed (pip install 'passkit[distributed]')") from None
        self._distributed = distributed
        try:
            self.client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise PasskitError(f"--scheduler {address}: cannot connect: {err}") from None
        self.address = address
        self.workers = len(self.client.scheduler_info().get("workers", {}))
        if self.workers == 0:
            self.close()
            raise PasskitError(f"--scheduler {address}: the cluster has no workers")

    def start(self) -> None:
        pass  # the cluster's workers are already running

    def run(self, groups: list[list[CellTask]]) -> Iterator[list[CellOutput]]:
        scattered: dict[str, object] = {}
        futures = {}
        for group in groups:
            path = group[0].scene_path
            if path not in scattered:
                try:
                    scattered[path] = self.client.scatter(pack_scene(path), hash=True)
                except PasskitError as err:
                    scattered[path] = err
            packed = scattered[path]
            if isinstance(packed, PasskitError):
                yield [CellOutput(t.id, "error", message=str(packed)) for t in group]
                continue
            futures[self.client.submit(run_packed_group, group, packed, pure=False)] = group
        for future in self._distributed.as_completed(list(futures), loop=self.client.loop):
            group = futures[future]
            try:
                yield future.result()
            except Exception as err:  # a worker lost or killed: the group's cells say so
                yield [CellOutput(t.id, "error", message=f"dask worker failed: {type(err).__name__}: {err}") for t in group]

    def close(self) -> None:
        client, self.client = getattr(self, "client", None), None
        if client is not None:
            client.close()
