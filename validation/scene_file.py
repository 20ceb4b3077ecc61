"""Scene files and sweep files: TOML descriptions of one simulation and of a drag sweep.

A **scene file** describes a :class:`~adapters.scene.Scene` (SI units; paths relative to the file)::

    name = "pile"
    dt = 2e-6                       # [s]
    duration = 0.02                 # [s]
    gravity = [0.0, 0.0, -9.81]     # optional, default 0
    allow_unstable_dt = false       # optional
    allow_long_run = false          # optional: more than adapters.scene.MAX_STEPS (10⁹) steps
    max_initial_overlap = 0.01      # optional

    [[materials]]                   # one table per material; index 0 first
    young = 1e7
    poisson = 0.3
    density = 2500.0
    restitution = 0.5               # optional (1)
    friction_angle = 20.0           # optional (0) [degrees]

    [particles]
    file = "pile.data"              # or inline: positions = [[x, y, z], ...], radii = [...], velocities = ...,
                                    #   role = ["free", "frozen", ...] (free | frozen | kinematic), material = [0, ...]
    allow_outside_dir = false       # a file outside this file's directory (absolute, ../, a link) needs true
    format = "lammps-data"          # lammps-data | yade-text | csv
    length_unit = "m"               # m | cm | mm | um
    columns = { x = "X", r = "radius" }   # csv only: field -> column name
    roles = { 2 = "frozen" }        # file type -> free | frozen | kinematic (default free)
    materials = { 2 = 0 }           # file type -> material index (default 0)
    check_density = true            # a data file's densities must match the materials' (default true)

    [domain]                        # optional for a data file (its box); required otherwise
    lower = [0.0, 0.0, 0.0]
    upper = [0.2, 0.2, 0.3]
    periodic = [true, true, false]  # optional

    [[planes]]                      # optional
    point = [0.0, 0.0, 0.0]
    normal = [0.0, 0.0, 1.0]
    material = 0                    # optional

    [contact_model]                 # optional: damping_end, tangential_spring, coulomb_cap, tangential_damping_ratio
    [recording]                     # optional: bodies, body_states, kinetic_energy, coordination,
                                    #           sample_interval, snapshot_interval

A **sweep file** describes a drag sweep: a base preset, any :class:`~validation.drag.presets.DragSetup` field,
the grid and the engines::

    preset = "paper-mini"           # optional base (default ci-tiny)
    engines = ["reference"]         # optional
    [setup]                         # any DragSetup field; contact_model as a sub-table
    box_y = 0.6
    [grid]                          # optional: radii, speeds or froude, friction (lists)
    radii = [0.075]
    froude = [0.2, 0.5]

Every problem is one line naming the file, the key, the value and what is allowed
(:class:`SceneFileError`), before anything runs: a TOML file is a regular file of at most
:data:`MAX_TOML_BYTES` (read boundedly, :func:`adapters.files.read_bounded_text`), nested no deeper than the
parser can go, every value of its key's type.  A particle file must resolve (links followed) inside the
scene file's directory unless ``particles.allow_outside_dir = true``: a scene file from elsewhere cannot
make dragbench read, or quote in an error, a file such as ``/proc/self/environ`` or ``../../etc/passwd``; one
read with the flag must still be a regular file, and its errors quote none of its content
(:func:`adapters.particles.unquoted`).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adapters.files import read_bounded_text
from adapters.particles import FORMATS, LENGTH_UNITS, ROLE_NAMES, ParticleFileError, read_particles, unquoted
from adapters.scene import (ContactModel, Domain, Material, Particles, Plane, Recording, Role, Scene, SceneError,
                            as_name)

__all__ = ["SceneFileError", "load_scene_file", "scene_from_toml", "SweepFile", "load_sweep_file", "parse_setting",
           "apply_settings", "setup_fields"]


class SceneFileError(ParticleFileError):
    """A bad scene or sweep file, or a bad ``--set``: ``<file>: <key> = <value>: <allowed>``."""


#: the largest scene or sweep file read: a scene file with inline particles holds ~100 bytes a grain, so
#: 16 MiB is 1.6·10⁵ inline grains, 3× the largest bed dragbench runs (larger beds belong in a particle file)
MAX_TOML_BYTES = 16 * 2**20


def _read_toml(path: Path) -> dict:
    text = read_bounded_text(path, MAX_TOML_BYTES, "TOML file", SceneFileError)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(path, "file", "invalid TOML", str(exc)) from None
    except RecursionError:
        raise SceneFileError(path, "file", "nested too deeply", "arrays and tables nest a few levels at most "
                             "(the TOML parser ran out of recursion)") from None


class _Table:
    """Typed access to one TOML table; unknown keys and wrong types are SceneFileErrors naming the key."""

    def __init__(self, data, path: Path, prefix: str, allowed: tuple[str, ...]):
        self.path, self.prefix = path, prefix
        if not isinstance(data, dict):
            raise SceneFileError(path, prefix or "file", data, "must be a table")
        for key in data:
            if key not in allowed:
                raise SceneFileError(path, self.name(key), data[key], f"unknown key; allowed: {', '.join(allowed)}")
        self.data = data

    def name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, kind: str, default: Any = dataclasses.MISSING):
        if key not in self.data:
            if default is dataclasses.MISSING:
                raise SceneFileError(self.path, self.name(key), "missing", "is required")
            return default
        return _typed(self.path, self.name(key), self.data[key], kind)


def _typed(path, key: str, v, kind: str):
    """``v`` checked as ``kind``: number, integer, boolean, string, vector (3 numbers), booleans3, table,
    list, numbers (a list of numbers)."""
    def fail(what):
        raise SceneFileError(path, key, v, f"must be {what}")

    def is_number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    if kind == "number":
        if not is_number(v):
            fail("a number")
        return float(v)
    if kind == "integer":
        if isinstance(v, bool) or not isinstance(v, int):
            fail("a whole number")
        return v
    if kind == "boolean":
        if not isinstance(v, bool):
            fail("true or false")
        return v
    if kind == "string":
        if not isinstance(v, str):
            fail("a string")
        return v
    if kind == "vector":
        if not (isinstance(v, list) and len(v) == 3 and all(is_number(x) for x in v)):
            fail("3 numbers [x, y, z]")
        return tuple(float(x) for x in v)
    if kind == "booleans3":
        if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, bool) for x in v)):
            fail("3 booleans [x, y, z]")
        return tuple(v)
    if kind == "table":
        if not isinstance(v, dict):
            fail("a table")
        return v
    if kind == "list":
        if not isinstance(v, list):
            fail("a list")
        return v
    if kind == "numbers":
        if not (isinstance(v, list) and v and all(is_number(x) for x in v)):
            fail("a non-empty list of numbers")
        return [float(x) for x in v]
    raise AssertionError(kind)


def _rethrow(path, exc: SceneError):
    """A Scene constructor's error, re-raised naming the file, its fix phrased in TOML (:func:`as_toml_fix`)."""
    if isinstance(exc, SceneFileError):
        raise exc
    raise SceneFileError(path, exc.field_name, exc.value, as_toml_fix(exc.allowed)) from None


def as_toml_fix(message: str) -> str:
    """``message`` with the Scene's Python keyword fixes written as a scene file sets them:
    ``allow_unstable_dt=True`` → ``allow_unstable_dt = true`` (the Scene API speaks Python, a file TOML)."""
    return re.sub(r"\b(\w+)=(True|False)\b", lambda m: f"{m[1]} = {m[2].lower()}", message)


# ----------------------------------------------------------------------------------------------- scene files
SCENE_KEYS = ("name", "dt", "duration", "gravity", "allow_unstable_dt", "allow_long_run", "max_initial_overlap",
              "materials", "particles", "domain", "planes", "contact_model", "recording")
PARTICLE_KEYS = ("file", "format", "length_unit", "columns", "roles", "materials", "check_density", "allow_outside_dir",
                 "positions", "radii", "velocities", "angular_velocities", "role", "material")
MATERIAL_KEYS = tuple(f.name for f in dataclasses.fields(Material))
CONTACT_KEYS = tuple(f.name for f in dataclasses.fields(ContactModel))
#: each contact-model option's scene-file type, from the ContactModel field's annotation
CONTACT_KINDS = {f.name: {"float": "number", "bool": "boolean"}.get(str(f.type), "string")
                 for f in dataclasses.fields(ContactModel)}
RECORDING_KEYS = tuple(f.name for f in dataclasses.fields(Recording))


def load_scene_file(path: str | os.PathLike, allow_long_run: bool = False) -> Scene:
    """The validated Scene a TOML scene file describes (see the module docstring); ``allow_long_run`` (the
    CLI's ``--allow-long-run``) sets the file's allow_long_run."""
    path = Path(path)
    return scene_from_toml(_read_toml(path), path, allow_long_run)


def scene_from_toml(data: dict, path: Path, allow_long_run: bool = False) -> Scene:
    """The Scene of a parsed scene file ``data``; ``path`` names the file in errors and anchors relative paths;
    ``allow_long_run`` True overrides the file's allow_long_run."""
    top = _Table(data, path, "", SCENE_KEYS)
    try:
        materials = _materials(top, path)
        particles, box = _particles(top, path, materials)
        domain = _domain(top, path, box)
        planes = tuple(_plane(path, i, p) for i, p in enumerate(top.get("planes", "list", [])))
        contact = _Table(top.get("contact_model", "table", {}), path, "contact_model", CONTACT_KEYS)
        contact_model = ContactModel(**{k: contact.get(k, CONTACT_KINDS[k]) for k in contact.data})
        rec = _Table(top.get("recording", "table", {}), path, "recording", RECORDING_KEYS)
        kinds = {"bodies": "list", "body_states": "boolean", "kinetic_energy": "boolean", "coordination": "boolean",
                 "sample_interval": "number", "snapshot_interval": "number"}
        for i, b in enumerate(rec.get("bodies", "list", [])):
            _typed(path, f"recording.bodies[{i}]", b, "integer")
        recording = Recording(**{k: rec.get(k, kinds[k]) for k in rec.data})
        return Scene(materials=materials, particles=particles, domain=domain, dt=top.get("dt", "number"),
                     duration=top.get("duration", "number"), gravity=top.get("gravity", "vector", (0.0, 0.0, 0.0)),
                     planes=planes, contact_model=contact_model, recording=recording,
                     allow_unstable_dt=top.get("allow_unstable_dt", "boolean", False),
                     allow_long_run=top.get("allow_long_run", "boolean", False) or bool(allow_long_run),
                     max_initial_overlap=top.get("max_initial_overlap", "number", 0.01),
                     name=top.get("name", "string", as_name(path.stem)))
    except SceneError as exc:
        _rethrow(path, exc)


def _materials(top: _Table, path: Path) -> tuple[Material, ...]:
    raw = top.get("materials", "list")
    if not raw:
        raise SceneFileError(path, "materials", raw, "needs at least one [[materials]] table")
    out = []
    for i, m in enumerate(raw):
        t = _Table(m, path, f"materials[{i}]", MATERIAL_KEYS)
        for f in dataclasses.fields(Material):               # the fields without a default are required
            if f.default is dataclasses.MISSING and not t.has(f.name):
                raise SceneFileError(path, t.name(f.name), "missing", "is required (young, poisson, density)")
        out.append(Material(**{k: t.get(k, "string" if k == "name" else "number") for k in t.data}))
    return tuple(out)


def _type_map(path, key: str, raw: dict, kind: str) -> dict[int, Any]:
    """A TOML table keyed by file type (TOML keys are strings: "2" → 2)."""
    out = {}
    for k, v in raw.items():
        try:
            t = int(k)
        except ValueError:
            raise SceneFileError(path, f"particles.{key}", k, "keys are the file's particle types (whole numbers)") \
                from None
        out[t] = _typed(path, f"particles.{key}.{k}", v, kind)
    return out


def _particles(top: _Table, path: Path, materials) -> tuple[Particles, tuple | None]:
    t = _Table(top.get("particles", "table"), path, "particles", PARTICLE_KEYS)
    inline = [k for k in ("positions", "radii", "velocities", "angular_velocities", "role", "material") if t.has(k)]
    if t.has("file"):
        if inline:
            raise SceneFileError(path, f"particles.{inline[0]}", "given with file", "give a file or inline arrays, not both")
        fmt = t.get("format", "string")
        if fmt not in FORMATS:
            raise SceneFileError(path, "particles.format", fmt, f"allowed: {', '.join(FORMATS)}")
        unit = t.get("length_unit", "string", "m")
        if unit not in LENGTH_UNITS:
            raise SceneFileError(path, "particles.length_unit", unit, f"allowed: {', '.join(LENGTH_UNITS)}")
        columns = t.get("columns", "table", None)
        if columns is not None:
            columns = {k: _typed(path, f"particles.columns.{k}", v, "string") for k, v in columns.items()}
        file = _particle_path(path, t.get("file", "string"), t.get("allow_outside_dir", "boolean", False))
        # a file elsewhere (allowed by the flag) may hold anything (/etc/passwd): its errors quote none of it
        outside = not file.is_relative_to(path.parent.resolve())
        with unquoted() if outside else contextlib.nullcontext():
            table = read_particles(file, fmt, unit, columns)
        roles = _type_map(path, "roles", t.get("roles", "table", {}), "string")
        mats = _type_map(path, "materials", t.get("materials", "table", {}), "integer")
        particles = table.to_particles(roles, mats)
        if table.density is not None and t.get("check_density", "boolean", True):
            _check_density(path, table, particles, materials)
        return particles, table.box
    for key in ("format", "length_unit", "columns", "roles", "materials", "check_density", "allow_outside_dir"):
        if t.has(key):
            raise SceneFileError(path, f"particles.{key}", t.data[key], "applies to a particle file only (give file)")
    if not (t.has("positions") and t.has("radii")):
        raise SceneFileError(path, "particles", sorted(t.data), "give file = ..., or positions and radii")
    shapes = {"positions": "vectors", "velocities": "vectors", "angular_velocities": "vectors", "radii": "numbers",
              "role": "roles", "material": "numbers"}
    return Particles(**{k: np.asarray(_array(path, f"particles.{k}", t.data[k], shapes[k])) for k in inline}), None


def _role_value(path, key: str, x) -> int:
    """One inline role: a name as the file form's ``roles`` map takes (free | frozen | kinematic), or its
    :class:`~adapters.scene.Role` number."""
    if isinstance(x, str) and x in ROLE_NAMES:
        return int(ROLE_NAMES[x])
    if isinstance(x, int) and not isinstance(x, bool) and x in {int(r) for r in Role}:
        return x
    allowed = ", ".join(f'"{name}" ({int(r)})' for name, r in ROLE_NAMES.items())
    raise SceneFileError(path, key, x, f"allowed: {allowed}")


def _array(path, key: str, v, kind: str) -> list:
    """An inline particle array: ``numbers`` (a list of numbers), ``vectors`` (a list of 3-number lists) or
    ``roles`` (role names or numbers, :func:`_role_value`, returned as numbers)."""
    def number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    if not isinstance(v, list) or not v:
        raise SceneFileError(path, key, v, "must be a non-empty list")
    if kind == "roles":
        return [_role_value(path, f"{key}[{i}]", x) for i, x in enumerate(v)]
    for i, x in enumerate(v):
        ok = number(x) if kind == "numbers" else (isinstance(x, list) and len(x) == 3 and all(number(c) for c in x))
        if not ok:
            raise SceneFileError(path, f"{key}[{i}]", x, "must be a number" if kind == "numbers" else "must be 3 numbers [x, y, z]")
    return v


def _particle_path(path: Path, name: str, allow_outside: bool) -> Path:
    """The particle file ``name`` names, relative to the scene file ``path``'s directory, resolved (links
    followed); outside that directory only with ``allow_outside`` (particles.allow_outside_dir = true)."""
    base = path.parent.resolve()
    file = (path.parent / name).resolve()
    if not allow_outside and not file.is_relative_to(base):
        raise SceneFileError(path, "particles.file", name, f"resolves to {file}, outside the scene file's directory "
                             f"{base}; set particles.allow_outside_dir = true to read a file elsewhere")
    return file


def _check_density(path, table, particles, materials) -> None:
    """A data file's per-atom density must be its material's (dragbench masses come from the material)."""
    want = np.array([materials[int(m)].density if 0 <= m < len(materials) else np.nan for m in particles.material])
    bad = ~np.isclose(table.density, want, rtol=1e-9, atol=0.0)
    if bad.any():
        k = int(np.argmax(bad))
        raise SceneFileError(path, f"particles.file atom {k + 1} density", float(table.density[k]),
                             f"must equal its material's density {want[k]:g} (materials[{int(particles.material[k])}]); "
                             "map the type to the right material or set check_density = false")


def _domain(top: _Table, path: Path, box) -> Domain:
    if not top.has("domain"):
        if box is None:
            raise SceneFileError(path, "domain", "missing", "is required unless the particle file has a box "
                                 "(a LAMMPS/LIGGGHTS data file)")
        return Domain(box[0], box[1])
    d = _Table(top.get("domain", "table"), path, "domain", ("lower", "upper", "periodic"))
    lower = d.get("lower", "vector", None if box is None else box[0])
    upper = d.get("upper", "vector", None if box is None else box[1])
    if lower is None or upper is None:
        raise SceneFileError(path, "domain.lower" if lower is None else "domain.upper", "missing",
                             "is required unless the particle file has a box")
    return Domain(lower, upper, d.get("periodic", "booleans3", (False, False, False)))


def _plane(path, i: int, raw) -> Plane:
    t = _Table(raw, path, f"planes[{i}]", ("point", "normal", "material"))
    return Plane(t.get("point", "vector"), t.get("normal", "vector"), t.get("material", "integer", 0))


# ----------------------------------------------------------------------------------------------- sweep files
def setup_fields() -> dict[str, type]:
    """DragSetup field name → its type (float, int, str, or ContactModel)."""
    from validation.drag.presets import DragSetup

    return {f.name: type(f.default) for f in dataclasses.fields(DragSetup)}


def _setup_value(path, key: str, value, kinds: dict[str, type], prefix: str = ""):
    """``value`` for DragSetup field ``key`` (contact_model.<option> for contact-model options); errors name
    ``prefix + key``."""
    head, _, option = key.partition(".")
    key = prefix + key
    if head not in kinds:
        raise SceneFileError(path, key, value, f"not a DragSetup field; fields: {', '.join(kinds)}")
    kind = kinds[head]
    if kind is ContactModel:
        if not option:
            raise SceneFileError(path, key, value, f"give contact_model.<option>, one of {', '.join(CONTACT_KEYS)}")
        if option not in CONTACT_KEYS:
            raise SceneFileError(path, key, value, f"contact-model options: {', '.join(CONTACT_KEYS)}")
        return _typed(path, key, value, CONTACT_KINDS[option])
    if option:
        raise SceneFileError(path, key, value, f"{head} has no sub-fields")
    return _typed(path, key, value, {float: "number", int: "integer", str: "string", bool: "boolean"}[kind])


def apply_settings(base, settings: dict[str, Any], path: str | os.PathLike = "--set", prefix: str = ""):
    """``base`` (a DragSetup) with ``settings`` (field → value, ``contact_model.<option>`` for contact-model
    options) applied and validated; an unknown field or a bad value is a SceneFileError naming it."""
    kinds = setup_fields()
    plain, contact = {}, {}
    for key, value in settings.items():
        checked = _setup_value(path, key, value, kinds, prefix)
        if key.startswith("contact_model."):
            contact[key.split(".", 1)[1]] = checked
        else:
            plain[key] = checked
    try:
        if contact:
            plain["contact_model"] = dataclasses.replace(base.contact_model, **contact)
        return base.with_(**plain).validate()
    except SceneError as exc:
        _rethrow(path, exc)
    except ValueError as exc:
        # DragSetup.validate's one line already names the field, the value and what is allowed
        text = str(exc)
        field, _, rest = text.partition(" = ")
        value, _, allowed = rest.partition(": ")
        try:
            value = float(value)
        except ValueError:
            pass
        raise SceneFileError(path, prefix + field, value, allowed or text) from None


def parse_setting(text: str) -> tuple[str, Any]:
    """``field=value`` from ``--set``: the value is read as a TOML value (1e-5, true, "free"), or as a bare
    string when it is not one (``--set contact_model.damping_end=free``)."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise SceneFileError("command line", "--set", text,
                             "must be FIELD=VALUE, e.g. box_y=0.6 or contact_model.damping_end=free")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


GRID_KEYS = ("radii", "speeds", "froude", "friction")
SWEEP_KEYS = ("preset", "engines", "setup", "grid")


@dataclass(frozen=True)
class SweepFile:
    """A parsed sweep file: the base set-up (preset + [setup]), the grid lists (None: not given) and the
    engines (None: not given)."""
    path: Path
    base: Any
    radii: list[float] | None = None
    speeds: list[float] | None = None
    froude: list[float] | None = None
    friction: list[float] | None = None
    engines: list[str] | None = None
    preset: str | None = None


def _flatten(path, table: dict) -> dict[str, Any]:
    out = {}
    for key, value in table.items():
        if key == "contact_model":
            for option, v in _typed(path, "setup.contact_model", value, "table").items():
                out[f"contact_model.{option}"] = v
        else:
            out[key] = value
    return out


def load_sweep_file(path: str | os.PathLike, preset_override: str | None = None) -> SweepFile:
    """The sweep a TOML sweep file describes (see the module docstring); ``preset_override`` (the CLI's
    ``--preset``) replaces the file's base preset."""
    from adapters import ENGINE_NAMES
    from validation.drag.presets import PRESETS

    path = Path(path)
    top = _Table(_read_toml(path), path, "", SWEEP_KEYS)
    name = preset_override or top.get("preset", "string", "ci-tiny")
    if name not in PRESETS:
        raise SceneFileError(path, "preset", name, f"allowed: {', '.join(PRESETS)}")
    base = apply_settings(PRESETS[name], _flatten(path, top.get("setup", "table", {})), path, "setup.")
    grid = _Table(top.get("grid", "table", {}), path, "grid", GRID_KEYS)
    lists = {k: grid.get(k, "numbers", None) for k in GRID_KEYS}
    if lists["froude"] and lists["speeds"]:
        raise SceneFileError(path, "grid.froude", lists["froude"], "give grid.froude or grid.speeds, not both")
    engines = top.get("engines", "list", None)
    if engines is not None:
        for e in engines:
            if e not in ENGINE_NAMES:
                raise SceneFileError(path, "engines", e, f"allowed: {', '.join(ENGINE_NAMES)}")
        if not engines or len(set(engines)) != len(engines):
            raise SceneFileError(path, "engines", engines, "each engine at most once, at least one")
    for k, values in lists.items():
        if values and any(not math.isfinite(v) for v in values):
            raise SceneFileError(path, f"grid.{k}", values, "must be finite numbers")
    return SweepFile(path, base, engines=engines, preset=name, **lists)
