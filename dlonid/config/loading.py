"""Reading a config file: YAML parsed and validated, every failure a ConfigError naming the file
and the field; dotted-key overrides (``--set install.gamma=0.98``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from dlonid.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


def format_validation(path: Path, err: ValidationError) -> str:
    """The message of a config that failed validation: ``path``, then one line per field."""
    lines = [f"{path}: invalid config ({err.error_count()} problem(s)):"]
    for e in err.errors():
        field = ".".join(str(x) for x in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (check its spelling; see the shipped configs for valid keys)"
        lines.append(f"  {field}: {msg}")
    return "\n".join(lines)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file, turning every failure into a ConfigError naming the file."""
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text (UTF-8) file, so not a YAML config ({exc}); "
                          "give the study, DLON or problem YAML file") from exc
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file: {exc.strerror or exc}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    except RecursionError as exc:  # the parser recurses once per nesting level
        raise ConfigError(f"{path}: the YAML is nested too deeply to read; a config needs a "
                          "few levels, so flatten it") from exc


def load_model(path: Path, model: type[M], data: Any = None) -> M:
    """Validate ``data`` (or the YAML at ``path``) as ``model``; errors name file and field."""
    if data is None:
        data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation(path, exc)) from exc



def set_dotted_key(data: dict[str, Any], dotted: str, value: Any, path: Path) -> None:
    """``data[a][b][c] = value`` for ``'a.b.c'``, making missing sections; ConfigError naming
    the key when a part is empty or a parent is not a section (``seed.x``)."""
    parts = dotted.split(".")
    if not all(p.strip() for p in parts):
        raise ConfigError(f"{path}: setting {dotted!r}: every part of a dotted key needs a "
                          "name (e.g. install.gamma)")
    node = data
    for i, key in enumerate(parts[:-1]):
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        elif not isinstance(child, dict):
            where = ".".join(parts[:i + 1])
            raise ConfigError(f"{path}: setting {dotted!r}: {where} is a value "
                              f"({child!r}), not a section with keys; set {where} itself")
        node = child
    node[parts[-1]] = value


def set_dotted(data: dict[str, Any], overrides: dict[str, Any],
               path: Path = Path("(command line)")) -> None:
    """Set each dotted key (``collect.jobs``) of ``overrides`` in the nested mapping ``data``,
    creating sections as needed; a None value leaves the key alone (an option not given)."""
    for dotted, value in overrides.items():
        if value is not None:
            set_dotted_key(data, dotted, value, path)

