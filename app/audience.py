"""Presenter and audience: who may act in the page.

Three modes, chosen on the command line (app/__main__.py):

- open (the default on 127.0.0.1, or `--no-token`): every tab controls, as one person's app does;
- a control token (the default with `--host 0.0.0.0`, or `--token TEXT`): printed at start, as
  Jupyter prints its token. A tab that enters it — in the "Control token" field the page shows to
  watchers, or by opening the printed link, whose websocket path carries it — is a presenter and
  controls; every other tab watches: it sees the run, the plot, the scene and the messages as the
  presenter drives them, moves its own view, fits it and downloads the curve, and that is all;
- view-only (`--view-only`): nobody controls, and there is no token.

The page's panel is one for all tabs (viser's shared GUI), so the controls are disabled for
everyone there, and each presenter's tab is sent the real state of each control (enabled, or
disabled because it would do nothing now: Pause while paused) as messages of its own; `enable`
keeps those up to date. The gizmo that drags the target is shown to presenters only. What a
watcher's tab sends to a control anyway (a raw websocket message, a page edited in the browser) is
refused by the server before viser acts on it (`app/guard.py` asks `addresses_control` and
`may_act`), said to that tab alone, and the tab is sent the value in force again; the panel's
callbacks check `may_act` too. The token is compared in constant time (hmac.compare_digest).
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time

from viser import _messages

TOKEN_PATH = "/control/"  # the websocket path that carries the token: ws://host:port/control/TOKEN
TOKEN_MAX = 200  # characters of a token field's value that are looked at
NOTICE_SECONDS = 3.0  # a watching tab is told it cannot act at most this often


def new_token() -> str:
    """A random control token: 12 URL-safe characters (72 bits)."""
    return secrets.token_urlsafe(9)


def check_token(token: str) -> str:
    """A token given on the command line: 4 to 200 printable characters without spaces or slashes."""
    if not 4 <= len(token) <= TOKEN_MAX or any(c.isspace() or c in "/?#&" or not c.isprintable() for c in token):
        raise ValueError(f"a control token takes 4 to {TOKEN_MAX} characters without spaces, '/', '?', '#' or '&'")
    return token


class Audience:
    """Which tabs may act, and what each presenter's tab is shown of the controls (module docstring)."""

    def __init__(self, server, token: str | None = None, view_only: bool = False):
        if token is not None and view_only:
            raise ValueError("a control token and view-only exclude each other: nobody controls a view-only page")
        self.server, self.token, self.view_only = server, token, bool(view_only)
        self.presenters: set[int] = set()
        self.refused = 0  # messages and callbacks refused because their tab watches
        self._controls: dict[str, object] = {}  # uuid -> GUI handle of every control
        self._gizmos: dict[str, object] = {}  # name -> transform-controls handle
        self._enabled: dict[str, bool] = {}  # uuid -> whether the control can act now
        self._shown: dict[int, dict[str, bool]] = {}  # presenter -> what its tab was last sent
        self._entries: dict[int, tuple] = {}  # watcher -> (its token field, its note)
        self._waiting: set[int] = set()  # tabs that came with the token in their link, until their page is up
        self._told: dict[int, float] = {}  # when each watching tab was last told it cannot act
        self._lock = threading.RLock()
        if self.restricted:
            server.on_client_connect(self._connected)
            server.on_client_disconnect(self._gone)

    @property
    def restricted(self) -> bool:
        """Whether some tabs watch (a token is set) — not so on an open or a view-only page."""
        return self.token is not None

    def may_act(self, client_id) -> bool:
        """Whether the tab `client_id` may change anything (None: Python itself, the push loop or a test)."""
        if self.view_only:
            return False
        if self.token is None or client_id is None:
            return True
        return client_id in self.presenters

    # --- the controls ---------------------------------------------------------------------------

    def register(self, handle):
        """A control of the panel: disabled for everyone in the shared panel unless every tab may act."""
        self._controls[handle._impl.uuid] = handle
        self._enabled[handle._impl.uuid] = True
        if self.view_only or self.restricted:
            handle.disabled = True
        return handle

    def register_gizmo(self, handle):
        """The target's transform controls: drawn for the tabs that may drag them only."""
        self._gizmos[handle.name] = handle
        if self.view_only or self.restricted:
            handle.visible = False
        return handle

    def enable(self, handle, on: bool) -> None:
        """Whether `handle` can act now (Pause only while running, ...): in the shared panel when every
        tab may act, else in each presenter's tab."""
        uuid = handle._impl.uuid
        self._enabled[uuid] = bool(on)
        if not self.restricted:
            handle.disabled = not on or self.view_only
            return
        with self._lock:
            for client_id in tuple(self.presenters):
                self._show(client_id, uuid)

    def _show(self, client_id: int, uuid: str) -> None:
        shown = self._shown.setdefault(client_id, {})
        on = self._enabled[uuid]
        if shown.get(uuid) != on:
            shown[uuid] = on
            self._send(client_id, _messages.GuiUpdateMessage(uuid, {"disabled": not on}))

    def addresses_control(self, message) -> bool:
        """Whether a client's message acts on a control (a GUI update, a button hold, the gizmo)."""
        if isinstance(message, (_messages.GuiUpdateMessage, _messages.GuiButtonHoldMessage)):
            uuid = getattr(message, "uuid", None)
            return isinstance(uuid, str) and uuid in self._controls
        if isinstance(message, (_messages.TransformControlsUpdateMessage, _messages.TransformControlsDragStartMessage,
                                _messages.TransformControlsDragEndMessage)):
            name = getattr(message, "name", None)
            return isinstance(name, str) and name in self._gizmos
        return False

    def refuse(self, client_id, what: str = "") -> None:
        """Tell the watching tab `client_id` (alone, at most every NOTICE_SECONDS) that it cannot act;
        count it."""
        self.refused += 1
        now = time.monotonic()
        if now - self._told.get(client_id, -NOTICE_SECONDS) < NOTICE_SECONDS:
            return  # a storm of refused messages is one notice, not thousands
        self._told[client_id] = now
        client = self.server.get_clients().get(client_id)
        if client is None:
            return
        body = ("This page is view-only: nobody controls it." if self.view_only else
                "The presenter holds the controls; enter the control token above to take part.")
        try:
            client.add_notification(f"This tab watches{': ' + what if what else ''}", body, auto_close_seconds=4.0,
                                    color="yellow")
        except Exception:  # the tab has gone meanwhile
            pass

    # --- tabs coming and going ------------------------------------------------------------------

    def _connected(self, client) -> None:
        connection = self.server._websock_server._live_connections.get(client.client_id)
        path = getattr(getattr(connection, "request", None), "path", "") or ""
        if path.startswith(TOKEN_PATH) and self._matches(path[len(TOKEN_PATH):].split("?")[0]):
            with self._lock:
                self.presenters.add(client.client_id)  # it may act from now on ...
                self._waiting.add(client.client_id)  # ... and is shown so once its page is up (`ready`)
            return
        self._offer_entry(client)

    def ready(self, client) -> None:
        """The tab's page is up (its first view reported): a tab that came with the token is shown
        its controls now, when its panel is there to show them."""
        with self._lock:
            waiting = client.client_id in self._waiting
            self._waiting.discard(client.client_id)
        if waiting:
            self.unlock(client)

    def _offer_entry(self, client) -> None:
        """The "Control token" field and a note, at the top of this tab's panel only."""
        order = getattr(self, "entry_order", None)
        note = client.gui.add_markdown("**This tab watches**: the presenter holds the controls. The control "
                                       "token (printed where the app was started) unlocks them here.", order=order)
        field = client.gui.add_text("Control token", "", hint="The token printed where the app was started: "
                                    "this tab then controls the learner.", order=None if order is None else order + 0.01)
        field.on_update(lambda event, client=client: self._entered(client, event.target.value))
        with self._lock:
            self._entries[client.client_id] = (field, note)

    def _entered(self, client, text) -> None:
        if not isinstance(text, str) or len(text) > TOKEN_MAX:
            return
        if self._matches(text):
            self.unlock(client)
        elif len(text) >= len(self.token):
            entry = self._entries.get(client.client_id)
            if entry is not None:
                entry[1].content = "**This tab watches.** ⚠ That is not the control token."

    def _matches(self, text: str) -> bool:
        return self.token is not None and hmac.compare_digest(text.encode(), self.token.encode())

    def unlock(self, client) -> None:
        """`client`'s tab controls from now on: its entry goes, its controls show their real state."""
        with self._lock:
            self.presenters.add(client.client_id)
            entry = self._entries.pop(client.client_id, None)
            for uuid in self._controls:
                self._show(client.client_id, uuid)
        for name in self._gizmos:
            self._send(client.client_id, _messages.SetSceneNodeVisibilityMessage(name, True))
        if entry is not None:
            for handle in entry:
                handle.remove()
        try:
            client.add_notification("This tab controls", "Every other tab watches what you do.", auto_close_seconds=4.0,
                                    color="green")
        except Exception:
            pass

    def _gone(self, client) -> None:
        with self._lock:
            self.presenters.discard(client.client_id)
            self._shown.pop(client.client_id, None)
            self._entries.pop(client.client_id, None)
            self._waiting.discard(client.client_id)
            self._told.pop(client.client_id, None)

    def _send(self, client_id: int, message) -> None:
        """A message to one tab only (the shared panel and scene stay as they are for the others)."""
        client = self.server.get_clients().get(client_id)
        if client is not None:
            client._websock_connection.queue_message(message)
