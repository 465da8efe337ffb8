"""Range checks of every numeric setting, from the typed schemas, at start-up.

The simulator's settings (``sim/config.SimConfig``) and a part's plain settings
(``ipr_exp.settings``) have a dataclass schema, and each of a part's components (a
node with ``_target_``: perception function, labeler, introspection function, method)
states its ranges in its own signature (``contracts/ranges.Range`` in an ``Annotated``
type). This walks a part's config against both and names the full key of every value
outside its range, of every setting a schema does not know, and of every numeric
setting whose schema states no range (so that no new setting goes unchecked).
"""

from __future__ import annotations

import collections.abc
import dataclasses
import functools
import inspect
import types
import typing
from typing import Annotated, Any

from omegaconf import DictConfig, ListConfig

from ipr_exp.contracts.ranges import Nested, Range


@dataclasses.dataclass(frozen=True)
class Setting:
    """What a schema says about one setting: its range, whether it is whole (an ``int``)
    or a switch (a ``bool``), the schema of a nested node (a settings dataclass or a
    ``Nested`` target)."""

    range: Range | None
    whole: bool
    nested: Any = None
    switch: bool = False
    number: bool = False


def _strip_optional(hint: Any) -> Any:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return args[0] if len(args) == 1 else hint
    return hint


def _innermost(hint: Any) -> Any:
    """The element type of a list / tuple / dict hint (the value type of a dict)."""
    hint = _strip_optional(hint)
    origin = typing.get_origin(hint)
    if origin in (list, tuple, dict, collections.abc.Sequence):
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        return _innermost(args[-1]) if args else hint
    return hint


def _setting(hint: Any) -> Setting:
    hint = _strip_optional(hint)
    meta: tuple[Any, ...] = ()
    if typing.get_origin(hint) is Annotated:
        meta, hint = hint.__metadata__, _strip_optional(hint.__origin__)
    inner = _innermost(hint)
    if typing.get_origin(inner) is Annotated:  # list[Count] and the like
        meta, inner = meta + inner.__metadata__, inner.__origin__
    nested = next((m.target for m in meta if isinstance(m, Nested)), None)
    if nested is None and dataclasses.is_dataclass(hint):
        nested = hint
    rng = next((m for m in meta if isinstance(m, Range)), None)
    whole = inner is int or (typing.get_origin(inner) in (typing.Union, types.UnionType)
                             and int in typing.get_args(inner) and float not in
                             typing.get_args(inner))
    number = inner in (int, float) or (typing.get_origin(inner) in (
        typing.Union, types.UnionType) and bool({int, float} & set(typing.get_args(inner))))
    return Setting(rng, whole, nested, switch=hint is bool, number=number)


@functools.cache
def schema_of(target: Any) -> dict[str, Setting] | None:
    """Each setting of a settings dataclass, a component class or a function, by name;
    None where the target takes ``**kwargs`` (any key)."""
    if isinstance(target, str):
        from ipr_exp.components import import_object

        try:
            target = import_object(target)
        except ImportError:  # the CLI's target check names it (check_targets)
            return None
    obj = target if dataclasses.is_dataclass(target) or not isinstance(target, type) \
        else target.__init__
    try:
        params = inspect.signature(target).parameters
    except (TypeError, ValueError):  # builtins without a signature
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return None
    hints = typing.get_type_hints(obj, include_extras=True)
    return {name: _setting(hints.get(name, Any)) for name in params}


def _values(value: Any) -> list[Any]:
    if isinstance(value, ListConfig | list | tuple):
        return [v for item in value for v in _values(item)]
    if isinstance(value, DictConfig | dict):
        return [v for item in value.values() for v in _values(item)]
    return [value]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def range_errors(node: DictConfig, where: str, schema: Any,
                 components: bool = True) -> list[str]:
    """Every out-of-range, unknown or unranged setting under ``node`` (``schema``: its
    settings dataclass or component target), as messages naming the full key; empty when
    all is well. ``components=False`` skips the nodes with a ``_target_`` (checking those
    imports their modules: torch, OpenCV)."""
    component = "_target_" in node
    if component:
        if not components:
            return []
        schema = str(node._target_)
    settings = schema_of(schema) if schema is not None else None
    errors: list[str] = []
    for key in node:
        if str(key).startswith("_"):
            continue
        full, value = f"{where}.{key}", node[key]
        setting = None if settings is None else settings.get(str(key))
        if settings is not None and setting is None:
            if not component:  # a component's unknown key: check_targets names it
                known = ", ".join(sorted(settings)) or "none"
                errors.append(f"{full}: not a setting of {where} (its settings: {known})")
            continue
        if setting is not None and setting.switch and not isinstance(value, bool):
            errors.append(f"{full}: {value!r} is not true or false")
            continue
        if isinstance(value, DictConfig) and ("_target_" in value or (
                setting is not None and setting.nested is not None)):
            errors += range_errors(value, full, setting.nested if setting else None,
                                   components)
            continue
        # a plain dict's numbers are named by their own key (testbed.sessions.city)
        named = ([(f"{full}.{k}", v) for k, v in value.items()] if isinstance(value, DictConfig)
                 else [(full, value)])
        numbers = [(k, n) for k, v in named for n in _values(v) if _is_number(n)]
        if not numbers:
            continue
        if setting is None or setting.range is None:
            if settings is not None:
                errors.append(f"{full}: its schema ({_name(schema)}) states no range; "
                              "annotate it with a contracts.ranges type")
            continue
        errors += [e for k, v in numbers for e in setting.range.errors(k, v, setting.whole)]
    return errors + _order_errors(node, where, settings)


def _name(schema: Any) -> str:
    return schema if isinstance(schema, str) else getattr(schema, "__qualname__", str(schema))


def _order_errors(node: DictConfig, where: str,
                  settings: dict[str, Setting] | None) -> list[str]:
    """``Range(at_most=...)``: a setting that must not exceed its sibling."""
    out = []
    for key, setting in (settings or {}).items():
        other = setting.range.at_most if setting.range else None
        if other is None or key not in node or other not in node:
            continue
        lo, hi = node[key], node[other]
        if _is_number(lo) and _is_number(hi) and lo > hi:
            out.append(f"{where}.{key}: {lo} exceeds {where}.{other} ({hi})")
    return out
