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
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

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


class _Layout:
    """One segment's struct for given array sizes and string-array contents."""

    def __init__(self, fields: tuple[Field, ...], sizes: dict[str, int], names: dict[str, tuple[str, ...]]):
        fmt, plan, checks, index = [">"], [], [], 0
        for f in fields:
            shape = _shape(f, sizes)
            if f.is_string:
                block = string_block(names[f.name])
                fmt.append(f"{len(block)}s")
                plan.append((f.name, "strings", index, names[f.name]))
                checks.append((index, block))
                index += 1
                continue
            count = 1
            for n in shape:
                count *= n
            fmt.append(f"{count}{FORMATS[f.typename]}" if count != 1 or shape else FORMATS[f.typename])
            plan.append((f.name, _kind(f, shape), index, shape))
            if f.name in sizes and not shape:
                checks.append((index, sizes[f.name]))
            index += count
        self.struct = struct.Struct("".join(fmt))
        self.plan, self.checks = tuple(plan), tuple(checks)


def _kind(f: Field, shape: tuple[int, ...]) -> str:
    boolean = f.typename == "boolean"
    if not shape:
        return "bool" if boolean else "scalar"
    if len(shape) == 1:
        return "bools" if boolean else "array"
    return "bools2" if boolean else "array2"


def _assign(msg, plan, values) -> None:
    for name, kind, i, extra in plan:
        if kind == "scalar":
            value = values[i]
        elif kind == "array":
            value = values[i:i + extra[0]]
        elif kind == "strings":
            value = list(extra)
        elif kind == "bool":
            value = bool(values[i])
        elif kind == "bools":
            value = [bool(x) for x in values[i:i + extra[0]]]
        else:
            n, m = extra[0], extra[1]
            rows = [values[i + k * m:i + (k + 1) * m] for k in range(n)]
            value = [[bool(x) for x in r] for r in rows] if kind == "bools2" else rows
        setattr(msg, name, value)


class Codec:
    """encode(msg) == msg.encode() and decode(data) == msg_type.decode(data), faster."""

    def __init__(self, msg_type):
        self.msg_type = msg_type
        self.fields = fields_of(msg_type)
        self.fingerprint = msg_type._get_packed_fingerprint()
        self.fast = _supported(self.fields)
        self.segments = _segments(self.fields)
        self.size_fields = {d for f in self.fields for d in f.dims if isinstance(d, str)}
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
            values = layout.struct.unpack_from(data, offset)
            if any(values[i] != expected for i, expected in layout.checks):
                return None
            _assign(msg, layout.plan, values)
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
        sizes = tuple(getattr(msg, name) for name in sorted(self.size_fields))
        layouts = self._encode_cache.get(sizes)
        if layouts is None:
            layouts = self._encode_cache[sizes] = self._encode_layouts(dict(zip(sorted(self.size_fields), sizes)))
        parts = [self.fingerprint]
        for seg, packer in zip(self.segments, layouts):
            if packer is None:
                parts.append(encode_string(getattr(msg, seg[0].name)))
                continue
            fmt_cache, specs = packer
            args, blocks = [], []
            for name, kind, shape, _code in specs:
                value = getattr(msg, name)
                if kind == "strings":
                    block = string_block(tuple(value[:shape[0]]))
                    if len(value) < shape[0]:
                        raise ValueError("string array shorter than its size")
                    args.append(block)
                    blocks.append(len(block))
                elif kind in ("scalar", "bool"):
                    args.append(value)
                elif len(shape) == 1:
                    args.extend(value[:shape[0]])
                else:
                    for k in range(shape[0]):
                        args.extend(value[k][:shape[1]])
            key = tuple(blocks)
            st = fmt_cache.get(key)
            if st is None:
                st = fmt_cache[key] = _encode_struct(specs, iter(blocks))
            parts.append(st.pack(*args))
        return b"".join(parts)

    def _encode_layouts(self, sizes: dict[str, int]) -> list:
        """Per segment: None for a scalar string, else (struct cache by string-block lengths, specs)."""
        layouts = []
        for seg in self.segments:
            if len(seg) == 1 and seg[0].is_string and not seg[0].dims:
                layouts.append(None)
                continue
            specs = tuple((f.name, "strings" if f.is_string else _kind(f, _shape(f, sizes)), _shape(f, sizes),
                           "" if f.is_string else FORMATS[f.typename]) for f in seg)
            layouts.append(({}, specs))
        return layouts


def _encode_struct(specs, block_lengths) -> struct.Struct:
    """The segment's format: string arrays as byte blocks of the given lengths."""
    fmt = [">"]
    for _name, kind, shape, code in specs:
        if kind == "strings":
            fmt.append(f"{next(block_lengths)}s")
            continue
        count = 1
        for n in shape:
            count *= n
        fmt.append(f"{count}{code}" if shape else code)
    return struct.Struct("".join(fmt))


@lru_cache(maxsize=None)
def codec_for(msg_type) -> Codec:
    """The process-wide Codec of an lcmtypes class."""
    return Codec(msg_type)
