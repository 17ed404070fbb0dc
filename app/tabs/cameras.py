"""The Cameras tab: the view, what the two cameras see, a camera moved without telling the learner,
and a recording of the scene.

"Fit the view" frames this tab's own view on the arm, the work space and both cameras (every tab
may: it changes no one else's); the camera pictures (`app.picture.camera_picture`: the lattice as
each camera sees it, Figs. 11.5 and 11.6 by checkbox), large enough to fill a wide panel and sharp
when enlarged (⤢ on hover); the scene's shadows; the "Nudge camera 2" folder: a move and a turn,
then Restore cameras; and "Record the scene" (app/recording.py): a replay of the 3-D scene as it
moves, sent to this tab's browser as a .viser file, or a standalone .html page, when it stops.
"""

from __future__ import annotations

import time

import numpy as np
import viser

from vmc.world.world import NUDGE_MAX_DEG

from ..guard import LatestWins
from ..picture import camera_picture, picture_size
from ..words import duration_text

PICTURE_PERIOD = 0.5  # s between panel picture updates (the 3-D views update at the push rate; the
# pictures cost some milliseconds each time, so 2 Hz keeps the app under a fifth of a core)
NUDGE_START = ((0.02, 0.0, 0.0), (2.0, 0.0))  # (dx, dy, dz), (yaw°, pitch°)
RECORD_FORMATS = {".viser (viser's player)": "viser", "standalone .html page": "html"}


class CamerasTab:
    """The view's fit, the camera pictures and what they draw, the shadows, the camera nudge, and
    the recording."""

    def __init__(self, panel, gui, shadows: bool):
        self.panel = panel
        self._picture_time = 0.0
        self._picture_key = None
        c = panel.control
        self.fit_button = panel.viewer_control(gui.add_button(
            "Fit the view", icon=viser.Icon.FOCUS_CENTERED,
            hint="Frame this tab's view on the arm, the work space and both cameras with their image planes "
                 "(your view only)."))
        self.fit_button.on_click(LatestWins(lambda e: panel.fit_view(e.client)))
        self.show_crosses = c(gui.add_checkbox(
            "θ_r crosses + error lines", False,
            hint="Fig. 11.5: a cross where each camera sees the end effector at a node's joint angles θ_r, "
                 "and a line from it to the node: short lines mean θ_r reaches the node's spot."))
        self.show_tripods = c(gui.add_checkbox(
            "Jacobian tripods", False,
            hint="Fig. 11.6: small test moves along the box's x (red), y (green) and z (blue) edges made with "
                 "each node's Jacobian A_r; right-angled tripods mean A_r is learned."))
        self.shadows = c(gui.add_checkbox(
            "Shadows", bool(shadows), hint="Shadows in the 3-D scene. Without a GPU (software WebGL) "
            "a browser without a GPU draws 1.7 times as many frames per second without them (docs/speed.md)."))
        self._set_shadows(bool(shadows))
        panel.on_update(self.shadows, lambda e: self._set_shadows(e.target.value))
        gui.add_markdown("Each camera's view of the lattice (hover a picture, then ⤢ to enlarge it):")
        self.pictures = [gui.add_image(np.zeros(picture_size(f)[::-1] + (3,), np.uint8), label=f"camera {i + 1}",
                                       format="jpeg", jpeg_quality=85)
                         for i, f in enumerate(panel.frames)]
        shift, turn = NUDGE_START
        # A nudge moves a camera by at most the work space's size and turns it by at most
        # NUDGE_MAX_DEG (World.shift_camera): values beyond are refused as they are typed (app/guard.py).
        self._reach = panel.session.snapshot().workspace.length
        with gui.add_folder("Nudge camera 2"):
            self.nudge_shift = c(gui.add_vector3(
                "Move dx, dy, dz", shift, min=(-self._reach,) * 3, max=(self._reach,) * 3, step=0.005,
                hint="How far a nudge moves camera 2, in length units (at most the work space's size)."))
            self.nudge_turn = c(gui.add_vector2(
                "Turn yaw°, pitch°", turn, min=(-NUDGE_MAX_DEG,) * 2, max=(NUDGE_MAX_DEG,) * 2, step=0.5,
                hint=f"How far a nudge turns camera 2, in degrees (at most {NUDGE_MAX_DEG:g})."))
            self.nudge_button = c(gui.add_button(
                "Nudge camera 2", icon=viser.Icon.CAMERA,
                hint="Move camera 2 without telling the learner: its error rises and it re-learns. "
                     "The old pose stays drawn faintly."))
            self.restore_cameras_button = c(gui.add_button(
                "Restore cameras", icon=viser.Icon.CAMERA_OFF, hint="Put the cameras back where they were."))
        with gui.add_folder("Record the scene"):
            self.record_format = c(gui.add_dropdown(
                "Recording as", tuple(RECORD_FORMATS), hint="A .viser file plays in viser's client from any web "
                "server (docs/app.md); a standalone .html page opens by itself, the player inside."))
            self.record_button = c(gui.add_button(
                "Record", icon=viser.Icon.PLAYER_RECORD,
                hint="Record the 3-D scene as it moves (the arm, the lattice on both image planes, the target) "
                     "until Stop; the replay plays in a browser with no Python running, with a time slider."))
            self.record_text = gui.add_markdown("")
        panel.on_click(self.nudge_button, lambda _: self.nudge())
        panel.on_click(self.restore_cameras_button, lambda _: panel.do(panel.session.restore_cameras))
        panel.on_click(self.record_button, lambda e: self.toggle_recording(getattr(e, "client", None)))

    def _set_shadows(self, on: bool) -> None:
        self.panel.server.scene.configure_default_lights(True, cast_shadow=bool(on))

    def nudge(self):
        """Move camera 2 by the panel's (dx, dy, dz) and turn it by (yaw°, pitch°)."""
        values = tuple(self.nudge_shift.value) + tuple(self.nudge_turn.value)
        return self.panel.do(self.panel.session.shift_camera, 1, *values)

    def toggle_recording(self, client=None):
        """Record, or stop and hand the recording on: to `--record FILE`, else to `client`'s browser."""
        recorder = self.panel.recorder
        if not recorder.active:
            recorder.start(RECORD_FORMATS.get(self.record_format.value, "viser"))
            self.panel.say("recording the scene: Stop (Cameras tab) ends it")
            return None
        stopped = recorder.stop()
        if stopped is None:
            return None
        recording, data, written = stopped
        size = f"{len(data) / 1e6:.1f} MB"
        snap = self.panel.session.snapshot()
        name = f"vmc-{snap.robot}-seed{snap.seed}-step{snap.t}.{recording.kind}".replace(" ", "-")
        if written is not None:
            self.panel.say(f"recording of {duration_text(recording.seconds)} written to {written.name} ({size})")
        elif client is not None:
            client.send_file_download(name, data, save_immediately=True)
            self.panel.say(f"recording of {duration_text(recording.seconds)} sent to your browser as {name} ({size})")
        return data

    def show(self, snap) -> None:
        self.panel.enable(self.restore_cameras_button, snap.cameras_moved)
        if snap.workspace.length != self._reach:  # another robot's scene: its own size
            self._reach = snap.workspace.length
            self.nudge_shift.min, self.nudge_shift.max = (-self._reach,) * 3, (self._reach,) * 3
        recorder = self.panel.recorder
        recording = recorder.recording
        label = "Stop recording" if recording is not None else "Record"
        if self.record_button.label != label:
            self.record_button.label = label
        where = f" (to {recorder.path.name})" if recorder.path is not None else ""
        text = (f"● recording{where}: {duration_text(recording.seconds)} so far, {recording.frames} frames"
                if recording is not None else "Not recording.")
        if self.record_text.content != text:
            self.record_text.content = text

    def show_pictures(self, snap, drawings) -> None:
        """Redraw the camera pictures when what they show changed, at most every PICTURE_PERIOD."""
        frames = self.panel.frames
        key = (snap.t, snap.generation, snap.arm_version, self.show_crosses.value, self.show_tripods.value,
               None if snap.reach is None else tuple(snap.reach.target), snap.cameras, frames)
        now = time.monotonic()
        if key != self._picture_key and now - self._picture_time >= PICTURE_PERIOD:
            self._picture_key, self._picture_time = key, now
            for i, (handle, drawing, frame) in enumerate(zip(self.pictures, drawings, frames)):
                handle.label, handle.image = camera_picture(i, snap, drawing, frame)
