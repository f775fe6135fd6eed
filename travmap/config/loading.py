"""Reading, validating and writing configs; error messages name the file and the dotted key path."""

from __future__ import annotations

import difflib
import typing
import warnings
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from travmap.config.composed import Config
from travmap.errors import ConfigError


def _section_at(loc: tuple) -> type[BaseModel] | None:
    """The config model that holds the key at ``loc[-1]`` (None when ``loc`` leaves the models)."""
    model: type[BaseModel] = Config
    for part in loc[:-1]:
        if isinstance(part, int):  # an item of a list of sections (cameras.0.KEY)
            continue
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        inner = [
            t
            for t in (field.annotation, *typing.get_args(field.annotation))
            if isinstance(t, type) and issubclass(t, BaseModel)
        ]
        if not inner:
            return None
        model = inner[0]
    return model


def _did_you_mean(loc: tuple) -> str:
    model = _section_at(loc)
    if model is None or not loc:
        return ""
    close = difflib.get_close_matches(str(loc[-1]), list(model.model_fields), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _user_path(loc: tuple, camera_keys: set[str]) -> str:
    """The dotted path of an error as the user wrote it: a key given under ``camera:`` (the
    first camera's keys, ``camera_keys``) is camera.KEY, not cameras.0.KEY."""
    if len(loc) >= 3 and loc[:2] == ("cameras", 0) and str(loc[2]) in camera_keys:
        loc = ("camera", *loc[2:])
    return ".".join(str(p) for p in loc)


def _format_errors(source: str, exc: ValidationError, camera_keys: set[str] = frozenset()) -> str:
    lines = []
    for err in exc.errors(include_url=False):
        path = _user_path(err["loc"], camera_keys) or "(top level)"
        msg = err["msg"]
        if err["type"] == "value_error" and not err["loc"]:  # a whole-config rule: its own text
            lines.append(f"{source}: {err.get('ctx', {}).get('error', msg)}")
            continue
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not in the schema; see `travmap config schema`)" + _did_you_mean(
                err["loc"]
            )
        elif "input" in err and err["type"] not in ("missing",):
            shown = repr(err["input"])
            if len(shown) > 60:
                shown = shown[:57] + "..."
            msg = f"{msg} (got {shown})"
        lines.append(f"{source}: {path}: {msg}")
    return "\n".join(lines)


def config_from_dict(
    data: dict[str, Any], source: str = "<config>", recorded: bool = False
) -> Config:
    """Validate a plain mapping into a :class:`Config`; errors name ``source`` and the key path.

    ``recorded``: the config of a log or dataset (nobody edits it), so a removed key at its one
    harmless value is dropped without the "delete it" warning.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: the top level must be a mapping of sections, got {type(data).__name__}"
        )
    try:
        with warnings.catch_warnings(record=True) as notices:
            warnings.simplefilter("always", FutureWarning)
            config = Config.model_validate(data)
    except ValidationError as exc:
        first = data.get("camera")
        camera_keys = set(map(str, first)) if isinstance(first, dict) else set()
        raise ConfigError(_format_errors(source, exc, camera_keys)) from None
    for notice in notices:  # a moved key: say so with the file's name, from the caller's line
        if recorded and "was removed (it did nothing)" in str(notice.message):
            continue
        warnings.warn(f"{source}: {notice.message}", notice.category, stacklevel=2)
    return config


def apply_overrides(data: dict[str, Any], items: list[str]) -> dict[str, Any]:
    """``data`` (a config as plain mappings) with each ``KEY=VALUE`` of items set in place: KEY a
    dotted path (``sim.wall.seed``), VALUE parsed as YAML; returns data. An item without ``=``, with
    an empty key or a value that is not YAML raises ConfigError naming it (the values are validated with the config)."""
    for item in items:
        key, sep, value = item.partition("=")
        parts = key.split(".")
        if not sep or not all(parts):
            raise ConfigError(f"override {item!r}: expected KEY=VALUE, KEY a dotted path")
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {item!r}: {part!r} is not a section")
        try:
            node[parts[-1]] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ConfigError(f"override {item!r}: the value is not YAML ({exc})") from None
    return data


def load_config(path: str | Path | None = None) -> Config:
    """Read a YAML config file; ``None`` gives the built-in defaults.

    Relative paths inside the file (model, wall file, log, output directory)
    are relative to the working directory, as on any command line.
    """
    if path is None:
        return Config()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc})") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{path}{where}: invalid YAML: {problem}") from None
    if data is None:
        data = {}
    return config_from_dict(data, str(path))


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping (YAML keeps the last one
    silently, so the first would be ignored)."""

    def construct_mapping(self, node, deep=False):
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"key {key!r} given twice (first at line {seen[key].start_mark.line + 1})",
                    key_node.start_mark,
                )
            seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


def missing_files(config: Config) -> list[str]:
    """The files a config names that do not exist, as ``key: path: problem`` lines."""
    problems = []
    from travmap.config.prediction import resolve_model_path

    if not resolve_model_path(Path(config.model.path)).is_file():
        problems.append(f"model.path: {config.model.path}: model file not found")
    wall_file = config.sim.wall.file
    if wall_file is not None and not Path(wall_file).is_file():
        problems.append(f"sim.wall.file: {wall_file}: wall file not found")
    return problems


class _ConfigDumper(yaml.SafeDumper):
    """Block style for sections, flow style for lists (vectors read as ``[x, y]``)."""


_ConfigDumper.add_representer(
    list,
    lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True),
)


def config_to_yaml(config: Config) -> str:
    """The effective config, every default filled in, as YAML."""
    data = config.model_dump(mode="json")
    return yaml.dump(data, Dumper=_ConfigDumper, sort_keys=False, width=100)


def config_json_schema() -> dict[str, Any]:
    """The JSON schema of :class:`Config`."""
    return Config.model_json_schema()
