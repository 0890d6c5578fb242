"""What a Rerun recording holds, read back from its .rrd with Rerun's public chunk reader (shared by the
recording tests)."""

from __future__ import annotations

import numpy as np


def chunks_of(path) -> dict[str, list]:
    """Every chunk of the recording store, by entity path (Rerun's public chunk reader)."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def latest(chunks: dict[str, list], entity: str, column: str, t: float | None = None):
    """The value of ``column`` at ``entity`` as the viewer shows it at time ``t`` (latest at; static data win;
    ``t`` None: the static value)."""
    best, best_t = None, -1
    for chunk in chunks.get(entity, []):
        batch = chunk.to_record_batch()
        if column not in batch.schema.names:
            continue
        if chunk.is_static:
            return batch.column(column)[0].as_py()
        if t is None:
            continue
        times = batch.column("time").cast("int64").to_numpy()
        ok = times <= round(t * 1e9)
        if ok.any():
            i = int(np.flatnonzero(ok)[times[ok].argmax()])
            if times[i] > best_t:
                best, best_t = batch.column(column)[i].as_py(), times[i]
    return best


def view_names(path) -> set[str]:
    """The names of the views of the recording's blueprint."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    names: set[str] = set()
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names.update(name for names_ in batch.column("ViewBlueprint:display_name").to_pylist() for name in names_)
    return names
