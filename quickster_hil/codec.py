"""Fast LCM codecs compiled at run time from the lcm-gen classes: the bytes and messages of
lcm-gen's own encode/decode, without a hand-written layout.

A generated class describes itself (`__slots__`, `__typenames__`, `__dimensions__`); from that a
`Codec` cuts the message into *segments* at its scalar strings (their length varies per message)
and packs or unpacks each segment with one precompiled big-endian `struct` (no padding, so one
format for several fields gives the bytes the generated code writes field by field). A string
array (joint names, channel names) is one block of bytes.

Decoding is fast when the array sizes and string arrays are those of the last message the
generated decoder decoded: a segment's unpacked sizes and name blocks are compared with them, and
anything else (new names, another size, a wrong fingerprint, truncated data) goes to the generated
decoder, which then teaches the fast path the new layout. So every decoded message, and every
error on malformed data, is lcm-gen's own. Adding a field to a .lcm file needs no edit here.

Per layout, the field copies are generated Python (one statement per field, compiled once), so a
message costs one struct call and a few attribute stores, not an interpreted loop over its fields.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

FORMATS = {"int8_t": "b", "int16_t": "h", "int32_t": "i", "int64_t": "q", "float": "f", "double": "d",
           "boolean": "b", "byte": "B"}
STRING_LENGTH = struct.Struct(">I")


@lru_cache(maxsize=4096)
def encode_string(text: str) -> bytes:
    """One LCM string: byte count (NUL included) + UTF-8 bytes + NUL (cached: strings recur)."""
    encoded = text.encode("utf-8")
    return STRING_LENGTH.pack(len(encoded) + 1) + encoded + b"\0"


@lru_cache(maxsize=256)
def string_block(strings: tuple[str, ...]) -> bytes:
    """An LCM string array as it is on the wire (its size is a separate field)."""
    return b"".join(encode_string(s) for s in strings)


@dataclass(frozen=True)
class Field:
    name: str
    typename: str
    dims: tuple  # () scalar; ints and names of earlier int fields, outermost first

    @property
    def is_string(self) -> bool:
        return self.typename == "string"


def fields_of(msg_type) -> tuple[Field, ...]:
    return tuple(Field(n, t, tuple(d or ())) for n, t, d in
                 zip(msg_type.__slots__, msg_type.__typenames__, msg_type.__dimensions__))


def _supported(fields: tuple[Field, ...]) -> bool:
    """Primitive fields, strings and string arrays of at most one dimension (all ours)."""
    return all((f.typename in FORMATS and f.typename != "byte") or (f.is_string and len(f.dims) <= 1)
               for f in fields)


def _segments(fields: tuple[Field, ...]) -> list[tuple[Field, ...]]:
    """Runs of fields between scalar strings; each scalar string is a run of its own."""
    out, run = [], []
    for f in fields:
        if f.is_string and not f.dims:
            if run:
                out.append(tuple(run))
            out.append((f,))
            run = []
        else:
            run.append(f)
    if run:
        out.append(tuple(run))
    return out


def _shape(f: Field, sizes: dict[str, int]) -> tuple[int, ...]:
    return tuple(sizes[d] if isinstance(d, str) else d for d in f.dims)


def _count(shape: tuple[int, ...]) -> int:
    count = 1
    for n in shape:
        count *= n
    return count


def _kind(f: Field, shape: tuple[int, ...]) -> str:
    boolean = f.typename == "boolean"
    if not shape:
        return "bool" if boolean else "scalar"
    if len(shape) == 1:
        return "bools" if boolean else "array"
    return "bools2" if boolean else "array2"


def _compile(source: str, name: str, constants: dict):
    """The function `name` defined by `source` (generated below, for one layout)."""
    namespace = dict(constants)
    exec(compile(source, f"<codec {name}>", "exec"), namespace)  # noqa: S102 - our own generated code
    return namespace[name]


class _Layout:
    """One segment's decoder for given array sizes and string-array contents: a struct for the
    whole segment and a generated `apply(msg, values) -> bool` that checks the sizes and name
    blocks against those expected (False: another layout) and sets the fields as lcm-gen does."""

    def __init__(self, fields: tuple[Field, ...], sizes: dict[str, int], names: dict[str, tuple[str, ...]]):
        fmt, checks, lines, constants, i = [">"], [], [], {}, 0
        for f in fields:
            shape = _shape(f, sizes)
            if f.is_string:
                block = string_block(names[f.name])
                constants[f"B_{f.name}"], constants[f"N_{f.name}"] = block, names[f.name]
                fmt.append(f"{len(block)}s")
                checks.append(f"v[{i}] != B_{f.name}")
                lines.append(f"msg.{f.name} = list(N_{f.name})")
                i += 1
                continue
            fmt.append(f"{_count(shape)}{FORMATS[f.typename]}" if shape else FORMATS[f.typename])
            lines.append(f"msg.{f.name} = {_decoded(_kind(f, shape), i, shape)}")
            if f.name in sizes and not shape:
                checks.append(f"v[{i}] != {sizes[f.name]}")
            i += _count(shape) if shape else 1
        self.struct = struct.Struct("".join(fmt))
        test = f"    if {' or '.join(checks)}:\n        return False\n" if checks else ""
        body = "".join(f"    {line}\n" for line in lines)
        self.apply = _compile(f"def apply(msg, v):\n{test}{body}    return True\n", "apply", constants)


def _decoded(kind: str, i: int, shape: tuple[int, ...]) -> str:
    """The expression lcm-gen's decoder gives a field, from the unpacked values v."""
    if kind == "scalar":
        return f"v[{i}]"
    if kind == "bool":
        return f"bool(v[{i}])"
    if kind == "array":
        return f"v[{i}:{i + shape[0]}]"
    if kind == "bools":
        return f"[bool(x) for x in v[{i}:{i + shape[0]}]]"
    n, m = shape[0], shape[1]
    rows = [f"v[{i + k * m}:{i + (k + 1) * m}]" for k in range(n)]
    if kind == "bools2":
        rows = [f"[bool(x) for x in {r}]" for r in rows]
    return "[" + ", ".join(rows) + "]"


def _sequence(value):
    """An array field as a sequence struct packs fast (a numpy array's items are slow to unpack)."""
    return value.tolist() if value.__class__ is np.ndarray else value


def _packer(fields: tuple[Field, ...], sizes: dict[str, int]):
    """A generated `args(msg) -> (values, string block lengths)` for one segment and these sizes:
    the fields in order, arrays cut to their sizes as lcm-gen cuts them, string arrays as blocks."""
    lines = ["a = []", "blocks = []"]
    for f in fields:
        shape = _shape(f, sizes)
        if f.is_string:
            n = shape[0]
            lines += [f"x = msg.{f.name}", f"if len(x) < {n}:", "    raise ValueError('string array shorter than its size')",
                      f"b = string_block(tuple(x[:{n}]))", "a.append(b)", "blocks.append(len(b))"]
        elif not shape:
            lines.append(f"a.append(msg.{f.name})")
        elif len(shape) == 1:
            lines.append(f"a += _sequence(msg.{f.name}[:{shape[0]}])")
        else:
            lines.append(f"x = msg.{f.name}")
            lines += [f"a += _sequence(x[{k}][:{shape[1]}])" for k in range(shape[0])]
    source = "def args(msg):\n" + "".join(f"    {line}\n" for line in lines) + "    return a, tuple(blocks)\n"
    return _compile(source, "args", {"string_block": string_block, "_sequence": _sequence})


class Codec:
    """encode(msg) == msg.encode() and decode(data) == msg_type.decode(data), faster."""

    def __init__(self, msg_type):
        self.msg_type = msg_type
        self.fields = fields_of(msg_type)
        self.fingerprint = msg_type._get_packed_fingerprint()
        self.fast = _supported(self.fields)
        self.segments = _segments(self.fields)
        self.size_fields = {d for f in self.fields for d in f.dims if isinstance(d, str)}
        self.size_names = tuple(sorted(self.size_fields))
        self._decode_layouts: list[_Layout | None] | None = None
        self._encode_cache: dict[tuple, list] = {}

    # --- decoding ---------------------------------------------------------------------------

    def decode(self, data: bytes):
        if self.fast and self._decode_layouts is not None and isinstance(data, (bytes, bytearray, memoryview)):
            try:
                msg = self._decode_known(data)
            except (struct.error, UnicodeDecodeError, IndexError):
                msg = None
            if msg is not None:
                return msg
        msg = self.msg_type.decode(bytes(data) if isinstance(data, (bytearray, memoryview)) else data)
        if self.fast:
            self._learn(msg)
        return msg

    def _learn(self, msg) -> None:
        sizes = {name: getattr(msg, name) for name in self.size_fields}
        names = {f.name: tuple(getattr(msg, f.name)) for f in self.fields if f.is_string and f.dims}
        self._decode_layouts = [None if (len(seg) == 1 and seg[0].is_string and not seg[0].dims)
                                else _Layout(seg, sizes, names) for seg in self.segments]

    def _decode_known(self, data) -> Any:
        if data[:8] != self.fingerprint:
            return None
        msg, offset = self.msg_type.__new__(self.msg_type), 8
        for seg, layout in zip(self.segments, self._decode_layouts):
            if layout is None:
                (length,) = STRING_LENGTH.unpack_from(data, offset)
                end = offset + 4 + length
                if end > len(data) or length == 0:
                    return None
                setattr(msg, seg[0].name, bytes(data[offset + 4:end - 1]).decode("utf-8", "replace"))
                offset = end
                continue
            if not layout.apply(msg, layout.struct.unpack_from(data, offset)):
                return None
            offset += layout.struct.size
        return msg

    # --- encoding ---------------------------------------------------------------------------

    def encode(self, msg) -> bytes:
        """The bytes msg.encode() gives; the generated encoder runs for whatever does not fit
        (its errors, e.g. an array shorter than its size, are then its own)."""
        if not self.fast:
            return msg.encode()
        try:
            return self._encode_known(msg)
        except (struct.error, TypeError, AttributeError, KeyError, ValueError, IndexError):
            return msg.encode()

    def _encode_known(self, msg) -> bytes:
        sizes = tuple(getattr(msg, name) for name in self.size_names)
        packers = self._encode_cache.get(sizes)
        if packers is None:
            packers = self._encode_cache[sizes] = self._packers(dict(zip(self.size_names, sizes)))
        parts = [self.fingerprint]
        for seg, packer in zip(self.segments, packers):
            if packer is None:
                parts.append(encode_string(getattr(msg, seg[0].name)))
                continue
            args, structs = packer
            values, blocks = args(msg)
            st = structs.get(blocks)
            if st is None:
                st = structs[blocks] = _encode_struct(seg, self._sizes_of(sizes), blocks)
            parts.append(st.pack(*values))
        return b"".join(parts)

    def _sizes_of(self, sizes: tuple) -> dict[str, int]:
        return dict(zip(self.size_names, sizes))

    def _packers(self, sizes: dict[str, int]) -> list:
        """Per segment: None for a scalar string, else (its generated args(), structs by block lengths)."""
        return [None if (len(seg) == 1 and seg[0].is_string and not seg[0].dims) else (_packer(seg, sizes), {})
                for seg in self.segments]


def _encode_struct(fields: tuple[Field, ...], sizes: dict[str, int], block_lengths: tuple[int, ...]) -> struct.Struct:
    """The segment's format: string arrays as byte blocks of the given lengths."""
    fmt, blocks = [">"], iter(block_lengths)
    for f in fields:
        shape = _shape(f, sizes)
        if f.is_string:
            fmt.append(f"{next(blocks)}s")
        else:
            fmt.append(f"{_count(shape)}{FORMATS[f.typename]}" if shape else FORMATS[f.typename])
    return struct.Struct("".join(fmt))


@lru_cache(maxsize=None)
def codec_for(msg_type) -> Codec:
    """The process-wide Codec of an lcmtypes class."""
    return Codec(msg_type)
