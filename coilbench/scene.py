"""Scenes: a preset name or a TOML file, plus ``--set`` overrides, validated up front.

A scene file has a ``[scene]`` table (``name``, ``kind``, ``description`` and the
default ``backend``) and one table per parameter section (``[rod]``, ``[deploy]``,
...). Every parameter is in SI units; see :mod:`coilbench.schema` for the keys.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from solvers import scales

from .schema import KIND_SECTIONS, ConfigError, keys_for_kind, unknown_key_error
from .schema.base import check_table

SCENE_META_KEYS = ("name", "kind", "description", "backend")


@dataclass(frozen=True)
class Scene:
    """A validated scene.

    name: preset name or file stem; kind: 'cantilever' | 'belt' | 'whip' | 'perversion';
    params: every parameter of that kind, dotted key -> value in SI units.
    """
    name: str
    kind: str
    description: str
    backend: str
    params: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def __getitem__(self, key: str) -> Any:
        return self.params[key]

    def section(self, name: str) -> dict[str, Any]:
        """The parameters of one section, with the section prefix removed."""
        pre = name + "."
        return {k[len(pre):]: v for k, v in self.params.items() if k.startswith(pre)}

    def derived(self) -> dict:
        """The dimensionless groups (solvers.scales is the one place they are computed)."""
        p = self.params
        if "rod.radius" not in p:
            return {"Lgb_m": None, "H_bar": None, "epsilon": None, "kappa_n_bar": None, "self_weight_strain": None}
        return scales.derived_groups(
            radius=p["rod.radius"], young=p["rod.young"], density=p["rod.density"],
            height=p.get("deploy.height"), speed=p.get("deploy.speed"), belt_speed=p.get("belt.speed"),
            kappa_n=p.get("rod.kappa_n", 0.0), g=p["run.gravity"] or scales.G_STANDARD)

    def with_overrides(self, overrides: dict[str, Any]) -> "Scene":
        return build_scene(self._raw_tables(), overrides, source=self.source, name=self.name)

    def for_mujoco(self) -> "Scene":
        """This scene as the MuJoCo backends run it: numerics.dl replaced by ``mujoco.dl`` when that is set
        (the belt presets give MuJoCo a finer edge than the DER; see the key's doc). Every MuJoCo module reads
        numerics.dl, so this is the one place the two resolutions part."""
        dl = self.params.get("mujoco.dl") or 0.0
        if dl <= 0.0 or dl == self.params["numerics.dl"]:
            return self
        return self.with_overrides({"numerics.dl": dl, "mujoco.dl": dl})

    def _raw_tables(self) -> dict:
        tables: dict = {"scene": {"name": self.name, "kind": self.kind, "description": self.description,
                                  "backend": self.backend}}
        for k, v in self.params.items():
            sec, key = k.split(".", 1)
            tables.setdefault(sec, {})[key] = v
        return tables

    def to_toml(self) -> str:
        return dump_toml(self._raw_tables())

    def to_annotated_toml(self) -> str:
        """Every parameter of the scene's kind with its value (defaults included), each with its unit and, where
        the value is not the default, the default; unset keys as comments. Loads back as the same scene."""
        from .schema import keys_for_kind, value_text
        schema = keys_for_kind(self.kind)
        lines = ["[scene]"] + [f"{k} = {toml_value(v)}" for k, v in self._raw_tables()["scene"].items()]
        section = None
        for key, v in self.params.items():
            sec, name = key.split(".", 1)
            if sec != section:
                lines += ["", f"[{sec}]"]
                section = sec
            p = schema[key]
            note = f"[{p.unit}]" + ("" if v == p.default else f", default {value_text(p.default)}")
            lines.append(f"# {name} = (unset)  {note}" if v is None else f"{name} = {toml_value(v)}  # {note}")
        return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- presets

def preset_names() -> list[str]:
    root = resources.files("coilbench") / "scenes"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def preset_text(name: str) -> str:
    root = resources.files("coilbench") / "scenes"
    f = root / f"{name}.toml"
    if not f.is_file():
        import difflib
        near = difflib.get_close_matches(name, preset_names(), n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ConfigError(f"unknown scene '{name}'{hint} (presets: {', '.join(preset_names())}; "
                          "or give a path to a .toml file)")
    return f.read_text()


def read_toml_text(path: Path, what: str) -> str:
    """The UTF-8 text of a TOML file (TOML is UTF-8 by definition), or ConfigError naming the file."""
    if path.is_dir():
        raise ConfigError(f"{what} '{path}' is a folder, not a .toml file")
    if not path.is_file():
        raise ConfigError(f"{what} '{path}' does not exist")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
                          f"{exc.start}); TOML files must be UTF-8") from None
    except OSError as exc:
        raise ConfigError(f"{what} '{path}' cannot be read ({exc.strerror})") from None


def preset_header(name: str) -> dict:
    """The ``[scene]`` table of a preset (name, kind, description, backend), read without building the scene."""
    meta = _parse(preset_text(name), f"preset '{name}'").get("scene", {})
    return {"name": meta.get("name", name), "kind": meta.get("kind", ""), "description": meta.get("description", ""),
            "backend": meta.get("backend", "der")}


def _parse(text: str, origin: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: malformed TOML: {exc}") from None


def load_scene(spec: str, overrides: dict[str, Any] | None = None) -> Scene:
    """Load a preset by name, or a TOML file by path, and apply dotted-key overrides."""
    path = Path(spec)
    if spec.endswith(".toml") or path.is_file():
        tables = _parse(read_toml_text(path, "scene file"), str(path))
        source, default_name = str(path), path.stem
    else:
        tables = _parse(preset_text(spec), f"preset '{spec}'")
        source, default_name = f"preset:{spec}", spec
    return build_scene(tables, overrides or {}, source=source, name=default_name)


def build_scene(tables: dict, overrides: dict[str, Any], *, source: str, name: str) -> Scene:
    meta = check_table(tables.get("scene", {}), SCENE_META_KEYS, table_name="scene", source=source)
    kind = meta.get("kind")
    if kind not in KIND_SECTIONS:
        raise ConfigError(f"{source}: scene.kind must be one of {', '.join(KIND_SECTIONS)}, got {kind!r}")
    schema = keys_for_kind(kind)
    raw: dict[str, Any] = {}
    for sec, table in tables.items():
        if sec == "scene":
            continue
        if not isinstance(table, dict):
            raise unknown_key_error(sec, kind)
        for k, v in table.items():
            key = f"{sec}.{k}"
            if key not in schema:
                raise unknown_key_error(key, kind)
            raw[key] = v
    for key, v in overrides.items():
        if key.startswith("scene."):
            raise ConfigError(f"--set {key}: the [scene] table cannot be overridden")
        if key not in schema:
            raise unknown_key_error(key, kind)
        raw[key] = v
    # A preset's [mujoco] dl is MuJoCo's default resolution beside the DER's numerics.dl; a resolution the
    # caller asks for explicitly applies to every backend (coilbench.schema.mujoco, 'mujoco.dl').
    if "numerics.dl" in overrides and "mujoco.dl" in schema and "mujoco.dl" not in overrides:
        raw.pop("mujoco.dl", None)
    params = {}
    for key, p in schema.items():
        params[key] = p.coerce(raw[key]) if key in raw else p.default
    scene = Scene(name=meta.get("name", name), kind=kind, description=meta.get("description", ""),
                  backend=meta.get("backend", "der"), params=params, source=source)
    _cross_checks(scene)
    return scene


def _cross_checks(scene: Scene) -> None:
    """Checks that involve several keys, with the same message shape as single-key checks."""
    p = scene.params
    if scene.kind == "belt":
        v, vb = p["deploy.speed"], p["belt.speed"]
        if vb > v and p["belt.friction"] == "none":
            raise ConfigError(
                f"belt.speed: must be <= deploy.speed = {v:g} [m/s] with belt.friction = 'none' (the paper's "
                f"stick model needs vb <= v; epsilon = (v - vb)/v must be in [0, 1]), got {vb!r}; "
                "set belt.friction = 'coulomb' for a sliding model")
        d = scene.derived()
        lgb = d["Lgb_m"]
        sws, smax = d["self_weight_strain"], p["run.max_self_weight_strain"]
        if sws > smax:
            raise ConfigError(
                f"run.max_self_weight_strain: the rod would stretch rho g H / E = {100 * sws:.3g} % under its own "
                f"weight (rho = {p['rod.density']:g} kg/m^3, H = {p['deploy.height']:g} m, E = {p['rod.young']:g} Pa), "
                f"above the allowed {100 * smax:.3g} % [-]: outside the small-strain regime of the rods' "
                f"elastic model (linear stretching law); raise rod.young, lower rod.density or deploy.height, or set "
                f"run.max_self_weight_strain >= {sws:.3g} to accept it")
        if p["numerics.dl"] > 0.5 * lgb:
            raise ConfigError(f"numerics.dl: must be <= L_gb/2 = {0.5 * lgb:.4g} [m] to resolve the heel, "
                              f"got {p['numerics.dl']!r}")
        if p["numerics.dl"] > 0.5 * p["deploy.height"]:
            raise ConfigError(f"numerics.dl: must be <= deploy.height/2 = {0.5 * p['deploy.height']:.4g} [m], "
                              f"got {p['numerics.dl']!r}")
    if scene.kind == "cantilever":
        if p["numerics.dl"] > 0.5 * p["rod.length"]:
            raise ConfigError(f"numerics.dl: must be <= rod.length/2 = {0.5 * p['rod.length']:.4g} [m] "
                              f"(at least 2 segments), got {p['numerics.dl']!r}")
    # Per-kind checks contributed by schema extension modules.
    from . import schema as _schema
    for mod in ("core", "whip", "perversion", "mujoco", "helix"):
        m = getattr(_schema, mod, None)
        check = getattr(m, "cross_check", None) if m is not None else None
        if check is not None:
            check(scene)


def parse_set(items: list[str]) -> dict[str, Any]:
    """Parse ``--set KEY=VALUE`` items. Values are parsed as TOML scalars when possible."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        k, v = k.strip(), v.strip()
        try:
            out[k] = tomllib.loads(f"x = {v}")["x"]
        except tomllib.TOMLDecodeError:
            out[k] = v
    return out


def toml_value(v) -> str:
    """One scalar (str, bool, int, float) or list as TOML text, e.g. for ``--set KEY=VALUE``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        if math.isinf(v) or math.isnan(v):
            raise ValueError("non-finite value in scene")
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


def dump_toml(tables: dict) -> str:
    """A minimal TOML writer for flat scene tables (str, bool, int, float)."""
    lines = []
    for sec, table in tables.items():
        lines.append(f"[{sec}]")
        for k, v in table.items():
            if v is None:
                continue
            lines.append(f"{k} = {toml_value(v)}")
        lines.append("")
    return "\n".join(lines)
