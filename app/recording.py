"""A recording anyone can replay: the 3-D scene as it moved, in viser's own format.

`Recording` takes viser's scene serializer (`ViserServer.get_scene_serializer`: the scene as it is
now, then every scene message sent), and the push loop calls `frame()` before each frame it draws,
which advances the recording's clock by the time since the last frame (gaps of more than
`MAX_GAP` s, a paused app, shrink to that). `finish()` gives the bytes of a `.viser` file (msgpack
and zstd, viser's player format) or, for a name ending in .html, a standalone page with viser's
client and the recording inside (`StateSerializer.as_html`): it plays in a browser with no Python
running — the arm, the lattice on both image planes, the target, with a time slider and a play
button. Only the scene is recorded, not the panel (viser's format holds no GUI); while recording,
the scene shows a caption with the step and the errors, so the replay says where the run was.

To put a recording on a web page: `viser-build-client --out-dir site/` writes viser's client (one
index.html); put the .viser file beside it and open `site/index.html?playbackPath=run.viser` from
any static web server (`python -m http.server -d site`), or embed that URL in an <iframe>. A
.html recording is that page already, in one file.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

MAX_GAP = 0.5  # s: a longer pause between frames (nothing moved) plays back this long


def recording_format(path: str | Path) -> str:
    """"html" for a name ending in .html/.htm, else "viser"."""
    return "html" if Path(path).suffix.lower() in (".html", ".htm") else "viser"


class Recording:
    """One recording, from `start` until `finish`; thread-safe (the push loop and a button)."""

    def __init__(self, server, kind: str = "viser"):
        if kind not in ("viser", "html"):
            raise ValueError(f"a recording is .viser or .html, got {kind!r}")
        self.kind = kind
        self._lock = threading.Lock()
        self._serializer = server.get_scene_serializer()
        self._started = self._last = time.monotonic()
        self.seconds = 0.0  # of replay so far
        self.frames = 0

    def frame(self) -> None:
        """A frame is about to be drawn: what follows plays back after the time since the last one."""
        with self._lock:
            if self._serializer is None:
                return
            now = time.monotonic()
            gap = min(MAX_GAP, now - self._last) if self.frames else 0.0
            self._serializer.insert_sleep(gap)
            self._last, self.seconds, self.frames = now, self.seconds + gap, self.frames + 1

    def finish(self) -> bytes:
        """The recording's bytes (.viser, or a standalone .html page); it records no more."""
        with self._lock:
            serializer, self._serializer = self._serializer, None
        if serializer is None:
            raise RuntimeError("this recording is finished already")
        serializer.insert_sleep(0.5)  # the last frame stays in sight for a moment
        if self.kind == "html":
            return serializer.as_html().encode()
        return serializer.serialize()

    @property
    def finished(self) -> bool:
        return self._serializer is None


class Recorder:
    """The app's recording, if any: started by the Record button or `--record FILE`, and where it
    goes when it ends (FILE, or the browser tab that stopped it)."""

    def __init__(self, server, path: str | Path | None = None):
        self.server = server
        self.path = None if path is None else Path(path)
        self.recording: Recording | None = None
        self._lock = threading.Lock()
        if self.path is not None:
            self.start(recording_format(self.path))

    @property
    def active(self) -> bool:
        return self.recording is not None

    def start(self, kind: str = "viser") -> Recording:
        with self._lock:
            if self.recording is None:
                self.recording = Recording(self.server, kind)
            return self.recording

    def frame(self) -> None:
        recording = self.recording
        if recording is not None:
            recording.frame()

    def stop(self) -> tuple[Recording, bytes, Path | None] | None:
        """End the recording: (it, its bytes, the file written — `--record FILE` — or None), or None
        if nothing was recording. The file is written here; the caller hands the bytes on otherwise."""
        with self._lock:
            recording, self.recording = self.recording, None
        if recording is None:
            return None
        data = recording.finish()
        written = None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_bytes(data)
            written, self.path = self.path, None  # a later recording goes to the browser
        return recording, data, written
