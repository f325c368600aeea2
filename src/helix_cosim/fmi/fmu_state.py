"""FMU state as data only: a versioned, self-describing binary layout, no pickle.

``fmi2SerializeFMUstate`` bytes come from the caller, so loading them must never run code.
A serialised state is::

    magic    8 bytes   b"HELIXST\\0"
    version  uint32 LE FORMAT_VERSION
    length   uint64 LE length of the header
    header   JSON (UTF-8): model name, package version, FMI variable values, FMI flags and
             the physics object as a tree of plain nodes (below)
    data     the raw little-endian bytes of every array, at the offsets the header names

The physics object is walked attribute by attribute (:func:`encode_tree`). Nodes are scalars
(bool, int, float, complex, str, None), numpy arrays and scalars of numeric dtypes, lists,
tuples, deques and dicts of those, and ``obj`` nodes for instances (their attribute names and
class name). Functions, classes, modules and objects of foreign libraries are ``skip`` nodes:
they are structure, rebuilt by the FMU's own initialisation from the saved parameters.

Loading (:func:`decode`) checks magic, version, every length, offset, dtype (an allow-list)
and shape, and builds only numbers, strings, numpy arrays and plain containers. The tree is
then applied onto a *fresh* physics object built by the FMU (:func:`restore_tree`): the saved
tree must have the fresh object's classes and attribute names, arrays its dtypes and (in
place) shapes; any difference refuses the state and names the path.
"""

from __future__ import annotations

import json
import math
import struct
import sys
import types
from collections import deque
from enum import Enum
from typing import Any

import numpy as np

MAGIC = b"HELIXST\x00"
FORMAT_VERSION = 1
_PREFIX = struct.Struct("<8sIQ")
#: dtypes an array in a state may have
ALLOWED_DTYPES = frozenset({"<f8", "<f4", "<i8", "<i4", "<i2", "|i1", "<u8", "<u4", "<u2",
                            "|u1", "|b1", "<c16", "<c8"})
_SCALARS = {bool: "b", int: "i", float: "f", str: "s"}
_SEQUENCES = {list: "list", tuple: "tuple", deque: "deque"}
#: packages whose objects are walked; objects of other libraries are structure (skipped)
_WALKED_PACKAGES = ("helix_cosim", "_helix_user_")


class StateError(ValueError):
    """A state that cannot be serialised, or bytes that are not a valid state."""


# -- encoding ---------------------------------------------------------------------------------
class _Encoder:
    """Walks an object graph into JSON-able nodes and a list of array buffers."""

    def __init__(self) -> None:
        self.buffers: list[bytes] = []
        self.offset = 0
        self.seen: dict[int, int] = {}  # id(object) -> its number in visiting order
        self.alive: list[Any] = []  # keeps visited objects alive so that ids stay unique

    def array(self, arr: np.ndarray, path: str) -> dict[str, Any]:
        """An array node; its bytes go to the data section."""
        dtype = arr.dtype.newbyteorder("<") if arr.dtype.byteorder == ">" else arr.dtype
        if dtype.str not in ALLOWED_DTYPES:
            raise StateError(f"{path}: array dtype {arr.dtype} cannot be saved")
        raw = np.ascontiguousarray(arr, dtype=dtype).tobytes()
        node = {"t": "a", "dtype": dtype.str, "shape": list(arr.shape), "off": self.offset,
                "len": len(raw)}
        self.buffers.append(raw)
        self.offset += len(raw)
        return node

    def node(self, value: Any, path: str) -> dict[str, Any]:
        """The node of ``value`` (recursive)."""
        kind = type(value)
        if value is None:
            return {"t": "n"}
        if kind in _SCALARS:
            return {"t": _SCALARS[kind], "v": value}
        if kind is complex:
            return {"t": "c", "v": [value.real, value.imag]}
        if isinstance(value, np.ndarray):  # aliases are saved twice: restored in place
            return self.array(value, path)
        if isinstance(value, np.generic):
            return {"t": "g", "a": self.array(np.asarray(value), path)}
        if _is_structure(value) or (kind not in _SEQUENCES and kind is not dict
                                    and not kind.__module__.startswith(_WALKED_PACKAGES)):
            return {"t": "skip"}
        if id(value) in self.seen:
            return {"t": "seen", "ref": self.seen[id(value)]}
        self.seen[id(value)] = k = len(self.seen)
        self.alive.append(value)
        if kind in _SEQUENCES:
            node = {"t": _SEQUENCES[kind], "k": k,
                    "items": [self.node(v, f"{path}[{i}]") for i, v in enumerate(value)]}
            if kind is deque:
                node["maxlen"] = value.maxlen
            return node
        if kind is dict:
            return {"t": "dict", "k": k,
                    "items": [[_key(key, path), self.node(v, f"{path}[{key!r}]")]
                              for key, v in value.items()]}
        return {"t": "obj", "k": k, "cls": _class_name(kind),
                "attrs": {name: self.node(v, f"{path}.{name}")
                          for name, v in _attributes(value).items()}}


def _key(key: Any, path: str) -> Any:
    """A dict key as JSON (str, int, float or bool only)."""
    if type(key) not in (str, int, float, bool):
        raise StateError(f"{path}: dict key {key!r} of type {type(key).__name__} cannot be saved")
    return [_SCALARS[type(key)], key]


def _class_name(kind: type) -> str:
    return f"{kind.__module__}:{kind.__qualname__}"


def _resolve_class(name: str, path: str) -> type:
    """The class a state names, for an object the fresh FMU has not created yet: only a class
    of ``helix_cosim`` whose module is already imported (nothing is imported or run)."""
    module_name, _, qualname = name.partition(":")
    module = sys.modules.get(module_name)
    if not module_name.startswith("helix_cosim.") or module is None or not qualname:
        raise StateError(f"{path}: class {name!r} is not a class of this FMU")
    cls: Any = module
    for part in qualname.split("."):
        cls = getattr(cls, part, None)
    if (not isinstance(cls, type) or cls.__module__ != module_name
            or issubclass(cls, BaseException) or cls.__new__ is not object.__new__):
        raise StateError(f"{path}: class {name!r} is not a class of this FMU")
    return cls


def _is_structure(value: Any) -> bool:
    """Functions, classes, modules, enums: code or constants, never state."""
    return isinstance(value, (types.FunctionType, types.BuiltinFunctionType, types.MethodType,
                              types.ModuleType, type, Enum, frozenset, set, bytes, range))


def _attributes(obj: Any) -> dict[str, Any]:
    """Instance attributes from ``__dict__`` and ``__slots__``."""
    attrs = dict(getattr(obj, "__dict__", {}))
    for cls in type(obj).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if name not in ("__dict__", "__weakref__") and hasattr(obj, name):
                attrs[name] = getattr(obj, name)
    return attrs


def encode_tree(obj: Any) -> tuple[dict[str, Any], list[bytes]]:
    """The node tree of ``obj`` and the array buffers it refers to (in offset order)."""
    enc = _Encoder()
    return enc.node(obj, "model"), enc.buffers


def encode(header: dict[str, Any], model: Any) -> bytes:
    """Serialise ``header`` (JSON-able: values, flags) and the physics object ``model``."""
    tree, buffers = encode_tree(model)
    doc = {**header, "model": tree}
    text = json.dumps(doc, allow_nan=True, separators=(",", ":")).encode("utf-8")
    return _PREFIX.pack(MAGIC, FORMAT_VERSION, len(text)) + text + b"".join(buffers)


# -- decoding ---------------------------------------------------------------------------------
def decode(blob: bytes) -> dict[str, Any]:
    """Parse a serialised state into a header dict whose ``model`` is a checked node tree with
    the arrays in place. Raises :class:`StateError` naming what is wrong."""
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise StateError(f"a serialised state is bytes, not {type(blob).__name__}")
    blob = bytes(blob)
    if len(blob) < _PREFIX.size:
        raise StateError(f"{len(blob)} bytes: too short for a helix-cosim FMU state")
    magic, version, length = _PREFIX.unpack_from(blob)
    if magic != MAGIC:
        raise StateError("not a helix-cosim FMU state (bad magic header; states of other "
                         "tools or of older helix-cosim versions are not loaded)")
    if version != FORMAT_VERSION:
        raise StateError(f"state format version {version}; this FMU reads version "
                         f"{FORMAT_VERSION}")
    start = _PREFIX.size
    if length > len(blob) - start:
        raise StateError(f"header length {length} exceeds the {len(blob) - start} bytes left")
    try:
        doc = json.loads(blob[start:start + length].decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise StateError(f"header is not valid JSON: {exc}") from None
    if not isinstance(doc, dict) or "model" not in doc:
        raise StateError("header is not a state description (no 'model' entry)")
    data = memoryview(blob)[start + length:]
    doc["model"] = _check_node(doc["model"], data, "model")
    return doc


def _check_array(node: dict[str, Any], data: memoryview, path: str) -> np.ndarray:
    """The array an ``a`` node describes, after checking dtype, shape, offset and length."""
    dtype, shape, off, size = (node.get(k) for k in ("dtype", "shape", "off", "len"))
    if dtype not in ALLOWED_DTYPES:
        raise StateError(f"{path}: dtype {dtype!r} not allowed ({sorted(ALLOWED_DTYPES)})")
    if (not isinstance(shape, list) or len(shape) > 32
            or not all(type(n) is int and n >= 0 for n in shape)):
        raise StateError(f"{path}: bad array shape {shape!r}")
    if type(off) is not int or type(size) is not int or off < 0 or size < 0:
        raise StateError(f"{path}: bad array offset/length {off!r}/{size!r}")
    expected = math.prod(shape) * np.dtype(dtype).itemsize
    if size != expected:
        raise StateError(f"{path}: {size} bytes for shape {shape} of {dtype} (needs {expected})")
    if off + size > len(data):
        raise StateError(f"{path}: array bytes [{off}, {off + size}) beyond the "
                         f"{len(data)}-byte data section")
    return np.frombuffer(data[off:off + size], dtype=np.dtype(dtype)).reshape(shape).copy()


def _check_node(node: Any, data: memoryview, path: str) -> Any:
    """Validate one node of a loaded tree (recursive); arrays are materialised as ``a``."""
    if not isinstance(node, dict) or not isinstance(node.get("t"), str):
        raise StateError(f"{path}: malformed node {str(node)[:80]!r}")
    t = node["t"]
    if t in ("n", "skip"):
        return {"t": t}
    if t == "seen":
        if type(node.get("ref")) is not int:
            raise StateError(f"{path}: shared reference without a number")
        return {"t": t, "ref": node["ref"]}
    if t in ("b", "i", "f", "s"):
        want = {"b": bool, "i": int, "f": (float, int), "s": str}[t]
        v = node.get("v")
        if not isinstance(v, want) or (t != "b" and type(v) is bool):
            raise StateError(f"{path}: value {v!r} is not of kind {t!r}")
        return {"t": t, "v": float(v) if t == "f" else v}
    if t == "c":
        v = node.get("v")
        if (not isinstance(v, list) or len(v) != 2
                or not all(type(x) in (int, float) for x in v)):
            raise StateError(f"{path}: bad complex value {v!r}")
        return {"t": "c", "v": complex(v[0], v[1])}
    if t == "a":
        return {"t": "a", "v": _check_array(node, data, path)}
    if t == "g":
        arr = _check_array(node.get("a") or {}, data, path)
        if arr.ndim != 0:
            raise StateError(f"{path}: a numpy scalar has shape (), not {arr.shape}")
        return {"t": "g", "v": arr[()]}
    if t in ("list", "tuple", "deque"):
        items = node.get("items")
        if not isinstance(items, list):
            raise StateError(f"{path}: {t} without items")
        maxlen = node.get("maxlen")
        if t == "deque" and maxlen is not None and (type(maxlen) is not int or maxlen < 0):
            raise StateError(f"{path}: bad deque maxlen {maxlen!r}")
        return {"t": t, "maxlen": maxlen, "k": _number(node, path),
                "items": [_check_node(v, data, f"{path}[{i}]") for i, v in enumerate(items)]}
    if t == "dict":
        items = node.get("items")
        if not isinstance(items, list):
            raise StateError(f"{path}: dict without items")
        out = []
        for pair in items:
            if (not isinstance(pair, list) or len(pair) != 2 or not isinstance(pair[0], list)
                    or len(pair[0]) != 2 or pair[0][0] not in ("s", "i", "f", "b")):
                raise StateError(f"{path}: malformed dict entry {str(pair)[:80]!r}")
            key = _check_node({"t": pair[0][0], "v": pair[0][1]}, data, path)["v"]
            out.append((key, _check_node(pair[1], data, f"{path}[{key!r}]")))
        return {"t": "dict", "items": out, "k": _number(node, path)}
    if t == "obj":
        attrs = node.get("attrs")
        if not isinstance(node.get("cls"), str) or not isinstance(attrs, dict):
            raise StateError(f"{path}: malformed object node")
        return {"t": "obj", "cls": node["cls"], "k": _number(node, path),
                "attrs": {str(k): _check_node(v, data, f"{path}.{k}") for k, v in attrs.items()}}
    raise StateError(f"{path}: unknown node kind {t!r}")


def _number(node: dict[str, Any], path: str) -> int:
    k = node.get("k")
    if type(k) is not int or k < 0:
        raise StateError(f"{path}: object number {k!r} is not a non-negative integer")
    return k


# -- applying a loaded tree onto a fresh object ------------------------------------------------
def restore_tree(template: Any, node: dict[str, Any], path: str = "model") -> Any:
    """Apply a loaded ``node`` onto ``template`` (a fresh object of the same FMU and
    parameters); returns the restored value (the template itself for objects, in place for
    arrays of the same shape). Raises :class:`StateError` on any structural difference."""
    return _Restorer().restore(template, node, path)


class _Restorer:
    """One application of a tree; ``memo`` maps object numbers to restored objects (shared
    references and cycles)."""

    def __init__(self) -> None:
        self.memo: dict[int, Any] = {}

    def restore(self, template: Any, node: dict[str, Any], path: str) -> Any:
        """The restored value of one node, on its template value."""
        t = node["t"]
        if t == "skip":
            return template
        if t == "seen":
            if node["ref"] not in self.memo:
                raise StateError(f"{path}: shared reference to unknown object {node['ref']}")
            return self.memo[node["ref"]]
        kind = _template_kind(template)
        if t == "obj":
            return self.restore_object(template, node, path)
        if t != "n" and kind != "n" and kind != t and not {t, kind} <= {"i", "f"}:
            raise StateError(f"{path}: saved {t!r} where the FMU has {kind!r}")
        if t == "a" and isinstance(template, np.ndarray):
            return _restore_array(template, node["v"], path)
        if t in ("list", "tuple", "deque", "dict") and kind == t:
            return self.restore_container(template, node, path)
        return self.build(node, path)

    def build(self, node: dict[str, Any], path: str) -> Any:
        """A value the fresh object does not have yet, made from the saved data."""
        t = node["t"]
        if t == "n":
            return None
        if t in ("b", "i", "f", "s", "c", "g", "a"):
            return node["v"]
        if t == "seen":
            return self.restore(None, node, path)
        if t == "obj":
            return self.restore_object(None, node, path)
        if t == "skip":
            raise StateError(f"{path}: the saved state has code or foreign objects here "
                             "that the FMU has not created")
        if t == "dict":
            out: Any = self.memo.setdefault(node["k"], {})
            for key, sub in node["items"]:
                out[key] = self.build(sub, f"{path}[{key!r}]")
            return out
        items = [self.build(v, f"{path}[{i}]") for i, v in enumerate(node["items"])]
        out = (deque(items, maxlen=node["maxlen"]) if t == "deque"
               else items if t == "list" else tuple(items))
        self.memo[node["k"]] = out
        return out

    def restore_container(self, template: Any, node: dict[str, Any], path: str) -> Any:
        """Lists, tuples, deques, dicts: element-wise onto the template where it has the
        element, built from data where it does not (e.g. a history that grew)."""
        t = node["t"]
        if t == "dict":
            self.memo[node["k"]] = template
            out = {key: (self.restore(template[key], sub, f"{path}[{key!r}]") if key in template
                         else self.build(sub, f"{path}[{key!r}]"))
                   for key, sub in node["items"]}
            template.clear()
            template.update(out)
            return template
        if t == "deque" and template.maxlen != node["maxlen"]:
            raise StateError(f"{path}: saved deque maxlen {node['maxlen']}, the FMU has "
                             f"{template.maxlen}")
        if t != "tuple":
            self.memo[node["k"]] = template
        old = list(template)
        items = [self.restore(old[i], sub, f"{path}[{i}]") if i < len(old)
                 else self.build(sub, f"{path}[{i}]") for i, sub in enumerate(node["items"])]
        if t == "tuple":
            self.memo[node["k"]] = out = tuple(items)
            return out
        if t == "deque":
            template.clear()
            template.extend(items)
        else:
            template[:] = items
        return template

    def restore_object(self, template: Any, node: dict[str, Any], path: str) -> Any:
        """Attribute by attribute onto an instance of the same class with the same attributes;
        an object the fresh FMU has not created yet (``None`` there, e.g. a filter made at the
        first step) is made with ``object.__new__`` of a class of this package, no code run."""
        if template is None:
            template = object.__new__(_resolve_class(node["cls"], path))
            attrs = {name: None for name in node["attrs"]}
        elif _template_kind(template) != "obj":
            raise StateError(f"{path}: saved an object of {node['cls']} where the FMU has "
                             f"{type(template).__name__}")
        elif node["cls"] != _class_name(type(template)):
            raise StateError(f"{path}: saved class {node['cls']}, the FMU has "
                             f"{_class_name(type(template))}")
        else:
            attrs = _attributes(template)
            if set(node["attrs"]) != set(attrs):
                diff = sorted(set(node["attrs"]) ^ set(attrs))
                raise StateError(f"{path}: attributes differ from the FMU's "
                                 f"({', '.join(diff[:5])})")
        self.memo[node["k"]] = template
        for name, sub in node["attrs"].items():
            value = self.restore(attrs[name], sub, f"{path}.{name}")
            if value is not attrs[name] or name not in _attributes(template):
                _set_attribute(template, name, value, path)
        return template


def _restore_array(template: np.ndarray, arr: np.ndarray, path: str) -> np.ndarray:
    """In place where dtype and shape agree (keeps views and aliases), else the saved array."""
    if arr.dtype != template.dtype:
        raise StateError(f"{path}: saved dtype {arr.dtype}, the FMU has {template.dtype}")
    if arr.ndim != template.ndim:
        raise StateError(f"{path}: saved shape {arr.shape}, the FMU has {template.shape}")
    if arr.shape == template.shape and template.flags.writeable:
        np.copyto(template, arr)
        return template
    return arr


def _set_attribute(obj: Any, name: str, value: Any, path: str) -> None:
    """Set an attribute without running the class's code (no properties, no __setattr__)."""
    if name in getattr(obj, "__dict__", {}) or not _is_slot(type(obj), name):
        try:
            vars(obj)[name] = value
            return
        except TypeError:
            raise StateError(f"{path}.{name}: cannot be set") from None
    object.__setattr__(obj, name, value)  # a __slots__ member descriptor


def _is_slot(cls: type, name: str) -> bool:
    return any(name in getattr(c, "__slots__", ()) for c in cls.__mro__)


def _template_kind(value: Any) -> str:
    """The node kind the encoder gives ``value``."""
    if isinstance(value, np.ndarray):
        return "a"
    if isinstance(value, np.generic):
        return "g"
    if value is None:
        return "n"
    kind = type(value)
    if kind in _SCALARS:
        return _SCALARS[kind]
    if kind is complex:
        return "c"
    if _is_structure(value):
        return "skip"
    if kind in _SEQUENCES:
        return _SEQUENCES[kind]
    if kind is dict:
        return "dict"
    return "obj" if kind.__module__.startswith(_WALKED_PACKAGES) else "skip"
