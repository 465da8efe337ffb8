"""Typed settings with ranges: a component's signature and a part's settings dataclass
state what each setting accepts, and the start-up check names every value outside it."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Annotated

import pytest
from omegaconf import OmegaConf

from ipr_exp.config_ranges import range_errors, schema_of
from ipr_exp.contracts.ranges import Count, Fraction, Nested, Positive, Range, Size
from ipr_exp.settings import PART_SETTINGS
from ipr_exp.sim.config import SimConfig

REPO = Path(__file__).resolve().parents[2]


class Inner:
    def __init__(self, scale: Positive = 1.0) -> None:
        self.scale = scale


class Widget:
    """A made-up component: its ranges are in its own signature."""

    def __init__(self, epochs: Count = 1, share: Fraction = 0.5,
                 low: Annotated[float, Range(0, at_most="high")] = 0.0, high: Positive = 1.0,
                 sizes: Annotated[list[int], Range(8)] = (8,), width: Size | None = None,
                 inner: Annotated[dict | None, Nested(f"{__name__}.Inner")] = None,
                 block: Annotated[int, Range(1, 255, odd=True, note="a window")] = 5,
                 name: str = "w", unranged: float = 0.0) -> None:
        pass


@dataclasses.dataclass
class Part:
    widget: object
    enabled: bool
    per_env: Annotated[dict[str, int], Range(0)]


def _errors(widget: dict, **part) -> list[str]:
    node = OmegaConf.create({"widget": {"_target_": f"{__name__}.Widget", **widget},
                             "enabled": True, "per_env": {"city": 1}, **part})
    return range_errors(node, "p", Part)


@pytest.mark.parametrize("widget,needle", [
    ({"epochs": 0}, r"^p\.widget\.epochs: 0 is out of range \(must be >= 1\)$"),
    ({"epochs": 2.5}, r"^p\.widget\.epochs: 2.5 must be a whole number$"),
    ({"share": 1.5}, r"^p\.widget\.share: 1.5 is out of range \(must be within \[0, 1\]\)$"),
    ({"high": float("nan")}, r"^p\.widget\.high: nan is not a finite number$"),
    ({"low": 2.0, "high": 1.0}, r"^p\.widget\.low: 2.0 exceeds p\.widget\.high \(1.0\)$"),
    ({"sizes": [16, 4]}, r"^p\.widget\.sizes: 4 is out of range"),
    ({"width": -1}, r"^p\.widget\.width: -1 is out of range"),  # Optional keeps its range
    ({"inner": {"scale": 0}}, r"^p\.widget\.inner\.scale: 0 is out of range \(must be >= 1e-09"),
    ({"inner": {"sclae": 1}}, r"^p\.widget\.inner\.sclae: not a setting of p\.widget\.inner "
                              r"\(its settings: scale\)$"),
    ({"block": 4}, r"^p\.widget\.block: 4 must be odd \(a window\)$"),
    ({"block": 0}, r"^p\.widget\.block: 0 is out of range \(must be within \[1, 255\]\) "
                   r"\(a window\)$"),
    ({"unranged": 1.0}, r"^p\.widget\.unranged: its schema .*Widget\) states no range"),
])
def test_a_components_own_signature_states_its_ranges(widget: dict, needle: str) -> None:
    errors = _errors(widget)
    assert len(errors) == 1 and re.search(needle, errors[0]), errors


def test_a_parts_settings_dataclass_states_its_types_and_ranges() -> None:
    assert _errors({}) == []  # in range, strings and None ignored
    assert _errors({}, per_env={"city": -2}) == [
        "p.per_env.city: -2 is out of range (must be >= 0)"]
    assert _errors({}, enabled="maybe") == ["p.enabled: 'maybe' is not true or false"]
    assert _errors({}, enabeld=True) == [
        "p.enabeld: not a setting of p (its settings: enabled, per_env, widget)"]
    # a component's unknown key is the target check's to name (it binds the signature)
    assert _errors({"epohcs": 3}) == []


def test_components_are_skipped_when_no_stage_builds_them() -> None:
    node = OmegaConf.create({"widget": {"_target_": f"{__name__}.Widget", "epochs": 0},
                             "enabled": True, "per_env": {}})
    assert range_errors(node, "p", Part, components=False) == []
    assert range_errors(node, "p", Part) != []


def test_an_unimportable_target_is_left_to_the_target_check() -> None:
    node = OmegaConf.create({"_target_": "ipr_exp.nope.Nothing", "epochs": 0})
    assert range_errors(node, "x", None) == []


def _targets() -> set[str]:
    return {m.group(1) for f in (REPO / "conf").rglob("*.yaml")
            for m in re.finditer(r"_target_:\s*([\w.]+)", f.read_text())}


def test_every_numeric_setting_of_every_shipped_component_and_part_states_a_range() -> None:
    """A new numeric parameter without a ``contracts.ranges`` type fails here, not only
    when some config happens to set it (the walker flags those at start-up): every
    component of ``conf/``, every part's settings, the simulator's."""
    schemas = {t: schema_of(t) for t in _targets() if not t.startswith("ipr_exp.data.")
               and t.startswith("ipr_exp.")}
    assert len(schemas) >= 18, sorted(schemas)
    schemas |= {s.nested: schema_of(s.nested) for schema in list(schemas.values()) if schema
                for s in schema.values() if isinstance(s.nested, str)}  # labeler.gp
    assert "ipr_exp.labelers.costmap_gp.CostmapGP" in schemas
    todo = [*PART_SETTINGS.values(), SimConfig]
    while todo:  # the parts' settings and every dataclass nested in them
        cls = todo.pop()
        schemas[cls.__qualname__] = schema_of(cls)
        todo += [s.nested for s in schema_of(cls).values()
                 if dataclasses.is_dataclass(s.nested)]
    unranged = [f"{name}.{key}" for name, schema in schemas.items() if schema
                for key, s in schema.items() if s.number and s.range is None]
    assert unranged == []
