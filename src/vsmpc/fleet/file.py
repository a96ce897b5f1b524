"""The fleet scenario file: ``[[cameras]]`` and ``[[landmarks]]`` beside the single camera's tables.

::

    [[cameras]]
    position = [0.3, 0.5]          # c(t0) [m]
    velocity_min = [-2.0, -2.0]    # [m/s]
    velocity_max = [2.0, 2.0]
    sigma = 0.07                   # σ_c [m/s]
    [cameras.sensor]               # optional: the file's [sensor] otherwise
    fov_min = [-0.08, -0.08]
    fov_max = [0.08, 0.08]
    sigma = 0.005

    [[landmarks]]
    position = [0.5, 0.5]          # m_l [m]

A file has either ``[[cameras]]`` or ``[camera]`` (not both), either ``[[landmarks]]`` or ``[landmark]``; a
camera table reads exactly as ``[camera]`` does (its model's keys), so errors name ``cameras[1].sigma``.
One camera and one landmark read as a plain :class:`~vsmpc.scenario.Scenario` (the paper's layout).
"""

from __future__ import annotations

import copy
import os
from typing import Any

from vsmpc.errors import InputError
from vsmpc.fleet.scenario import MAX_CAMERAS, MAX_LANDMARKS, FleetScenario, _renamed
from vsmpc.scenario import Scenario
from vsmpc.scenario_file import FLEET_KEYS, read_document
from vsmpc.scenario_file import from_dict as single_from_dict
from vsmpc.scenario_file import to_dict as single_to_dict
from vsmpc.tables import Table


def _entries(data: dict[str, Any], key: str, single: str, limit: int) -> list[Any] | None:
    if key not in data:
        return None
    if single in data:
        raise InputError(
            single, None, f"a file with [[{key}]] has no [{single}] table (give every {single} in [[{key}]])"
        )
    entries = data[key]
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(key, entries, f"expected an array of tables [[{key}]]")
    if not entries:
        raise InputError(key, [], f"at least one {single} is needed")
    if len(entries) > limit:
        raise InputError(key, f"{len(entries)} {key}", f"at most {limit} {key} are supported")
    return entries


def from_dict(data: dict[str, Any], name: str = "scenario") -> Scenario | FleetScenario:
    """A fleet scenario from the tables of a TOML document, or a :class:`Scenario` when it has one camera and one
    landmark (or no ``[[cameras]]``/``[[landmarks]]`` at all)."""
    if not isinstance(data, dict) or not any(k in data for k in FLEET_KEYS):
        return single_from_dict(data, name)
    cams = _entries(data, "cameras", "camera", MAX_CAMERAS)
    lms = _entries(data, "landmarks", "landmark", MAX_LANDMARKS)
    rest = {k: v for k, v in data.items() if k not in FLEET_KEYS}
    cam_tables = cams if cams is not None else [rest.get("camera")]
    lm_tables = lms if lms is not None else [rest.get("landmark")]
    cameras, sensors = [], []
    base: Scenario | None = None
    for c, table in enumerate(cam_tables):
        doc = copy.copy(rest)
        if cams is not None:
            own = dict(table or {})
            sensor = own.pop("sensor", None)
            if sensor is None and "sensor" not in rest:
                raise InputError(f"cameras[{c}].sensor", None, "missing: give [cameras.sensor] or a [sensor] table")
            doc["camera"] = own
            if sensor is not None:
                doc["sensor"] = sensor
        doc["landmark"] = lm_tables[0]
        try:
            s = single_from_dict(doc, name)
        except InputError as exc:
            raise _renamed(exc, c if cams is not None else None, 0 if lms is not None else None) from None
        if base is None:
            base = s
        cameras.append(s.camera)
        sensors.append(s.sensor)
    assert base is not None
    landmarks = [base.landmark]  # landmark 0 was read with every camera
    for lm, table in enumerate(lm_tables[1:], start=1):  # the others: a position each, checked by the fleet
        t = Table(table, f"landmarks[{lm}]")
        landmarks.append(t.vec2("position"))
        t.finish()
    if len(cameras) == 1 and len(landmarks) == 1:
        return base  # the paper's layout: the single-camera loop runs it
    return FleetScenario(base, tuple(cameras), tuple(sensors), tuple(landmarks))


def load(path: str | os.PathLike[Any]) -> Scenario | FleetScenario:
    """A scenario file (or the name of a packaged scenario, fleets included): a :class:`FleetScenario` when it
    has several cameras or landmarks, else a :class:`Scenario`."""
    data, stem = read_document(path)
    return from_dict(data, name=stem)


def to_dict(f: FleetScenario) -> dict[str, Any]:
    """The tables of the fleet's TOML file: ``from_dict(to_dict(f)) == f``."""
    out = single_to_dict(f.base)
    out.pop("camera", None)
    out.pop("landmark", None)
    out.pop("sensor", None)
    cameras = []
    for c in range(f.n_cameras):
        d = single_to_dict(f.view(c, 0))
        cameras.append({**d["camera"], "sensor": d["sensor"]})
    out["cameras"] = cameras
    out["landmarks"] = [{"position": list(p)} for p in f.landmarks]
    return out


def dumps(f: FleetScenario) -> str:
    """The fleet's scenario file as TOML text (``tomli_w``'s writer and the mark of a file vsmpc wrote, as the single
    camera's :func:`vsmpc.scenario_toml.dumps`)."""
    import tomli_w

    from vsmpc.marks import toml_mark
    from vsmpc.scenario_toml import _NUMBER_ARRAY, _one_line, _plain

    head = f"{toml_mark()}\n# fleet scenario {f.name!r}: vsmpc run FILE runs it, vsmpc.load(FILE) reads it back\n\n"
    return head + _NUMBER_ARRAY.sub(_one_line, tomli_w.dumps(_plain(to_dict(f))))
