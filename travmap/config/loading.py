"""Reading, validating and writing configs; error messages name the file and the dotted key path."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from travmap.config.composed import Config
from travmap.errors import ConfigError


def _format_errors(source: str, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors(include_url=False):
        path = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not in the schema; see `travmap config schema`)"
        elif "input" in err and err["type"] not in ("missing",):
            shown = repr(err["input"])
            if len(shown) > 60:
                shown = shown[:57] + "..."
            msg = f"{msg} (got {shown})"
        lines.append(f"{source}: {path}: {msg}")
    return "\n".join(lines)


def config_from_dict(data: dict[str, Any], source: str = "<config>") -> Config:
    """Validate a plain mapping into a :class:`Config`; errors name ``source`` and the key path."""
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: the top level must be a mapping of sections, got {type(data).__name__}"
        )
    try:
        with warnings.catch_warnings(record=True) as notices:
            warnings.simplefilter("always", FutureWarning)
            config = Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_errors(source, exc)) from None
    for notice in notices:  # a moved key: say so with the file's name, from the caller's line
        warnings.warn(f"{source}: {notice.message}", notice.category, stacklevel=2)
    return config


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
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{path}{where}: invalid YAML: {problem}") from None
    if data is None:
        data = {}
    return config_from_dict(data, str(path))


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
