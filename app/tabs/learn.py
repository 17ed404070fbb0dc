"""The Learn tab: what a first visit needs, fitting a 1400×850 window without scrolling.

Run, Pause, Step and the speed (the demo pace at first, the book's 10 000 steps in about a minute;
"max" one click away at the slider's right end); the live error plot and the curve's download
(CSV, PNG); "Reproduce the book" (Fig. 11.7 live, at the chosen speed); Extend and Restore the last
segment; the robot, the seed and Reset. The robot and seed inputs and the speed slider show the
session's values again when they change elsewhere (`Panel._sync_inputs`).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from .. import error_plot
from ..guard import LatestWins
from ..commands.run import DEMO_LOG_SPEED
from ..curve_files import curve_csv, curve_png, file_stem

SPEED_MAX = 4.0  # the speed slider is log10(steps/s); its top end means "as fast as it goes"
PLOT_ASPECT = 1.85  # width / height of the plot: 220 px high in a 430 px panel, more in a wider one
DOWNLOADS = ("curve.csv", "plot.png")  # the curve's table, the plot's picture


def speed_from_slider(value: float) -> float | None:
    """Steps per second for a slider value; None (as fast as it goes) at the top."""
    return None if value >= SPEED_MAX else float(10.0 ** value)


def slider_from_speed(speed: float | None) -> float:
    """The slider value that shows `speed` steps per second (None: as fast as it goes)."""
    return SPEED_MAX if speed is None else min(SPEED_MAX, max(0.0, math.log10(speed)))


class LearnTab:
    """Training: its buttons, speed, plot, the arm change, and a new network (robot, seed, Reset)."""

    def __init__(self, panel, gui):
        self.panel = panel
        s, c = panel.session, panel.control
        snap = s.snapshot()
        self._plot_props = None
        self.run_button = c(gui.add_button(
            "Run", icon=viser.Icon.PLAYER_PLAY,
            hint="Train until t_max (the end of the schedules), then pause. At or past t_max, Run keeps "
                 "going until Pause (the schedules hold their final values)."))
        self.pause_button = c(gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE,
                                             hint="Stop training; Run goes on from here."))
        self.step_button = c(gui.add_button(
            "Step", icon=viser.Icon.PLAYER_TRACK_NEXT,
            hint="One learning step: a random target, a gross move, one correction, and the update of the map."))
        self.speed = c(gui.add_slider(
            "Speed (steps/s)", min=0.0, max=SPEED_MAX, step=0.25, initial_value=slider_from_speed(snap.speed),
            marks=((0, "1"), (1, "10"), (DEMO_LOG_SPEED, "demo"), (3, "1k"), (4, "max")),
            hint="Learning steps per second, on a log scale: 1, 10, the demo pace (about 180: the book's 10 000 "
                 "steps in a minute, the lattice unfolding and the jump at 7000 in sight), 1000, or as fast as the "
                 "learner goes (max, the right end: a click on it). The box shows log10 of the speed; 4 is max."))
        self.plot = gui.add_uplot(data=(np.zeros(2), np.ones(2)), series=({"label": "step"}, {"label": "-"}),
                                  legend=error_plot.LEGEND, padding=error_plot.PADDING, aspect=PLOT_ASPECT)
        self._show_plot(snap)
        self.download = panel.viewer_control(gui.add_button_group(
            "Download", DOWNLOADS,
            hint="The curve as a table (CSV: step, the three errors, what changed the world) or the plot as a "
                 "picture (PNG), to your browser."))
        self.book_button = c(gui.add_button(
            "Reproduce the book", icon=viser.Icon.BOOK,
            hint="Fig. 11.7 live: a fresh network with the book's schedules, trained to 10 000 steps at the "
                 "chosen speed, the last arm segment lengthened at step 7000 (watch the error jump and recover)."))
        self.extend_button = c(gui.add_button(
            "Extend last segment", icon=viser.Icon.ARROWS_MAXIMIZE,
            hint="Lengthen the arm's last segment (the book's 0.05 for the book's arm; for a robot in an "
                 "automatic scene, the same share of its reach), drawn in orange; the learner is not told and "
                 "must re-learn from what the cameras see."))
        self.restore_button = c(gui.add_button(
            "Restore segment", icon=viser.Icon.ARROWS_MINIMIZE,
            hint="Give the last segment its original length back (only after Extend)."))
        self.robot = c(gui.add_dropdown("Robot", s.robots, initial_value=s.robot,
                                        hint="Which arm learns: a new network for it (t = 0)."))
        self.seed = c(gui.add_number("Seed", initial_value=s.seed, min=0, step=1,
                                     hint="The random seed of a new network (a whole number, 0 or more): the same "
                                          "seed gives the same run."))
        self.reset_button = c(gui.add_button("Reset", icon=viser.Icon.REFRESH,
                                             hint="A new network for this robot and seed, at t = 0."))
        on_click, on_update, do = panel.on_click, panel.on_update, panel.do
        on_click(self.step_button, lambda _: self.step())
        on_click(self.run_button, lambda _: self.run())
        on_click(self.pause_button, lambda _: do(s.pause))
        on_update(self.speed, lambda e: self._set_speed(e.target.value))
        on_update(self.robot, lambda e: None if panel.syncing else self._renew(s.reset, robot=e.target.value,
                                                                               _inputs="robot"))
        on_update(self.seed, lambda e: None if panel.syncing else self._renew(s.reset, seed=e.target.value,
                                                                              _inputs="seed"))
        on_click(self.reset_button, lambda _: self._renew(s.reset, robot=self.robot.value, seed=self.seed.value))
        on_click(self.book_button, lambda _: self._renew(s.reproduce_book))
        on_click(self.extend_button, lambda _: do(s.extend))
        on_click(self.restore_button, lambda _: do(s.restore))
        # Every tab may download (it changes nothing); a storm of clicks costs one file after another.
        self.download.on_click(LatestWins(lambda e: self.send_curve(e.client, e.target.value)))

    def step(self) -> None:
        """Step: one learning step, said in the message line (a step the learner raises an alarm at
        says that instead, later)."""
        panel, session = self.panel, self.panel.session
        said = session.message_id
        if panel.do(session.step, 1) is None and not panel.error and session.message_id == said:
            panel.say(f"one learning step: now at step {session.learner.t}")

    def run(self) -> None:
        """Run: training shows the learning moves again, so reaching stops."""
        self.panel.reach.stop_reaching()
        self.panel.do(self.panel.session.run)

    def _renew(self, command, *args, **kwargs):
        """A command that replaces the network: the reach of the old one means nothing for it."""
        self.panel.reach.stop_reaching()
        return self.panel.do(command, *args, **kwargs)

    def _set_speed(self, value) -> None:
        panel = self.panel
        if panel.syncing:
            return
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value <= SPEED_MAX):
            panel.error = f"speed must lie in 0..{SPEED_MAX:g} on the slider (log10 steps/s), got {value}"
            panel.show_again("speed")
            return
        panel.do(panel.session.set_speed, speed_from_slider(value), _inputs="speed")

    def send_curve(self, client, kind: str) -> bytes | None:
        """The curve as CSV ("curve.csv") or the plot as PNG ("plot.png"), to the browser tab `client`
        (None: just made, for a test)."""
        snap = self.panel.session.snapshot()
        if kind not in DOWNLOADS:
            return None
        data = curve_csv(snap) if kind == "curve.csv" else curve_png(snap)
        if client is not None:
            client.send_file_download(f"{file_stem(snap)}.{kind.split('.')[1]}", data, save_immediately=True)
        return data

    def show(self, snap) -> None:
        """The plot, and which buttons can act now."""
        self._show_plot(snap)
        enable = self.panel.enable
        enable(self.run_button, not snap.running)
        enable(self.pause_button, snap.running)
        enable(self.extend_button, not snap.extended)  # extending twice changes nothing
        enable(self.restore_button, snap.extended)

    def _show_plot(self, snap) -> None:
        spec = error_plot.plot_spec(snap)
        props = (spec["series"], spec["axes"])
        if props != self._plot_props:  # a new series or new ticks: uPlot builds the chart anew
            self._plot_props = props
            self.plot.series = spec["series"]
            self.plot.axes = spec["axes"]
        self.plot.scales = spec["scales"]
        self.plot.data = spec["data"]
