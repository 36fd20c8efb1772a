"""Objects as the bytes of their attributes: how a planned stop crosses from the planning process.

The control cycle reads a stop from the planning process when it may execute it (a decision near,
a plan late), once in a while, so the code that reads it is cold there. Unpickling one took
163-229 us so (medians per approach, 20 ms between reads); one struct and the arrays' views here
take 104-161 us, and 3-9 us warm against 5-14 (``benchmarks/bench_stop_read.py``). Cold, each call
into a library costs some 20 us on the project's VMs whatever it does: fewer calls is the gain.

An object is *flat* when its class keeps its state in ``__dict__`` and pickles by default, and each
attribute is a float, an int, a bool, None, a str, one of the shared objects (both processes hold
them: sent as their index in the table), a NumPy array of one of :data:`DTYPES`, or a flat object.
Its *layout* (its class, its attributes' names and kinds, the layouts of the objects it holds) is
sent once, with the first object that has it; an object then crosses as its layout's number, one
struct of its numbers (its arrays' shapes among them), then its arrays' bytes. What is not flat
crosses pickled (:func:`safestop.supervisor.wire.dumps`), as before.

The object read is the one unpickling would give (``cls.__new__(cls)``, then its ``__dict__``):
each attribute equal, of the same type, its arrays writable and of the same dtype and shape (only
the order of its ``__dict__``'s keys may differ: the read sets them kind by kind).
"""

from __future__ import annotations

import math
import operator
import pickle
import struct

import numpy as np

#: The dtypes an array may have (sent as their index; any other dtype makes the object pickled).
DTYPES = (np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_))
#: Each dtype's index in :data:`DTYPES` (looked up by equality: compiled code makes its own instances).
DTYPE_INDEX = {d: k for k, d in enumerate(DTYPES)}

# The kinds of an attribute, and their struct codes ('' for none in the struct).
_FLOAT, _INT, _BOOL, _SHARED, _NONE, _STR, _ARRAY, _OBJECT, _F64, _I64 = range(10)
_CODES = {_FLOAT: "d", _INT: "q", _BOOL: "?", _SHARED: "q", _F64: "d", _I64: "q"}

#: Tags of an encoded object: a known layout, or a new one (its pickled layout first).
TAG_FLAT, TAG_LAYOUT = b"F", b"N"
_NUMBER = struct.Struct("<H")
_NEW = struct.Struct("<HI")

#: The layouts an encoder numbers at most; objects of more layouts cross pickled.
MAX_LAYOUTS = 64


def _flat_class(cls: type) -> bool:
    """Whether ``cls`` pickles by its ``__dict__`` alone: no slots with names in its bases, no
    built-in base (a dict's items, a float's value are not in ``__dict__``), no reduction or
    state of its own."""
    for c in cls.__mro__[:-1]:  # (all but object)
        if c.__module__ == "builtins" or c.__dict__.get("__slots__", ()):
            return False
    return (cls.__reduce_ex__ is object.__reduce_ex__ and cls.__reduce__ is object.__reduce__
            and getattr(cls, "__getstate__", None) is getattr(object, "__getstate__", None)
            and getattr(cls, "__setstate__", None) is None and getattr(cls, "__getnewargs_ex__", None) is None
            and getattr(cls, "__getnewargs__", None) is None)


class FlatEncoder:
    """Encodes flat objects (the planning process's side; ``ids`` maps the shared objects' ``id``
    to their index in the table)."""

    def __init__(self, ids: dict[int, int]) -> None:
        self._ids = ids
        self._known: dict[tuple, tuple[int, struct.Struct]] = {}  # layout: its number and struct
        self._classes: dict[type, bool] = {}

    def _layout(self, obj, values: list, arrays: list, seen: set) -> tuple | None:
        cls = type(obj)
        ok = self._classes.get(cls)
        if ok is None:
            ok = self._classes[cls] = _flat_class(cls)
        if not ok or id(obj) in seen:
            return None
        seen.add(id(obj))
        d = getattr(obj, "__dict__", None)
        if type(d) is not dict:
            return None
        fields = []
        ids = self._ids
        for key, v in d.items():
            if type(key) is not str:
                return None
            t = type(v)
            k = ids.get(id(v))
            if k is not None:
                fields.append((key, _SHARED, None))
                values.append(k)
            elif t is float or t is int or t is bool or t is np.float64 or t is np.int64:
                kind = (_FLOAT if t is float else _INT if t is int else _BOOL if t is bool
                        else _F64 if t is np.float64 else _I64)
                fields.append((key, kind, None))
                values.append(v)
            elif v is None:
                fields.append((key, _NONE, None))
            elif t is str:
                fields.append((key, _STR, v))  # (a str is part of the layout)
            elif t is np.ndarray:
                dt = DTYPE_INDEX.get(v.dtype)
                if dt is None or id(v) in seen:  # (an array held twice would be read as two)
                    return None
                seen.add(id(v))
                fields.append((key, _ARRAY, (dt, v.ndim)))
                values.extend(v.shape)
                arrays.append(v)
            else:
                sub = self._layout(v, values, arrays, seen)
                if sub is None:
                    return None
                fields.append((key, _OBJECT, sub))
        return cls, tuple(fields)

    def encode(self, obj) -> bytes | None:
        """``obj``'s bytes, or None when it is not flat (or its layout is one too many)."""
        values, arrays = [], []
        layout = self._layout(obj, values, arrays, set())
        if layout is None:
            return None
        known = self._known.get(layout)
        s = known[1] if known is not None else _struct(layout)
        try:
            head = s.pack(*values)
        except struct.error:  # (an int beyond 64 bits)
            return None
        new = known is None
        if new:
            if len(self._known) >= MAX_LAYOUTS:
                return None
            known = self._known[layout] = (len(self._known), s)
        n = known[0]
        # Each array's bytes padded to 8, so that every array read is aligned (compiled code wants it).
        body = head + b"".join(a.tobytes() + bytes(-a.nbytes % 8) for a in arrays)
        if new:
            lay = pickle.dumps((n, layout), pickle.HIGHEST_PROTOCOL)  # (classes by reference)
            return TAG_LAYOUT + _NEW.pack(n, len(lay)) + lay + TAG_FLAT + _NUMBER.pack(n) + body
        return TAG_FLAT + _NUMBER.pack(n) + body


class _Recipe:
    """How to build the objects of one layout from its struct's values and its arrays: the
    attributes grouped by kind, each with the index of its value (or array), so that a read is a
    few calls per group rather than a branch per attribute (it runs cold, in the cycle)."""

    __slots__ = ("cls", "pick", "scalar_keys", "arrays", "shared", "wrapped", "objects", "consts")

    def __init__(self, layout: tuple, at: list, arrays: list) -> None:
        # ``at``: [the next value's index]; ``arrays``: (index of the first dim, ndim, dtype) of every
        # array in the order of the bytes (the encoder's: attributes in order, nested ones inline).
        self.cls, fields = layout
        scalars, self.arrays, self.shared, self.wrapped, self.objects = [], [], [], [], []
        self.consts = {}
        for key, kind, extra in fields:
            i = at[0]
            if kind <= _BOOL:
                scalars.append((key, i))
                at[0] += 1
            elif kind == _ARRAY:
                self.arrays.append((key, len(arrays)))
                arrays.append((i, extra[1], DTYPES[extra[0]]))
                at[0] += extra[1]
            elif kind == _SHARED:
                self.shared.append((key, i))
                at[0] += 1
            elif kind == _F64 or kind == _I64:
                self.wrapped.append((key, i, np.float64 if kind == _F64 else np.int64))
                at[0] += 1
            elif kind == _OBJECT:
                self.objects.append((key, _Recipe(extra, at, arrays)))
            else:
                self.consts[key] = None if kind == _NONE else extra
        self.scalar_keys = tuple(k for k, _ in scalars)
        idx = [i for _, i in scalars]
        self.pick = (None if not idx else (lambda v, i=idx[0]: (v[i],)) if len(idx) == 1
                     else operator.itemgetter(*idx))

    def build(self, values: tuple, arrays: list, table: tuple):
        d = dict(zip(self.scalar_keys, self.pick(values))) if self.pick is not None else {}
        for key, k in self.arrays:
            d[key] = arrays[k]
        for key, i in self.shared:
            d[key] = table[values[i]]
        for key, i, typ in self.wrapped:
            d[key] = typ(values[i])
        for key, sub in self.objects:
            d[key] = sub.build(values, arrays, table)
        if self.consts:
            d.update(self.consts)
        obj = self.cls.__new__(self.cls)
        obj.__dict__.update(d)
        return obj


class _Plan:
    """What reading one layout takes: its struct, its arrays in the order of their bytes, and the
    recipe of its object."""

    __slots__ = ("struct", "arrays", "recipe")

    def __init__(self, layout: tuple) -> None:
        self.struct = _struct(layout)
        self.arrays: list = []
        self.recipe = _Recipe(layout, [0], self.arrays)


def _struct(layout: tuple) -> struct.Struct:
    """The struct of a layout's numbers, in the order the encoder lists them (the attributes in
    order, a held object's inline), for both sides."""
    codes: list[str] = []
    _codes(layout, codes)
    return struct.Struct("<" + "".join(codes))


def _codes(layout: tuple, out: list) -> None:
    for _, kind, extra in layout[1]:
        if kind == _ARRAY:
            out.append("q" * extra[1])
        elif kind == _OBJECT:
            _codes(extra, out)
        else:
            out.append(_CODES.get(kind, ""))


class FlatDecoder:
    """Reads what :class:`FlatEncoder` wrote, with the same shared ``table`` (the supervisor's
    side). A new layout is learnt when its message arrives (:meth:`learn`), even if the object
    it came with is never read: later objects refer to it."""

    def __init__(self, table: tuple) -> None:
        self.table = table
        self._plans: dict[int, _Plan] = {}

    def learn(self, data: bytes) -> bytes:
        """``data`` with a new layout learnt and cut off (the object's :data:`TAG_FLAT` form)."""
        if data[:1] != TAG_LAYOUT:
            return data
        n, size = _NEW.unpack_from(data, 1)
        at = 1 + _NEW.size
        k, layout = pickle.loads(data[at:at + size])
        if k != n:
            raise ValueError(f"flat layout: number {n} in the header, {k} in the layout")
        self._plans[n] = _Plan(layout)
        return data[at + size:]

    def decode(self, data: bytes):
        """The object of a :data:`TAG_FLAT` message."""
        n = _NUMBER.unpack_from(data, 1)[0]
        plan = self._plans.get(n)
        if plan is None:
            raise ValueError(f"flat object: layout {n} was never sent")
        s = plan.struct
        at = 1 + _NUMBER.size + s.size
        values = s.unpack_from(data, 1 + _NUMBER.size)
        buf = bytearray(memoryview(data)[at:])  # (the arrays' one writable buffer)
        arrays = []
        off = 0
        for i, ndim, dtype in plan.arrays:
            shape = values[i:i + ndim]
            count = shape[0] if ndim == 1 else math.prod(shape)
            if count:
                a = np.frombuffer(buf, dtype, count, off)
                off += -(-count * dtype.itemsize // 8) * 8  # (padded to 8)
                arrays.append(a if ndim == 1 else a.reshape(shape))
            else:
                arrays.append(np.empty(shape, dtype))
        if off != len(buf):
            raise ValueError(f"flat object: {len(buf)} bytes of arrays, the layout reads {off}")
        return plan.recipe.build(values, arrays, self.table)


__all__ = ["DTYPES", "DTYPE_INDEX", "MAX_LAYOUTS", "TAG_FLAT", "TAG_LAYOUT", "FlatDecoder", "FlatEncoder"]
