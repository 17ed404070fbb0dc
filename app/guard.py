"""What a client sends is checked before viser or the panel acts on it; what the app shows is bounded.

A browser sends GUI values of the right shape, but anything that speaks websocket can send any
value: a 4-element "Move dx, dy, dz", a string for a slider, a list for a checkbox, NaN, a
megabyte of text, a property other than the value (`disabled`). `MessageGuard` sits in front of
viser's own handlers of GUI and transform-control updates and lets through only what the
element could have sent itself: the value, of the element's type and length, finite, within
the slider's (or vector's) range, one of the dropdown's options, text of bounded length. Anything
else is refused in one line (`on_refused`, shown in the status line) and counted; nothing changes,
and the client that sent it is sent the value in force, so that its box shows what the app uses
(a refused 300-character map name once stayed in the box while Save used the name before it).
With a control token (app/audience.py) a tab that watches may send nothing to
a control — a GUI update, a button hold, the gizmo's moves: such a message is refused and said to
that tab alone (`Audience.refuse`), never in the shared status line. Messages the app has no use
for and that would act beyond it are refused for every client: a request to open a public share
tunnel (viser's ShareUrlRequest; the app never shares) and file uploads (the app takes none).
Updates that come faster than `THROTTLE` apart from one client for one element are latest-wins:
the last one is applied when its turn comes, those in between are dropped (a storm of commands
never builds a backlog); a client sending more than `FLOOD` messages a second is disconnected.

A message that viser's own decoder cannot read (text where the target's numbers belong, an
unknown message type, bytes that are not msgpack) once closed that connection with a traceback
in the server log; `decode_or_refuse` puts in its place an `Undecodable`, which the guard refuses
in one line like any other bad value, and the connection stays. So does a text frame ("hello"),
which viser's reader of a connection met with an AssertionError and closed it (1011).

`bounded(text)` cuts any text the page shows.
`bind_problem(host, port)` says in one line why the server could not listen there.
"""

from __future__ import annotations

import asyncio
import inspect
import math
import socket
import sys
import threading
import warnings
from typing import Callable

import msgspec
from viser import _messages

TEXT_MAX = 300  # characters of any one message in the status line
VALUE_TEXT_MAX = 200  # characters a client may put in a text input (a map name needs 128)
FLOOD = 1000  # messages a second from one client before it is disconnected (a browser sends tens)
THROTTLE = 0.02  # s: at most 50 applications a second of one client's updates of one element
GUARDED = (_messages.GuiUpdateMessage, _messages.TransformControlsUpdateMessage)
# What no client may send: the app opens no share tunnel and takes no upload.
NEVER = {_messages.ShareUrlRequest: "a request to open a public share tunnel (this app never shares)",
         _messages.ShareUrlDisconnect: "a request about a share tunnel (this app never shares)",
         _messages.FileTransferStartUpload: "a file upload (this app takes none)"}


def bounded(text: str, limit: int = TEXT_MAX) -> str:
    """`text` on one line and at most `limit` characters (a hostile name may be megabytes long)."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


class Undecodable:
    """What a client sent that viser's decoder could not read: handled by no one but the guard."""

    def __init__(self, raw: bytes, exc: BaseException | str):
        try:
            kind = msgspec.msgpack.decode(raw).get("type")
        except Exception:
            kind = None
        what = f"a {bounded(str(kind), 60)}" if isinstance(kind, str) else "a message"
        detail = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        if isinstance(exc, KeyError) and isinstance(kind, str):
            detail = "no such message type"
        self.reason = bounded(f"{what} that does not decode ({detail})", 200)


def decode_or_refuse() -> None:
    """viser's decoder of incoming messages returns an `Undecodable` instead of raising (which
    ended the connection with a traceback); installed once per process, idempotent."""
    cls = _messages.Message
    if getattr(cls.deserialize, "_vmc_guarded", False):
        return
    original = cls.deserialize.__func__

    def deserialize(klass, message: bytes):
        # viser warns (two lines on stderr) and passes on a value of the wrong shape, e.g. text for
        # the target's position: that is refused here in the guard's one line instead. (The
        # warnings filter is process-wide for these microseconds; only viser's own kind is kept.)
        try:
            with warnings.catch_warnings(record=True) as heard:
                warnings.simplefilter("always")
                decoded = original(klass, message)
        except Exception as exc:
            return Undecodable(message, exc)
        mismatch = [w for w in heard if "does not match annotation" in str(w.message)]
        for w in heard:
            if w not in mismatch:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return Undecodable(message, str(mismatch[0].message).replace("typing.", "")) if mismatch else decoded

    deserialize._vmc_guarded = True
    cls.deserialize = classmethod(deserialize)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def value_problem(impl, value) -> str | None:
    """Why `value` is not one the GUI element (viser's handle state `impl`) could send; None if it is."""
    current = impl.value
    props = getattr(impl, "props", impl)  # viser keeps label, min, max, options in the props
    label = getattr(props, "label", "?")
    if isinstance(current, bool):  # checkboxes; buttons send True
        return None if isinstance(value, bool) else f"{label!r} takes true or false, got {_shown(value)}"
    if isinstance(current, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(current):
            return f"{label!r} takes {len(current)} numbers, got {_shown(value)}"
        if not all(_is_number(v) for v in value):
            return f"{label!r} takes {len(current)} finite numbers, got {_shown(value)}"
        low, high = getattr(props, "min", None), getattr(props, "max", None)
        if any((lo is not None and v < lo) or (hi is not None and v > hi)
               for v, lo, hi in zip(value, low or (None,) * len(value), high or (None,) * len(value))):
            return f"{label!r} takes numbers in [{_range(low)}, {_range(high)}], got {_shown(value)}"
        return None
    if isinstance(current, (int, float)):
        if not _is_number(value):
            return f"{label!r} takes a finite number, got {_shown(value)}"
        low, high = getattr(props, "min", None), getattr(props, "max", None)
        if (low is not None and value < low) or (high is not None and value > high):
            if low is not None and high is not None:
                return f"{label!r} takes a number in [{low}, {high}], got {_shown(value)}"
            bound = f"of at least {low:g}" if low is not None else f"of at most {high:g}"
            return f"{label!r} takes a number {bound}, got {_shown(value)}"
        return None
    if isinstance(current, str):
        if not isinstance(value, str):
            return f"{label!r} takes text, got {_shown(value)}"
        options = getattr(props, "options", None)
        if options is not None and value not in options:
            return f"{label!r} takes one of its {len(options)} choices, got {_shown(value)}"
        if len(value) > VALUE_TEXT_MAX:
            return f"{label!r} takes at most {VALUE_TEXT_MAX} characters, got {len(value)}"
        return None
    return None  # an element of a kind the panel does not use: viser's own handling


def _shown(value) -> str:
    return bounded(repr(value), 40)


def _range(ends) -> str:
    """A vector's lower or upper ends, "(-0.7, -0.7, -0.7)", or "none" without them."""
    return "none" if ends is None else "(" + ", ".join(f"{v:g}" for v in ends) + ")"


class MessageGuard:
    """Checks GUI and transform-control updates from clients before viser's handlers run.

    `refused` and `accepted` count the messages; `on_refused(line)` hears every refusal."""

    def __init__(self, server, on_refused: Callable[[str], None] = lambda line: None, audience=None):
        """`audience` (app.audience.Audience): which tabs may act on the controls (None: all)."""
        self.server = server
        self.on_refused = on_refused
        self.audience = audience
        self.refused = 0
        self.accepted = 0
        self.dropped = 0  # updates replaced by a later one of the same client and element
        self.disconnected = 0  # clients cut off for flooding
        self._last, self._waiting, self._window, self._cut = {}, {}, {}, set()
        # viser hands every incoming message to the server's handlers and to the client's own
        # (per-connection) ones: both entry points are wrapped, the server's one counts and tells.
        decode_or_refuse()
        ws = server._websock_server
        ws._handle_incoming_message = self._wrap(ws._handle_incoming_message, tell=True)
        ws.on_client_connect(self._guard_client)

    def _guard_client(self, connection) -> None:
        connection._handle_incoming_message = self._wrap(connection._handle_incoming_message, tell=False)
        raw = self.server._websock_server._live_connections.get(connection.client_id)
        if raw is not None:  # (set before this callback; viser starts reading after it)
            raw.recv = self._binary_only(raw.recv, connection.client_id)

    def _binary_only(self, recv, client_id):
        """The connection's `recv`, refusing text frames (viser reads binary msgpack only)."""
        async def recv_binary(*args, **kwargs):
            while True:
                frame = await recv(*args, **kwargs)
                if not isinstance(frame, str):
                    return frame
                if not self._flooding(client_id):
                    self._refuse(client_id, f"a text frame ({len(frame)} characters; viser reads binary frames only)")
        return recv_binary

    def _refuse(self, client_id, reason: str) -> None:
        """A message refused before viser could read it: one line in the log and in the page."""
        line = f"refused a client's input: {reason}"
        print(f"vmc app: client {client_id}: {bounded(line)}", file=sys.stderr, flush=True)
        self.refused += 1
        self.on_refused(line)

    def _wrap(self, handle, tell: bool):
        async def guarded(client_id, message) -> None:
            if tell and self._flooding(client_id):
                return
            if client_id in self._cut:
                return
            if isinstance(message, Undecodable):
                if tell:  # once a traceback in the server log: one line there, and in the page
                    self._refuse(client_id, message.reason)
                return
            if type(message) in NEVER:
                if tell:
                    self.refused += 1
                    print(f"vmc app: client {client_id}: refused {NEVER[type(message)]}", file=sys.stderr, flush=True)
                return
            audience = self.audience
            if audience is not None and audience.addresses_control(message) and not audience.may_act(client_id):
                if tell:  # a watching tab: said to it alone, and its field shows the value in force
                    self.refused += 1
                    audience.refuse(client_id)
                    self._resend(client_id, message)
                return
            if isinstance(message, GUARDED):
                try:
                    problem = self.problem(message)
                except Exception as exc:  # so malformed that looking at it fails: refused too
                    problem = f"a malformed message ({type(exc).__name__})"
                if tell:
                    if problem is None:
                        self.accepted += 1
                    else:
                        self.refused += 1
                        self.on_refused(f"refused a client's input: {problem}")
                        self._resend(client_id, message)
                if problem is not None:
                    return
                if tell and self._throttled(client_id, message, handle):
                    return
            await _call(handle, client_id, message)
        return guarded

    def _resend(self, client_id, message) -> None:
        """Send client `client_id` the value in force of the element its refused message addressed
        (a GUI input's value, the gizmo's pose): its page shows what applies, not what it sent."""
        try:
            client = self.server.get_clients().get(client_id)
            if client is None:
                return
            send = client._websock_connection.queue_message
            if isinstance(message, _messages.GuiUpdateMessage):
                handle = self.server.gui._gui_input_handle_from_uuid.get(message.uuid)
                if handle is not None and not handle._impl.is_button:
                    send(_messages.GuiUpdateMessage(message.uuid, {"value": handle._impl.value}))
            elif isinstance(message, _messages.TransformControlsUpdateMessage):
                handle = self.server.scene._handle_from_transform_controls_name.get(message.name)
                if handle is not None:
                    send(_messages.SetPositionMessage(message.name, tuple(float(v) for v in handle.position)))
                    send(_messages.SetOrientationMessage(message.name, tuple(float(v) for v in handle.wxyz)))
        except Exception:  # a malformed message names nothing to resend; the tab may have gone
            pass

    def _flooding(self, client_id) -> bool:
        """True once a client has sent more than `FLOOD` messages in a second (a browser sends tens):
        it is disconnected, and what it had queued is never handled (no backlog after a storm)."""
        if client_id in self._cut:
            return True
        now = asyncio.get_running_loop().time()
        start, count = self._window.get(client_id, (now, 0))
        if now - start >= 1.0:
            start, count = now, 0
        self._window[client_id] = (start, count + 1)
        if count + 1 <= FLOOD:
            return False
        self._cut.add(client_id)
        self.disconnected += 1
        self.on_refused(f"refused a client's input: more than {FLOOD} messages a second; disconnected it")
        connection = self.server._websock_server._live_connections.get(client_id)
        if connection is not None:
            asyncio.get_running_loop().create_task(connection.close(1008, "too many messages"))
        return True

    def _throttled(self, client_id, message, handle) -> bool:
        """Latest wins per (client, element): an update that comes within `THROTTLE` s of the last
        one applied waits, replacing any that waits already, and is applied when that time is up.
        So a client sending thousands of values a second costs `1 / THROTTLE` applications."""
        key = (client_id, getattr(message, "uuid", None) or getattr(message, "name", None))
        loop = asyncio.get_running_loop()
        now = loop.time()
        last = self._last.get(key)
        if last is None or now - last >= THROTTLE:
            self._last[key] = now
            return False
        if key in self._waiting:
            self.dropped += 1
        else:
            loop.call_later(THROTTLE - (now - last), lambda: loop.create_task(self._flush(key, handle)))
        self._waiting[key] = (client_id, message)
        return True

    async def _flush(self, key, handle) -> None:
        waiting = self._waiting.pop(key, None)
        if waiting is not None:
            self._last[key] = asyncio.get_running_loop().time()
            await _call(handle, *waiting)

    def problem(self, message) -> str | None:
        """Why `message` is refused, or None."""
        if isinstance(message, _messages.GuiUpdateMessage):
            if not isinstance(message.uuid, str) or not isinstance(message.updates, dict):
                return "a GUI update without an element id and a table of values"
            handle = self.server.gui._gui_input_handle_from_uuid.get(message.uuid)
            if handle is None:
                return None  # an element that is gone: viser ignores it
            if set(message.updates) != {"value"}:
                return f"a client may change only an element's value, not {_shown(sorted(map(str, message.updates)))}"
            return value_problem(handle._impl, message.updates["value"])
        if isinstance(message, _messages.TransformControlsUpdateMessage):
            if not isinstance(message.name, str):
                return "a transform update without a name"
            for field, n in (("wxyz", 4), ("position", 3)):
                value = getattr(message, field, None)
                if not isinstance(value, (list, tuple)) or len(value) != n or not all(_is_number(v) for v in value):
                    return f"the target's {field} takes {n} finite numbers, got {_shown(value)}"
        return None


async def _call(handle, client_id, message) -> None:
    result = handle(client_id, message)
    if inspect.isawaitable(result):
        await result


class LatestWins:
    """`callback(event)` that never piles up: while one call runs, the events that arrive wait as one,
    the latest (a storm of clicks or slider moves from many clients costs one call after another,
    not a backlog of thousands; viser runs plain callbacks on a thread pool, so they would queue)."""

    def __init__(self, callback: Callable):
        self.callback = callback
        self.dropped = 0  # events replaced by a later one before they ran
        self._lock = threading.Lock()
        self._running = False
        self._pending = None

    def __call__(self, event):
        if getattr(event, "client_id", None) is None:
            # Set from Python (the push loop showing a value, a test): run now, as viser does;
            # deferring it would run it after the caller's own bookkeeping (e.g. the panel's `syncing`).
            return self.callback(event)
        with self._lock:
            if self._running:
                self.dropped += self._pending is not None
                self._pending = (event,)
                return None
            self._running = True
        try:
            while True:
                result = self.callback(event)
                with self._lock:
                    if self._pending is None:
                        self._running = False
                        return result
                    (event,), self._pending = self._pending, None
        except BaseException:
            with self._lock:
                self._running, self._pending = False, None
            raise


def bind_problem(host: str, port: int) -> str | None:
    """None if a server can listen on (host, port) (a busy port is fine: viser moves up); else why not."""
    try:
        infos = socket.getaddrinfo(host, port or None, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, OSError) as exc:
        return f"--host {host}: not an address of this machine ({getattr(exc, 'strerror', None) or exc})"
    family, kind, proto, _, address = infos[0]
    try:
        with socket.socket(family, kind, proto) as probe:
            probe.bind((address[0], 0) + tuple(address[2:]))
    except OSError as exc:
        return f"--host {host}: cannot listen there ({exc.strerror or exc})"
    return None
