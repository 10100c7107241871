"""Deep snapshots of an object's whole state, for the contract tests' "a rejected call changes nothing".

:func:`snapshot` walks an object (an env, its wrappers, a solver) through every attribute, recursively,
and flattens what it finds into {path: leaf}; :func:`changes` lists the paths whose leaves differ
between two snapshots (or exist in one only). What a leaf holds:

* numpy arrays: dtype, shape, the writeable flag and the bytes, so equal means bit for bit equal (NaN
  in the same places with the same payload, -0.0 apart from 0.0); object arrays element by element;
* Python floats and complex numbers: their IEEE bytes; numpy scalars: dtype and bytes; None, bools,
  ints, strings and bytes: type and value;
* numpy Generators and RandomStates: their bit generator's state (a dict, walked as any dict);
* dicts, lists, tuples, sets: their type and length, then every item (sets in sorted order of repr);
* any other object: its type, then every entry of its ``__dict__`` and of its ``__slots__``;
* an object met a second time (a cycle, or two attributes holding the same array): a reference to the
  path where it was first met (public attributes are walked before private ones), so re-binding an attribute
  to a copy is a change too.

Nothing that can hold state is skipped. Functions, methods, classes, modules and compiled (numba)
dispatchers are code, not state: they are leaves compared by identity (``==``), so binding another
function is a change, while their internals (compile caches, closures' code) are not walked. Objects
with neither ``__dict__`` nor ``__slots__`` (locks and other C objects) are leaves compared the same way.
"""

from __future__ import annotations

import struct
import types
from typing import Any

import numpy as np

_CODE = (types.FunctionType, types.BuiltinFunctionType, types.MethodType, types.BuiltinMethodType,
         types.ModuleType, type)


def _is_code(obj: Any) -> bool:
    """Python code, or a compiled (numba) dispatcher: an object with the Python function it compiles and its
    compiled signatures."""
    return isinstance(obj, _CODE) or (hasattr(obj, "py_func") and hasattr(obj, "signatures"))
_SCALARS = (type(None), bool, int, str, bytes)


def snapshot(obj: Any) -> dict[str, tuple]:
    """{path: leaf} of everything reachable from ``obj`` (module docstring); paths start at ``obj``: ``.attr``,
    ``[key]``, ``.bit_generator.state``."""
    out: dict[str, tuple] = {}
    seen: dict[int, str] = {}
    keep: list[Any] = []  # holds every walked object, so no id is reused while the walk runs
    _walk(obj, "", out, seen, keep)
    return out


def changes(before: dict[str, tuple], after: dict[str, tuple]) -> list[str]:
    """The paths of two :func:`snapshot` s whose leaves differ, or that are in one only, sorted."""
    absent = ("<absent>",)
    return sorted(p for p in before.keys() | after.keys() if before.get(p, absent) != after.get(p, absent))


def _float_bytes(x: float) -> bytes:
    return struct.pack("<d", x)


def _walk(obj: Any, path: str, out: dict[str, tuple], seen: dict[int, str], keep: list[Any]) -> None:
    if isinstance(obj, np.generic):  # before float: np.float64 is a float
        out[path] = ("numpy scalar", obj.dtype.str, obj.tobytes())
        return
    if isinstance(obj, float):
        out[path] = ("float", _float_bytes(obj))
        return
    if isinstance(obj, complex):
        out[path] = ("complex", _float_bytes(obj.real), _float_bytes(obj.imag))
        return
    if isinstance(obj, _SCALARS):
        out[path] = (type(obj).__name__, obj)
        return
    if isinstance(obj, np.dtype):
        out[path] = ("dtype", obj.str, str(obj))
        return
    if _is_code(obj):
        out[path] = ("code", obj)
        return
    if id(obj) in seen:
        out[path] = ("same object as", seen[id(obj)])
        return
    seen[id(obj)] = path
    keep.append(obj)
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            out[path] = ("object array", obj.shape, obj.flags.writeable)
            for idx in np.ndindex(obj.shape):
                _walk(obj[idx], f"{path}[{', '.join(map(str, idx))}]", out, seen, keep)
        else:
            out[path] = ("array", obj.dtype.str, obj.shape, obj.flags.writeable, np.ascontiguousarray(obj).tobytes())
        return
    if isinstance(obj, np.random.Generator):
        out[path] = ("Generator", type(obj.bit_generator).__name__)
        _walk(obj.bit_generator.state, f"{path}.bit_generator.state", out, seen, keep)
        return
    if isinstance(obj, np.random.RandomState):
        out[path] = ("RandomState",)
        _walk(obj.get_state(legacy=False), f"{path}.get_state()", out, seen, keep)
        return
    if isinstance(obj, dict):
        out[path] = (type(obj).__name__, len(obj))
        for k, v in obj.items():
            _walk(v, f"{path}[{k!r}]", out, seen, keep)
        return
    if isinstance(obj, (list, tuple)):
        out[path] = (type(obj).__name__, len(obj))
        for i, v in enumerate(obj):
            _walk(v, f"{path}[{i}]", out, seen, keep)
        return
    if isinstance(obj, (set, frozenset)):
        out[path] = (type(obj).__name__, len(obj))
        for i, v in enumerate(sorted(obj, key=repr)):
            _walk(v, f"{path}{{{i}}}", out, seen, keep)
        return
    attrs = dict(vars(obj)) if hasattr(obj, "__dict__") else {}
    for cls in type(obj).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if name not in ("__dict__", "__weakref__") and hasattr(obj, name):
                attrs[name] = getattr(obj, name)
    if not attrs and not hasattr(obj, "__dict__"):
        out[path] = ("opaque", obj)  # no attributes to walk: compared by identity
        return
    out[path] = ("object", type(obj))
    for name in sorted(attrs, key=lambda n: (n.startswith("_"), n)):  # public names first: an object reachable
        # from a public and a private attribute (an array and a tuple of arguments holding it) is named publicly
        _walk(attrs[name], f"{path}.{name}", out, seen, keep)
