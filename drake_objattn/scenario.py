"""Typed scenario description, loaded from YAML with Drake's typed loader.

A scenario is everything needed to build one world: the PR2's posture, the
table, the head camera, the held bottle with its almonds, and the objects on
the table. One ``random_seed`` feeds all randomness (random placement regions,
clutter shapes and colours, textures), so the same file gives the same world.

Example (see diagrams/pour.yaml)::

    random_seed: 0
    objects:
      - name: mug
        kind: mug
        variant: brown
        region: {low: [0.80, -0.20, -30], high: [0.90, -0.05, 30]}

The dataclasses are in scenario_schema.py, the range checks in
scenario_validation.py; this module reads the YAML (YAML 1.2 numbers, duplicate
keys refused), walks it against the schema and is where callers import every
scenario name from.
"""

import dataclasses
import math
import re
import types
import typing
from pathlib import Path

import yaml

from drake_objattn.scenario_schema import (
    CONTAINER_COLUMNS,
    CONTAINER_DECOMPOSITION,
    MESH_DECOMPOSITION,
    OBJECT_KINDS,
    CameraConfig,
    ClutterConfig,
    DustpanMove,
    HeldObjectConfig,
    LightingConfig,
    MeshFile,
    ObjectPlacement,
    PlacementRegion,
    Pr2Config,
    Scenario,
    ScenarioError,
    TableConfig,
    resolve_path,
    sample_xy_yaw,
)
from drake_objattn.scenario_validation import (
    MAX_ALMONDS,
    MAX_CLUTTER,
    MAX_DURATION,
    MAX_IMAGE,
    MAX_OBJECTS,
    ROLES,
    TASKS,
    check_ranges,
    validate_scenario,
)

__all__ = [
    "CONTAINER_COLUMNS", "CONTAINER_DECOMPOSITION", "MAX_ALMONDS", "MAX_CLUTTER", "MAX_DURATION",
    "MAX_IMAGE", "MAX_OBJECTS", "MESH_DECOMPOSITION", "OBJECT_KINDS", "ROLES", "TASKS",
    "CameraConfig", "ClutterConfig", "DustpanMove", "HeldObjectConfig", "LightingConfig", "MeshFile",
    "ObjectPlacement", "PlacementRegion", "Pr2Config", "Scenario", "ScenarioError",
    "TableConfig", "check_against_schema", "check_ranges", "load_scenario", "parse_yaml",
    "resolve_path", "sample_xy_yaw", "validate_scenario",
]


def load_scenario(
    *, filename: str | Path | None = None, text: str | None = None, name: str | None = None
) -> Scenario:
    """Loads a Scenario from a YAML file or text and validates it.

    `name` selects a top-level key (a file may hold several scenarios).
    Unknown keys, wrong types and missing mesh files raise ScenarioError naming
    the key or path and the file.
    """
    from pydrake.common.yaml import yaml_load_typed

    if (filename is None) == (text is None):
        raise ScenarioError("give exactly one of filename= or text=")
    where = str(filename) if filename is not None else "<scenario text>"
    if filename is not None:
        if Path(filename).is_dir():
            raise ScenarioError(f"scenario file {filename}: is a directory, not a YAML file")
        if not Path(filename).is_file():
            raise ScenarioError(f"scenario file not found: {filename}")
        try:
            raw_text = Path(filename).read_text(encoding="utf-8")
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{where}: not a text (UTF-8) file: byte {e.start} is "
                                f"{e.object[e.start:e.start + 1]!r}") from None
    else:
        raw_text = text
    raw = parse_yaml(raw_text, where=where)
    if name is not None:
        if not isinstance(raw, dict) or name not in raw:
            raise ScenarioError(f"{where}: no scenario named {name!r} at the top level")
        raw = raw[name]
    raw = raw if raw is not None else {}
    check_against_schema(raw, Scenario, key="", where=where)
    try:
        # Drake's typed loader reads what our parser read (YAML 1.2 floats,
        # duplicate keys refused), not the text again.
        scenario = yaml_load_typed(schema=Scenario, data=yaml.safe_dump(raw))
    except (RuntimeError, TypeError, ValueError, KeyError) as e:
        raise ScenarioError(f"{where}: {e}") from None
    scenario.source_dir = str(Path(filename).resolve().parent) if filename is not None else ""
    validate_scenario(scenario, where=where)
    return scenario


class _ScenarioYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with two changes: numbers written as YAML 1.2
    and most people write them (1e6, 1e-3, 5E+2: YAML 1.1 wants a dot) are
    floats, and a key given twice in one mapping is an error."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first on line {seen[key] + 1}; "
                        "the second would silently replace it)", key_node.start_mark)
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_ScenarioYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def parse_yaml(text: str, *, where: str):
    """YAML text -> plain data (see _ScenarioYamlLoader); ScenarioError naming
    `where` and the line on a syntax error or a duplicate key."""
    try:
        return yaml.load(text, Loader=_ScenarioYamlLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        if "duplicate key" in str(problem):
            raise ScenarioError(f"{where}: {line}{problem}") from None
        detail = " ".join(str(e).split())
        raise ScenarioError(f"{where}: {line}not valid YAML: {detail}") from None


def check_against_schema(value, schema, *, key: str, where: str) -> None:
    """Walks raw YAML data against a dataclass schema so that an unknown key
    or a wrong type is reported with its full key path (Drake's loader names
    neither for some errors)."""

    def fail(msg: str):
        raise ScenarioError(f"{where}: {key or '<top level>'}: {msg}")

    def child(name) -> str:
        return f"{key}.{name}" if key else str(name)

    origin = typing.get_origin(schema)
    if dataclasses.is_dataclass(schema):
        if not isinstance(value, dict):
            fail(f"expected a mapping ({schema.__name__}), got {value!r}")
        hints = typing.get_type_hints(schema)
        for name, item in value.items():
            if name not in hints or name == "source_dir":
                known = ", ".join(k for k in hints if k != "source_dir")
                raise ScenarioError(f"{where}: {child(name)}: unknown key (known: {known})")
            check_against_schema(item, hints[name], key=child(name), where=where)
    elif origin in (typing.Union, types.UnionType):
        options = [t for t in typing.get_args(schema) if t is not type(None)]
        if value is None and len(options) < len(typing.get_args(schema)):
            return
        check_against_schema(value, options[0], key=key, where=where)
    elif origin is list:
        if not isinstance(value, list):
            fail(f"expected a list, got {value!r}")
        (item_type,) = typing.get_args(schema)
        for i, item in enumerate(value):
            check_against_schema(item, item_type, key=f"{key}[{i}]", where=where)
    elif schema is bool:
        if not isinstance(value, bool):
            fail(f"expected true/false, got {value!r}")
    elif schema is int:
        if isinstance(value, bool) or not isinstance(value, int):
            fail(f"expected an integer, got {value!r}")
    elif schema is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"expected a number, got {value!r}")
        if not math.isfinite(value):
            fail(f"{value!r} is not a finite number")
    elif schema is str:
        if not isinstance(value, str):
            fail(f"expected a string, got {value!r}")
