"""Short, countable keys for the supervisor's reasons (:attr:`Diagnostics.reason`).

A reason names what happened and often a measurement (``"fail-safe: human data stale
(25.0 ms old)"``, ``"danger: robot SSL 4 / human SSL 1, margin -0.012 m"``). To count
stops by cause, :func:`reason_key` keeps the first two colon-separated parts and, of those,
the words before the first number, comma, parenthesis or ``=`` sign:
``"fail-safe: human data stale"``, ``"danger"``, ``"fail-safe: solver error ValueError"``.
"""

from __future__ import annotations

import re

_CUT = re.compile(r"[(,=\d]")


def reason_key(reason: str) -> str:
    """The cause of ``reason`` without its measurements.

    Parameters
    ----------
    reason
        A reason string of the supervisor (``""`` for none).

    Returns
    -------
    str
        ``"danger"`` for every danger detection, the reason's leading words for a fail-safe
        one (``"fail-safe: human data missing"``), ``"none"`` for an empty reason.

    Examples
    --------
    >>> reason_key("fail-safe: human data stale (25.0 ms old)")
    'fail-safe: human data stale'
    >>> reason_key("danger: robot SSL 4 / human SSL 1, margin -0.012 m")
    'danger'
    """
    # The first clause names the cause; what follows a ';' says how it was handled.
    text = str(reason).split(";", 1)[0].strip()
    if not text:
        return "none"
    if text.startswith("danger"):
        return "danger"
    # At most two colon-separated parts: "fail-safe: solver error ValueError: <message>".
    head = ":".join(text.split(":", 2)[:2])
    key = _CUT.split(head, maxsplit=1)[0].strip().rstrip(":").strip()
    return key or text
