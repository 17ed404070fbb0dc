"""Every number the app sends is finite: checked at viser's one outgoing door, not at each writer.

A browser cannot take every value Python can: the glTF of a mesh is JSON, where `Infinity` or
`NaN` makes the parser throw and the page goes white, for every new tab, since viser replays the
scene to each one; three.js and uPlot misdraw on non-finite positions and scales, and a float32
buffer turns 1e200 into inf. A diverged learner, an overflowing map or a huge extension can make
such values, so `install()` puts `FiniteOutgoing.finite` where every message viser sends (to any
tab, broadcast or to one client, and any recording) becomes bytes, and looks at each message there:

- numbers (in props, updates, tuples, dicts, numpy arrays) that are NaN, infinite or beyond
  ±`LIMIT` (or beyond the array's float type, e.g. a float16 point cloud) are replaced by 0 (NaN)
  or the nearest of ±`LIMIT`; whole numbers beyond 64 bits (which msgpack cannot encode) likewise;
- uPlot data keep +inf, which there means "no point" (a gap, which uPlot leaves out: a NaN in a
  line it draws as a fall to the bottom; binary, never JSON), and get +inf for the other
  non-finite or too large values;
- a glTF whose JSON holds a non-finite number is replaced by an empty glTF (that mesh is not drawn).

A message that needs nothing is passed on as it is (no copy); one that needs a repair is copied,
so that viser's and the caller's objects stay as they were. `OUTGOING.replaced` counts the
repaired sends; `on_replaced(line)` hears one line per kind of message and element the first
time (the server log), never a traceback. The writers (scene, panel) say in the page what they
cannot show; this is the guarantee behind them.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import struct
import sys
from typing import Callable

import numpy as np
from viser import _messages
from viser.infra import _messages as _wire

LIMIT = 1e30  # |x| of any number sent: well inside float32 (3.4e38), so the client's casts stay finite
INT_LIMIT = 2**63 - 1  # msgpack's whole numbers
_GLB_MAGIC = b"glTF"


def _empty_glb() -> bytes:
    text = json.dumps({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}]}).encode()
    text += b" " * (-len(text) % 4)  # chunks are 4-byte aligned, JSON padded with spaces
    return struct.pack("<4sII", _GLB_MAGIC, 2, 12 + 8 + len(text)) + struct.pack("<I4s", len(text), b"JSON") + text


EMPTY_GLB = _empty_glb()


def glb_is_finite(data: bytes) -> bool:
    """False if `data` is a glTF binary whose JSON chunk holds NaN, ±Infinity or a number beyond a
    double (1e400, which a parser reads as infinity), or does not parse."""
    try:
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            return False
        bad = []

        def number(text: str) -> float:
            x = float(text)
            if not math.isfinite(x):
                bad.append(text)
            return x

        json.loads(bytes(data[20:20 + length]), parse_constant=bad.append, parse_float=number)
        return not bad
    except (struct.error, ValueError, RecursionError):
        return False


class _Repair:
    """One pass over one message: the repaired value, and whether anything changed."""

    def __init__(self, plot_data: bool = False):
        self.count = 0
        self.plot_data = plot_data  # a message of a uPlot element: its "data" are the plot's

    def number(self, x: float, plot: bool):
        if (math.isfinite(x) and abs(x) <= LIMIT) or (plot and x == math.inf):
            return x
        self.count += 1
        if plot:
            return math.inf
        return 0.0 if math.isnan(x) else math.copysign(LIMIT, x)

    def array(self, a: np.ndarray, plot: bool) -> np.ndarray:
        if a.dtype.kind not in "fc" or a.size == 0:
            return a
        limit = min(LIMIT, float(np.finfo(a.dtype).max))
        if a.dtype.kind == "c":  # the app sends none; never let one through unseen
            self.count += 1
            return np.nan_to_num(a.real, nan=0.0, posinf=limit, neginf=-limit).clip(-limit, limit)
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(a) <= limit)  # NaN, ±inf, too large
        if plot:
            bad &= a != np.inf  # +inf is a gap in a plot
        if not bad.any():
            return a
        self.count += 1
        if plot:
            out = a.copy()
            out[bad] = np.inf
            return out
        return np.nan_to_num(a, nan=0.0, posinf=limit, neginf=-limit).clip(-limit, limit)

    def value(self, v, plot: bool = False):
        """`v` with every number finite; the same object if nothing needed a change."""
        if isinstance(v, bool) or v is None or isinstance(v, str):
            return v
        if isinstance(v, float):
            return self.number(v, plot)
        if isinstance(v, int):
            if -INT_LIMIT <= v <= INT_LIMIT:
                return v
            self.count += 1
            return INT_LIMIT if v > 0 else -INT_LIMIT
        if isinstance(v, np.ndarray):
            return self.array(v, plot)
        if isinstance(v, np.generic):
            before = self.count
            fixed = self.value(v.item(), plot)
            return v if self.count == before else fixed
        if isinstance(v, (bytes, bytearray, memoryview)):
            if bytes(v[:4]) == _GLB_MAGIC and not glb_is_finite(v):
                self.count += 1
                return EMPTY_GLB
            return v
        if isinstance(v, (tuple, list)):
            items = [self.value(x, plot) for x in v]
            if all(a is b for a, b in zip(items, v)):
                return v
            return type(v)(items) if isinstance(v, list) else tuple(items)
        if isinstance(v, dict):
            items = {k: self.value(x, plot or (k == "data" and self.plot_data)) for k, x in v.items()}
            return v if all(items[k] is v[k] for k in v) else items
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            fields = vars(v)
            fixed = {k: self.value(x, plot or (k == "data" and self.plot_data)) for k, x in fields.items()}
            changed = {k: x for k, x in fixed.items() if x is not fields[k]}
            if not changed:
                return v
            out = copy.copy(v)
            for k, x in changed.items():
                object.__setattr__(out, k, x)
            return out
        return v


class FiniteOutgoing:
    """Installed once per process in `Message.as_serializable_dict` (see the module's docstring)."""

    def __init__(self):
        self.replaced = 0  # messages sent with a repair (each time one is sent)
        self.on_replaced: Callable[[str], None] = _log
        self._told: set = set()
        self._plots: set[str] = set()  # uuids of uPlot elements

    def _repair(self, message) -> tuple[object, int]:
        repair = _Repair(isinstance(message, _messages.GuiUplotMessage) or (
            isinstance(message, _messages.GuiUpdateMessage) and message.uuid in self._plots))
        out = repair.value(message)
        return out, repair.count

    def needs_repair(self, message) -> int:
        """How many numbers of `message` would be replaced when it is sent."""
        return self._repair(message)[1]

    def finite(self, message):
        """`message` with every number finite (the same object when it already is)."""
        if isinstance(message, _messages.GuiUplotMessage):
            self._plots.add(message.uuid)
        out, count = self._repair(message)
        if count:
            self.replaced += 1
            where = getattr(message, "name", None) or getattr(message, "uuid", "")
            key = (type(message).__name__, where)
            if key not in self._told:
                self._told.add(key)
                self.on_replaced(f"sent finite stand-ins for {count} non-finite or too large number(s) in "
                                 f"{type(message).__name__} {where!r} (the browser cannot take them)")
        return out


def _log(line: str) -> None:
    print(f"vmc app: {line}", file=sys.stderr, flush=True)


OUTGOING = FiniteOutgoing()


def install() -> FiniteOutgoing:
    """Make every message viser serialises from now on (to a browser, or recorded) finite; idempotent.

    viser keeps a scene's and panel's state by updating the props of the messages it has queued,
    in place, and serialises them for each tab as it connects: so the check sits where a message
    becomes bytes (`Message.as_serializable_dict`, the one method every message type inherits),
    not where it is queued."""
    cls = _wire.Message
    original = cls.as_serializable_dict
    if getattr(original, "_vmc_finite", False):
        return OUTGOING

    def as_serializable_dict(self, binary_buffers=None):
        return original(OUTGOING.finite(self), binary_buffers)

    as_serializable_dict._vmc_finite = True
    cls.as_serializable_dict = as_serializable_dict
    return OUTGOING
