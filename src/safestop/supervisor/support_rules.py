"""Deny by default: a list of the settings' fields and the values a fast path implements.

A fast path that computes part of what :class:`~safestop.supervisor.Supervisor` computes
carries only part of its state: a setting that changes what the path covers would be ignored
by it, and its results would drift from the Python cycle's silently. So such a path runs only
on settings it lists field by field, with the values it implements (a :class:`Rule` per
field), and a field that is not on its list (a new one) refuses it. Two paths use this: the
supervisor's compiled ordinary cycle (:mod:`safestop.supervisor.fast_cycle`) and the study's
compiled loop (:mod:`safestop.simulation.compiled_support`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    """The values of one field a fast path implements.

    Attributes
    ----------
    allows
        Whether a value is implemented.
    supported
        The implemented values, in words.
    why
        What the path would miss for another value (for the refusal's message).
    """

    allows: Callable[[object], bool]
    supported: str
    why: str = ""


def any_value(why: str) -> Rule:
    """Every value is implemented (``why`` says how the path reads the field)."""
    return Rule(lambda v: True, "any value", why)


def only(value, why: str) -> Rule:
    """Only ``value`` (``None`` and booleans by identity)."""
    return Rule(lambda v: v is value if value is None or isinstance(value, bool) else v == value, repr(value), why)


def one_of(values: tuple, why: str) -> Rule:
    """One of ``values`` (by identity)."""
    return Rule(lambda v: any(v is x for x in values), " or ".join(map(repr, values)), why)


def field_refusal(obj, rules_by_class: dict[str, dict[str, Rule]], path: str) -> str:
    """'' when every field of the settings object ``obj`` has a value ``rules_by_class`` lists,
    else why not (an unlisted class, an unclassified field, or a value ``path`` does not implement)."""
    name = type(obj).__name__
    rules = rules_by_class.get(name)
    if rules is None or not dataclasses.is_dataclass(obj):
        return f"{name} is not on the {path}'s list"
    fields = dataclasses.fields(obj)
    for f in fields:  # first: a field the list does not know refuses whatever the others are
        if f.name not in rules:
            return f"{name}.{f.name} is not classified for the {path}"
    for f in fields:
        rule = rules[f.name]
        value = getattr(obj, f.name)
        if not rule.allows(value):
            return f"{rule.why}: {name}.{f.name} = {value!r} (the {path} implements {rule.supported})"
    return ""


__all__ = ["Rule", "any_value", "field_refusal", "one_of", "only"]
