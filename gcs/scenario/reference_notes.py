"""What the reference says beyond what a read records: which model classes describe each section (their field
comments become the keys' descriptions), the types of keys the readers take as they are (`Node.raw`), limits
checked after the read, defaults taken from another section, units and the texts of the tables. Each note names
a key path or a (section family, key): `reference` refuses a read it cannot describe and the tests refuse a
note nothing reads, so these stay in step with the readers."""
from __future__ import annotations

import ast
import inspect
import io
import re
import textwrap
import tokenize
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

from gcs.control.attitude import DEFAULT_MAX_RATE_RAD_S, CommandFilterParams
from gcs.control.observer import ORDERS, ObserverGains
from gcs.control.position import ThrustLimits
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.trajectory import Circle, FigureEight, Hold, Waypoints
from gcs.control.tsmc import TsmcGains
from gcs.mavlink.signing import SigningSpec

from . import model as m
from .read_links import IMPAIRMENT_KEYS
from .impairments import Blackout, Burst, Impairment, LinksSpec
from .reference_descriptions import DESCRIPTIONS


@dataclass(frozen=True, kw_only=True)
class Family:
    """Sections read by the same code (the top-level vehicle and each agent's, every link impairment, ...)."""

    name: str
    pattern: str  # the section paths it covers (a regular expression, whole path)
    models: tuple[type, ...] = ()  # whose field comments describe its keys; the first one's docstring, the section


FAMILIES = (
    Family(name="scenario", pattern=r"", models=(m.Scenario,)),
    Family(name="vehicle", pattern=r"(agents\[\]\.)?vehicle", models=(m.VehicleSpec, QuadrotorParams, CommandFilterParams)),
    Family(name="noise", pattern=r"(agents\[\]\.)?vehicle\.noise", models=(m.NoiseSpec,)),
    Family(name="tsmc gains", pattern=r"(agents\[\]\.)?vehicle\.(attitude|hold)_gains|control\.position_gains",
           models=(TsmcGains, m.ControlSpec)),
    Family(name="leader", pattern=r"leader", models=(m.LeaderSpec,)),
    Family(name="trajectory", pattern=r"leader\.trajectory", models=(Circle, Hold, FigureEight, Waypoints)),
    Family(name="safety", pattern=r"(agents\[\]\.)?safety", models=(m.SafetyLimits,)),
    Family(name="agent", pattern=r"agents\[\]", models=(m.AgentSpec,)),
    Family(name="agent link", pattern=r"agents\[\]\.mavlink", models=(m.AgentLink,)),
    Family(name="control", pattern=r"control", models=(m.ControlSpec, ThrustLimits)),
    Family(name="observer", pattern=r"control\.observer", models=(ObserverGains, m.ControlSpec)),
    Family(name="delay compensation", pattern=r"control\.delay_compensation", models=(m.DelayCompensation,)),
    Family(name="topology", pattern=r"topology"),
    Family(name="topology change", pattern=r"topology_schedule\[\]", models=(m.ScheduledChange,)),
    Family(name="mavlink", pattern=r"mavlink", models=(m.MavlinkSpec,)),
    Family(name="signing", pattern=r"mavlink\.signing", models=(SigningSpec,)),
    Family(name="zenoh", pattern=r"zenoh", models=(m.ZenohSpec,)),
    Family(name="criteria", pattern=r"criteria", models=(m.Criteria,)),
    Family(name="home", pattern=r"home", models=(m.Home,)),
    Family(name="links", pattern=r"links", models=(LinksSpec,)),
    Family(name="link agents", pattern=r"links\.agents"),
    Family(name="link agent", pattern=r"links\.agents\.<id>"),
    Family(name="impairment", pattern=r"links(\.agents\.<id>)?\.(mavlink(\.(up|down))?|zenoh)|links\.edges\[\]",
           models=(Impairment,)),
    Family(name="burst", pattern=r"links\..*\.burst", models=(Burst,)),
    Family(name="blackout", pattern=r"links\..*\.blackouts\[\]", models=(Blackout,)),
    Family(name="sim", pattern=r"sim", models=(m.SimSpec,)),
    Family(name="preflight", pattern=r"preflight", models=(m.PreflightSpec,)),
    Family(name="start", pattern=r"start", models=(m.StartSpec,)),
    Family(name="supervision", pattern=r"supervision", models=(m.SupervisionSpec,)),
)


def family_of(section: str) -> Family:
    for family in FAMILIES:
        if re.fullmatch(family.pattern, section):
            return family
    raise LookupError(f"section {section or '<top level>'}: no family in reference_notes.FAMILIES describes it")


@dataclass(frozen=True, kw_only=True)
class RawType:
    """A key the readers take as it is and check by hand: its type in words and as JSON Schema."""

    text: str
    schema: dict
    default_text: str = ""  # where the reader's default depends on the file
    choices: tuple[Any, ...] | None = None


_AGENT_ID = {"type": "integer", "minimum": 1}
RAW_TYPES: dict[str, RawType] = {
    "agents[].mavlink.connection": RawType(text="pymavlink connection string", schema={"type": "string"}),
    "control.observer.order": RawType(text="integer", schema={"enum": list(ORDERS)}, choices=ORDERS),
    "control.delay_compensation": RawType(text="or true / false (on / off with the defaults)",
                                          schema={"type": "boolean"}),
    "topology.edges": RawType(text="list of [receiver, sender] or [receiver, sender, weight > 0]",
                              schema={"type": "array", "items": {"type": "array", "minItems": 2, "maxItems": 3,
                                                                  "items": {"type": "number"}}}),
    "topology.pins": RawType(text="list of agent ids", schema={"type": "array", "minItems": 1, "items": _AGENT_ID},
                             default_text="the first agent"),
    "topology_schedule[].force": RawType(text="boolean", schema={"type": "boolean"}),
    "mavlink.signing.key_file": RawType(text="file path", schema={"type": "string", "minLength": 1}),
    "links.edges[].receiver": RawType(text="agent id", schema=_AGENT_ID),
    "links.edges[].sender": RawType(text="agent id or leader", schema={"anyOf": [_AGENT_ID, {"const": "leader"}]}),
    "sim.vehicles_per_process": RawType(text="auto or integer",
                                        schema={"anyOf": [{"const": "auto"}, {"type": "integer", "minimum": 1}]}),
    "sim.agents_per_process": RawType(text="auto or integer",
                                      schema={"anyOf": [{"const": "auto"}, {"type": "integer", "minimum": 1}]}),
}
# the edits a topology_schedule entry makes: read by topology.apply_edit (not a Node), one per topology.EDIT_KEYS
_MATRIX = {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}
_PAIRS = {"type": "array", "items": {"type": "array", "minItems": 2, "maxItems": 3, "items": {"type": "number"}}}
EDIT_TYPES: dict[str, RawType] = {
    "W": RawType(text="matrix (agents x agents)", schema=_MATRIX),
    "B": RawType(text="list (one per agent)", schema={"type": "array", "items": {"type": "number"}}),
    "observer_gains": RawType(text="mapping of agent id -> {k1, k2, k3}", schema={"type": "object"}),
    "leader": RawType(text="agent id or list of agent ids", schema={"anyOf": [_AGENT_ID, {"type": "array",
                                                                                         "items": _AGENT_ID}]}),
    "cut": RawType(text="list of [receiver, sender]", schema=_PAIRS),
    "link": RawType(text="list of [receiver, sender] or [receiver, sender, weight]", schema=_PAIRS),
}


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Limits a section checks after the read (or its model does), and a word on any it cannot say as a bound."""

    minimum: float | None = None
    exclusive_minimum: bool | None = None
    maximum: float | None = None
    exclusive_maximum: bool = False
    items_minimum: float | None = None  # each number of a vector
    items_exclusive_minimum: bool = False
    min_items: int | None = None
    pattern: str | None = None
    text: str = ""

    def bounds(self) -> dict[str, Any]:
        """The bounds that replace the read's own (only those given)."""
        out: dict[str, Any] = {}
        if self.minimum is not None:
            out["minimum"] = self.minimum
        if self.exclusive_minimum is not None:
            out["exclusive_minimum"] = self.exclusive_minimum
        if self.maximum is not None:
            out.update(maximum=self.maximum, exclusive_maximum=self.exclusive_maximum)
        return out


_PROBABILITY = Limits(maximum=1.0)
LIMITS: dict[tuple[str, str], Limits] = {
    ("scenario", "agents"): Limits(min_items=1, text="ids unique"),
    ("scenario", "swarm_id"): Limits(pattern=r"^[^/*?#$ ]+$", text="no / * ? # $ or spaces"),
    ("vehicle", "hover_thrust"): Limits(maximum=1.0, exclusive_maximum=True),
    ("vehicle", "drag_ns_per_m"): Limits(items_minimum=0.0),
    ("vehicle", "inertia_kgm2"): Limits(items_minimum=0.0, items_exclusive_minimum=True),
    ("vehicle", "max_torque_nm"): Limits(items_minimum=0.0, items_exclusive_minimum=True),
    ("vehicle", "attitude_hz"): Limits(text="at most physics_hz"),
    ("vehicle", "command_filter_rad_s"): Limits(minimum=0.0, exclusive_minimum=True),
    ("vehicle", "command_filter_max_rate_rad_s"): Limits(items_minimum=0.0, items_exclusive_minimum=True),
    ("vehicle", "command_filter_max_accel_rad_s2"): Limits(items_minimum=0.0, items_exclusive_minimum=True),
    ("tsmc gains", "alpha"): Limits(minimum=0.0, exclusive_minimum=True),
    ("tsmc gains", "beta"): Limits(minimum=0.0, exclusive_minimum=True, maximum=1.0, exclusive_maximum=True),
    ("tsmc gains", "k1"): Limits(minimum=0.0, exclusive_minimum=True),
    ("tsmc gains", "k2"): Limits(minimum=0.0),
    ("tsmc gains", "eps"): Limits(minimum=0.0, exclusive_minimum=True),
    ("trajectory", "points_m"): Limits(min_items=1),
    ("safety", "geofence_min_m"): Limits(text="below geofence_max_m on every axis"),
    ("control", "max_tilt_deg"): Limits(minimum=0.0, exclusive_minimum=True, maximum=90.0, exclusive_maximum=True),
    ("control", "max_thrust_fraction"): Limits(minimum=ThrustLimits().min_thrust_fraction, exclusive_minimum=True,
                                               maximum=1.0),
    ("control", "yaw_deg"): Limits(minimum=-m.MAX_YAW_DEG, maximum=m.MAX_YAW_DEG),
    ("delay compensation", "gain_floor"): Limits(maximum=1.0),
    ("topology change", "at_s"): Limits(text="in time order"),
    ("zenoh", "connect"): Limits(text="client mode: the routers (here or in each agent's zenoh_connect)"),
    ("zenoh", "tls_cert"): Limits(text="with tls_key and tls_root_ca"),
    ("zenoh", "tls_key"): Limits(text="with tls_cert"),
    ("impairment", "loss"): _PROBABILITY,
    ("impairment", "duplicate"): _PROBABILITY,
    ("impairment", "reorder"): _PROBABILITY,
    ("burst", "p_enter"): _PROBABILITY,
    ("burst", "p_leave"): Limits(minimum=0.0, exclusive_minimum=True, maximum=1.0),
    ("burst", "loss_in_burst"): _PROBABILITY,
    ("preflight", "min_battery"): Limits(maximum=1.0),
}

# sections whose keys default to the same key of another section (re.sub of the section path), and which keys
INHERITED: tuple[tuple[str, str, tuple[str, ...] | None], ...] = (
    (r"agents\[\]\.(vehicle|safety)(.*)", r"\1\2", None),
    (r"links\.mavlink\.(up|down)", "links.mavlink", None),
    (r"links\.agents\.<id>\.mavlink", "links.mavlink.up / links.mavlink.down (each direction)", None),
    (r"links\.agents\.<id>\.mavlink\.(up|down)", "links.agents.<id>.mavlink", None),
    (r"links\.agents\.<id>\.zenoh", "links.zenoh", None),
    (r"links\.edges\[\]", "links.agents.<receiver>.zenoh, else links.zenoh", IMPAIRMENT_KEYS),
)
_RATES = ", ".join(f"{r:.4g}" for r in DEFAULT_MAX_RATE_RAD_S)
DEFAULT_TEXTS: dict[str, str] = {  # defaults that depend on the file, or that the reader does not read
    "swarm_id": "the name",
    "agents[].spawn_m": "offset_m + the leader's position at t = 0, on the ground (z = 0)",
    "vehicle.command_filter_max_rate_rad_s": f"{_RATES} (PX4's 220, 220, 200 deg/s)",
    "vehicle.command_filter_max_accel_rad_s2": "half the torque authority, max_torque_nm / inertia_kgm2",
}


def inherited_default(section: str, key: str, kind: str) -> str:
    """`as vehicle.mass_kg` where the key defaults to another section's (a section's keys say it for it)."""
    for pattern, source, keys in INHERITED:
        if re.fullmatch(pattern, section) and kind != "mapping" and (keys is None or key in keys):
            base = re.sub(pattern, source, section)
            return f"as {base}.{key}" if " " not in base else f"as {key} of {base}"
    return ""


UNITS = (("_ns_per_m", "N s/m"), ("_rad_s2", "rad/s^2"), ("_rad_s", "rad/s"), ("_kgm2", "kg m^2"),
         ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_deg", "deg"), ("_rad", "rad"), ("_kg", "kg"), ("_nm", "N m"),
         ("_hz", "Hz"), ("_ms", "ms"), ("_s", "s"), ("_m", "m"), ("_n", "N"))


def unit_of(path: str) -> str:
    """The unit a key's name ends in (a list's items: the list's)."""
    name = path.removesuffix("[]").rsplit(".", 1)[-1]
    return next((unit for suffix, unit in UNITS if name.endswith(suffix)), "")


@lru_cache(maxsize=None)
def field_comments(cls: type) -> dict[str, str]:
    """The end-of-line comment of each field of a dataclass, read from its source."""
    source = textwrap.dedent(inspect.getsource(cls))
    comments = {t.start[0]: t.string.lstrip("#").strip()
                for t in tokenize.generate_tokens(io.StringIO(source).readline) if t.type == tokenize.COMMENT}
    body = ast.parse(source).body[0].body  # type: ignore[attr-defined]
    return {node.target.id: re.sub(r"^\w+(\.\w+)+: ", "", comments[node.lineno]) for node in body
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.lineno in comments}


@lru_cache(maxsize=None)
def class_summary(cls: type) -> str:
    """The first sentence of a class's own docstring (not the one dataclass makes up)."""
    doc = ast.get_docstring(ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0]) or ""  # type: ignore[arg-type]
    return " ".join(doc.split("\n\n")[0].split())


FIELD_NAMES = {"instance": "swarm_instance", "command_filter_rad_s": "natural_freq_rad_s",
               "command_filter_max_rate_rad_s": "max_rate_rad_s", "command_filter_max_accel_rad_s2": "max_accel_rad_s2",
               "order": "observer_order"}


def description(family: Family, key: str, kind: str, path: str) -> str:
    """DESCRIPTIONS first, then the model field's comment, then (a section) its model's docstring."""
    if (family.name, key) in DESCRIPTIONS:
        return DESCRIPTIONS[(family.name, key)]
    names = (key, FIELD_NAMES.get(key, key), re.sub(r"_deg$", "_rad", key))
    for cls in family.models:
        comments = field_comments(cls)
        for name in names:
            if name in comments:
                return comments[name]
    if kind == "mapping":
        try:
            child = family_of(path)
        except LookupError:
            return ""
        return class_summary(child.models[0]) if child.models else ""
    return ""


def shown(value: Any) -> str:
    """A default as the table shows it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(shown(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{}" if not value else str(value)
    return str(value)


_TYPE_TEXTS = {"number": "number", "integer": "integer", "string": "string", "boolean": "boolean", "path": "file path",
               "endpoints": "list of Zenoh endpoints", "mapping": "mapping"}


def type_text(kind: str, size: int | None, item_kind: str, item_size: int | None, raw: RawType | None,
              keyed_by_id: bool) -> str:
    if kind == "raw" and raw is not None:
        return raw.text
    if kind == "vector":
        text = f"list of {size} numbers"
    elif kind == "matrix":
        text = "matrix (agents x agents)" if size == 2 else "list (one number per agent)"
    elif kind == "list":
        text = "list of " + ("mappings" if item_kind == "mapping" else
                             f"[{', '.join(['x', 'y', 'z'][:item_size or 3])}]" if item_kind == "vector" else "values")
    elif kind == "mapping" and keyed_by_id:
        text = "mapping of agent id -> mapping"
    else:
        text = _TYPE_TEXTS[kind]
    return f"{text}, {raw.text}" if raw is not None else text


def _bound(value: float) -> str:
    return f"{value:g}"


def range_text(kind: str, minimum: float | None, exclusive_minimum: bool, maximum: float | None,
               exclusive_maximum: bool, choices: tuple | None, limits: Limits) -> str:
    parts = []
    if choices:
        parts.append(", ".join(str(c) for c in choices))
    elif minimum is not None and maximum is not None:
        parts.append(f"{'(' if exclusive_minimum else '['}{_bound(minimum)}, {_bound(maximum)}"
                     f"{')' if exclusive_maximum else ']'}")
    elif minimum is not None:
        parts.append(f"{'>' if exclusive_minimum else '>='} {_bound(minimum)}")
    elif maximum is not None:
        parts.append(f"{'<' if exclusive_maximum else '<='} {_bound(maximum)}")
    if limits.items_minimum is not None:
        parts.append(f"each {'>' if limits.items_exclusive_minimum else '>='} {_bound(limits.items_minimum)}")
    if limits.min_items:
        parts.append("non-empty")
    if kind == "string" and not choices:
        parts.append("non-empty")
    if limits.text:
        parts.append(limits.text)
    return "; ".join(parts)


@dataclass(frozen=True, kw_only=True)
class ExtraKeys:
    """Keys of a section read by something other than a Node."""

    section: str
    types: dict[str, RawType] = field(default_factory=dict)
    reader: str = ""  # what reads them


EXTRA_KEYS = (ExtraKeys(section="topology_schedule[]", types=EDIT_TYPES, reader="gcs.scenario.topology.apply_edit"),)
