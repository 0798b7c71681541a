"""Reading recordings back (``rerun.chunk.RrdReader``): component columns, rows with their frames, layouts."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest


def _chunks(path: Path, store=None):
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    return reader.stream(store=store(reader) if store else None).to_chunks()


def read_rrd(path: Path) -> dict[str, dict[str, list]]:
    """Every component column of every entity of a recording, rows in time order, static rows first."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for chunk in _chunks(path):
        batch = chunk.to_record_batch()
        names = batch.schema.names
        order = np.argsort(batch.column("frame").to_numpy()) if "frame" in names else np.arange(batch.num_rows)
        for name in names:
            if ":" in name and not name.startswith("rerun."):
                values = batch.column(name).to_pylist()
                out[str(chunk.entity_path)][name] += [values[i] for i in order]
    return out


def read_rows(path: Path) -> dict[str, list[tuple[int | None, dict]]]:
    """Every row of every entity as ``(frame or None for static rows, {column: value})``, in frame order."""
    out: dict[str, list[tuple[int | None, dict]]] = defaultdict(list)
    for chunk in _chunks(path):
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n and not n.startswith("rerun.")]
        frames = batch.column("frame").to_pylist() if "frame" in batch.schema.names else [None] * batch.num_rows
        columns = {n: batch.column(n).to_pylist() for n in names}
        for i, frame in enumerate(frames):
            out[str(chunk.entity_path)].append((frame, {n: v[i] for n, v in columns.items() if v[i] is not None}))
    for rows in out.values():
        rows.sort(key=lambda r: -1 if r[0] is None else r[0])
    return out


def read_views(path: Path) -> dict[str, dict]:
    """The views of the layout in a recording (``.rrd``) or blueprint file (``.rbl``), by display name.

    Each view: ``class`` (e.g. ``"3D"``), ``origin``, ``contents`` (query rules) and, for 3-D
    views with eye controls, ``tracking_entity``.
    """
    views: dict[str, dict] = defaultdict(dict)
    for chunk in _chunks(path, store=lambda reader: reader.blueprints()[0]):
        entity = str(chunk.entity_path).strip("/").split("/")
        if entity[0] != "view" or len(entity) < 2:
            continue
        batch = chunk.to_record_batch()
        view = views[entity[1]]
        for column, key in (
            ("ViewBlueprint:class_identifier", "class"), ("ViewBlueprint:display_name", "name"),
            ("ViewBlueprint:space_origin", "origin"), ("ViewContents:query", "contents"),
            ("EyeControls3D:tracking_entity", "tracking_entity"),
        ):  # fmt: skip
            if column in batch.schema.names:
                value = batch.column(column).to_pylist()[-1]
                view[key] = value if key == "contents" else value[0]
    return {v["name"]: v for v in views.values() if "name" in v}


def query_matches(rules: list[str], entity: str, origin: str = "/") -> bool:
    """Whether ``entity`` is in a view whose contents are the query ``rules`` (rerun's syntax).

    Rules are ``[+|-] path[/**]`` with ``$origin`` substituted; the most specific matching
    rule decides (a longer path, then an exact path over a subtree).
    """
    entity = "/" + entity.strip("/")
    best: tuple[int, int, bool] | None = None
    for rule in rules:
        rule = rule.strip()
        include = not rule.startswith("-")
        path = rule.lstrip("+-").strip().replace("$origin", origin.rstrip("/") or "")
        subtree = path.endswith("/**") or path == "**"
        base = "/" + path.removesuffix("**").strip("/")
        base = base.rstrip("/") or "/"
        hit = entity == base or (subtree and (base == "/" or entity.startswith(base + "/")))
        if hit:
            key = (len(base), 0 if subtree else 1, include)
            best = key if best is None or key[:2] > best[:2] or (key[:2] == best[:2] and not include) else best
    return bool(best and best[2])


@pytest.fixture
def rrd_reader():
    return read_rrd


@pytest.fixture
def rrd_rows():
    return read_rows


@pytest.fixture
def rrd_views():
    return read_views


@pytest.fixture
def view_query_matches():
    return query_matches
