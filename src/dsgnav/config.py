"""The one typed config system: dataclasses, loadable from YAML, mapped to ROS parameters.

Every configurable thing in dsgnav (the observation, the simulator, PPO, a node) is a
dataclass whose fields carry their defaults and, via `field(metadata={"help": ...})` or
a docstring comment, their meaning. This module turns such a dataclass into and out of:

- plain dicts and YAML files (`from_dict`, `load_yaml`, `to_dict`, `save_yaml`), with
  strict checking: an unknown key, a value of the wrong type or out of its field's range
  (`ranged`: `learning_rate: float = ranged(5e-4, gt=0)`) is a `ConfigError` naming the
  dotted key (`ppo.learning_rate: must be > 0, got -0.001`), never a silent default or a
  traceback deep in the code that uses it; an empty file is refused;
- ROS 2 parameters (`ros_parameters`, `declare_ros_parameters`): nested fields become
  dotted parameter names (`observation.reveal_fov_deg`), declared with their defaults and
  read back into a new instance.

It imports neither rclpy nor any node package, so the cores can use it freely.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")

MAX_SEED = 2**32 - 1
"""Largest seed anywhere (numpy's legacy seed range): an evaluation's episode seeds
(seed * 10^5 + i) and a training's update seeds stay within the int64 of the messages."""
MAX_STEPS = 10**10
"""Largest step count (a training's total_steps): 10^4 times the paper's 10^6."""
MAX_ENVS = 1024
"""Largest number of environments stepped together (each holds a simulator)."""
MAX_COUNT = 10**7
"""Largest other count (episodes, epochs, batch sizes, repeats, cells)."""


class ConfigError(ValueError):
    """A config file or value that does not fit its dataclass (the message names the key)."""


@dataclass(frozen=True)
class Range:
    """The numbers a field (or a command-line flag) may take: at least `ge` or above `gt`,
    at most `le` or below `lt` (None: unbounded on that side); `note` says why."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    note: str = ""

    def contains(self, value: float) -> bool:
        """Whether `value` is in the range (NaN is in no bounded range)."""
        return (
            (self.ge is None or value >= self.ge)
            and (self.gt is None or value > self.gt)
            and (self.le is None or value <= self.le)
            and (self.lt is None or value < self.lt)
        )

    def describe(self) -> str:
        """`in [0, 1]`, `>= 1`, `> 0`, `<= 0`: the range in words."""
        lo = ("[", ">=", self.ge) if self.ge is not None else ("(", ">", self.gt)
        hi = ("]", "<=", self.le) if self.le is not None else (")", "<", self.lt)
        if lo[2] is not None and hi[2] is not None:
            return f"in {lo[0]}{number(lo[2])}, {number(hi[2])}{hi[0]}"
        if lo[2] is not None:
            return f"{lo[1]} {number(lo[2])}"
        return f"{hi[1]} {number(hi[2])}" if hi[2] is not None else "any number"

    def problem(self, value: float) -> str | None:
        """Why `value` is out of range (`must be in [0, 1], got 2`), None when it is in."""
        if self.contains(value):
            return None
        note = f" ({self.note})" if self.note else ""
        return f"must be {self.describe()}{note}, got {number(value)}"


def number(x: float) -> str:
    """A number as a message shows it: 10^10 for a large power of ten, floats by %g."""
    if isinstance(x, int) and not isinstance(x, bool):
        if x >= 10**6 and str(x).rstrip("0") == "1":
            return f"10^{len(str(x)) - 1}"
        return str(x)
    return f"{x:g}" if isinstance(x, float) else repr(x)


def ranged(
    default: Any = dataclasses.MISSING,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    note: str = "",
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field whose number (or every number of its list) must lie in a range:
    the one place a field's range is declared. `from_dict` checks it where a value is
    parsed (naming the dotted key), `check_ranges` in `__post_init__` where a config is
    built in code; None (an optional field's "off") is always allowed."""
    meta = {"range": Range(ge=ge, gt=gt, le=le, lt=lt, note=note)}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_range(cls: Any, name: str) -> Range | None:
    """The range declared for field `name` of dataclass `cls` (None if it has none)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get("range")
    return None


def _check_range(value: Any, rng: Range, key: str) -> None:
    """ConfigError naming `key` when `value` (or an element of it) is out of `rng`."""
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_range(v, rng, f"{key}[{i}]")
        return
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return
    problem = rng.problem(value)
    if problem:
        raise ConfigError(f"{key}: {problem}")


def check_ranges(obj: Any) -> None:
    """Every ranged field of dataclass instance `obj` in its range (ConfigError naming the
    field): for `__post_init__`, so a config built in code is checked as a parsed one."""
    for f in dataclasses.fields(obj):
        rng = f.metadata.get("range")
        if rng is not None:
            _check_range(getattr(obj, f.name), rng, f.name)


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Check (and minimally convert) `value` to type `tp`; raise ConfigError naming `key`."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, key)
            except ConfigError as e:  # try the next member of the union
                errors.append(str(e))
        raise ConfigError(errors[0] if errors else f"{key}: invalid value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{key}: {value!r} is not one of {list(args)}")
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping for {tp.__name__}, got {value!r}")
        return from_dict(tp, value, prefix=f"{key}.")
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
            pairs = enumerate(zip(args, value, strict=True))
            return tuple(_coerce(v, a, f"{key}[{i}]") for i, (a, v) in pairs)
        inner = args[0] if args else Any
        out = [_coerce(v, inner, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping, got {value!r}")
        if len(args) == 2 and args[1] is not Any:  # dict[str, X]: every value checked as X
            return {k: _coerce(v, args[1], f"{key}.{k}") for k, v in value.items()}
        return dict(value)
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected true/false, got {value!r}")
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{key}: expected {tp.__name__}, got {value!r}")
    return value


def from_dict(cls: type[T], data: dict[str, Any] | None, prefix: str = "") -> T:
    """Build dataclass `cls` from a (possibly partial) dict; missing keys keep defaults."""
    data = dict(data or {})
    hints = _field_types(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        known = ", ".join(sorted(names))
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key for {cls.__name__} (known: {known})")
    kwargs = {k: _coerce(v, hints[k], prefix + k) for k, v in data.items()}
    ranges = {f.name: f.metadata["range"] for f in dataclasses.fields(cls) if "range" in f.metadata}
    for k, v in kwargs.items():
        if k in ranges:
            _check_range(v, ranges[k], prefix + k)
    try:
        obj = cls(**kwargs)
    except (TypeError, ValueError, ArithmeticError) as e:  # e.g. `x % 0` in a __post_init__
        raise ConfigError(f"{prefix.rstrip('.') or cls.__name__}: {e}") from e
    return obj


def to_dict(obj: Any) -> dict[str, Any]:
    """A plain, YAML-safe dict of a dataclass instance (tuples become lists)."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, list | tuple):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return plain(obj)


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Load dataclass `cls` from a YAML file; errors name the file and the key.

    An empty file (nothing, or only comments) is refused: it would silently be every
    default, e.g. a training of the default 10^6 steps where a config was meant."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except FileNotFoundError as e:
        raise ConfigError(f"{p}: no such config file") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p}: not a text file (not UTF-8)") from e
    except OSError as e:
        raise ConfigError(f"{p}: cannot read the config ({e.strerror})") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: not valid YAML ({e.__class__.__name__})") from e
    if data is None or data == {}:
        raise ConfigError(
            f"{p}: empty config (no keys, only comments or nothing); write the fields it sets"
        )
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping at the top level")
    try:
        return from_dict(cls, data)
    except ConfigError as e:
        raise ConfigError(f"{p}: {e}") from e


def save_yaml(obj: Any, path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(to_dict(obj), sort_keys=False))


def replace(obj: T, **changes: Any) -> T:
    """`dataclasses.replace` with the same type checking as `from_dict`."""
    d = to_dict(obj)
    d.update(changes)
    return from_dict(type(obj), d)


# ---- ROS parameters ---------------------------------------------------------------------


def ros_parameters(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a dataclass into dotted ROS parameter names -> values.

    ROS parameters cannot be None or nested; None is mapped to "" (strings) / NaN
    (floats) and restored by `from_ros_parameters`.
    """
    out: dict[str, Any] = {}
    hints = _field_types(type(obj))
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        name = prefix + f.name
        if dataclasses.is_dataclass(v):
            out.update(ros_parameters(v, name + "."))
        elif isinstance(v, tuple | list):
            out[name] = list(v)
        elif v is None:
            args = typing.get_args(hints[f.name])
            out[name] = float("nan") if float in args or int in args else ""
        else:
            out[name] = v
    return out


def from_ros_parameters(cls: type[T], params: dict[str, Any], prefix: str = "") -> T:
    """Inverse of `ros_parameters` for a flat dict of dotted names."""
    hints = _field_types(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            kwargs[f.name] = from_ros_parameters(tp, params, name + ".")
        elif name in params:
            v = params[name]
            args = typing.get_args(tp)
            if type(None) in args and (v == "" or (isinstance(v, float) and v != v)):
                v = None
            kwargs[f.name] = v
    return from_dict(
        cls,
        {k: (to_dict(v) if dataclasses.is_dataclass(v) else v) for k, v in kwargs.items()},
        prefix=prefix,
    )


def declare_ros_parameters(node: Any, obj: T, prefix: str = "") -> T:
    """Declare every field of `obj` as a ROS parameter of `node`; return the values set.

    Parameters given on the command line (`--ros-args -p observation.no_memory:=true`)
    or in a parameter file override the dataclass defaults; the result is type-checked.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    params = ros_parameters(obj, prefix)
    values: dict[str, Any] = {}
    for name, default in params.items():
        desc = ParameterDescriptor(description=name, dynamic_typing=isinstance(default, list))
        if isinstance(default, list) and not default:
            default = []  # rclpy cannot infer the type of an empty list
        value = node.declare_parameter(name, default, desc).value
        # `-p name:=[]` arrives untyped (None): for a list field it means the empty list
        values[name] = [] if value is None and isinstance(default, list) else value
    return from_ros_parameters(type(obj), values, prefix)
