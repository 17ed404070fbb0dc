"""What the web server logs about connections it could not handle: one line each, no traceback.

viser serves the page and the websocket through the `websockets` library, which logs a
connection it cannot handle as an error with the whole chain of exceptions: a bare TCP connect
and close, a request line that is not HTTP, a 100 kB header ("opening handshake failed", three
chained tracebacks each), or a failure in viser's own handler of an open connection ("connection
handler failed"). None of them concerns any other client, and the app goes on; `install` puts a
filter on that logger which writes each as one line on stderr instead,

    vmc app: refused a connection from 127.0.0.1:50412: did not receive a valid HTTP request (line too long; ...)

(viser's own filter, which drops "opening handshake failed" once a page has been served and shows
it until then, never sees them). Other records of the logger pass as they are.
"""

from __future__ import annotations

import logging
import sys

from .guard import bounded

LOGGER = "websockets.server"  # the logger of websockets' servers (and of each connection's adapter)
WHAT = {"opening handshake failed": "refused a connection", "connection handler failed": "closed a connection"}


def _peer(record: logging.LogRecord) -> str:
    """The client's address, 'from 127.0.0.1:50412', or '' when the record does not name it."""
    try:
        host, port = record.websocket.remote_address[:2]
        return f" from {host}:{port}"
    except Exception:
        return ""


def one_line(record: logging.LogRecord) -> str:
    """The record as one line: what happened, to whom, and the chain of exceptions' messages."""
    exc = record.exc_info[1] if record.exc_info else None
    reasons = []
    while exc is not None and len(reasons) < 8:
        reasons.append(str(exc).strip() or type(exc).__name__)
        exc = exc.__cause__ if exc.__cause__ is not None or exc.__suppress_context__ else exc.__context__
    detail = reasons[0] if reasons else record.getMessage()
    if len(reasons) > 1:
        detail += f" ({'; '.join(reasons[1:])})"
    detail = "".join(c if c.isprintable() else repr(c)[1:-1] for c in detail)  # a hostile request's bytes
    return bounded(f"vmc app: {WHAT.get(record.getMessage(), record.getMessage())}{_peer(record)}: {detail}")


class OneLine(logging.Filter):
    """Writes a failed connection as one line on stderr (`one_line`) in place of the record."""

    def __init__(self, stream=None):
        super().__init__()
        self.stream = stream
        self.count = 0  # connections said so

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() not in WHAT:
            return True
        print(one_line(record), file=self.stream or sys.stderr, flush=True)
        self.count += 1  # (after the line: whoever waits for the count finds the line written)
        return False


def install() -> OneLine:
    """The filter on the server's logger, once per process (it comes before viser's own)."""
    logger = logging.getLogger(LOGGER)
    for existing in logger.filters:
        if isinstance(existing, OneLine):
            return existing
    line = OneLine()
    logger.filters.insert(0, line)
    return line
