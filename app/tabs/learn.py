"""The Learn tab: what a first visit needs, fitting a 1400×850 window without scrolling.

Run, Pause, Step and the speed; the live error plot; "Reproduce the book" (Fig. 11.7 live);
Extend and Restore the last segment; the robot, the seed and Reset. The robot and seed inputs and
the speed slider show the session's values again when they change elsewhere (`Panel._sync_inputs`).
"""

from __future__ import annotations

import math

import numpy as np
import viser

from .. import error_plot

SPEED_MAX = 4.0  # the speed slider is log10(steps/s); its top end means "as fast as it goes"
PLOT_HEIGHT = 230  # px: with the top and the Learn tab's buttons, the whole plot fits 850 px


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
        self._plot_series = None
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
            "Speed (steps/s)", min=0.0, max=SPEED_MAX, step=0.25, initial_value=SPEED_MAX,
            marks=((0, "1"), (1, "10"), (2, "100"), (3, "1k"), (4, "max")),
            hint="Learning steps per second, on a log scale: 1, 10, 100, 1000, or as fast as the "
                 "learner goes (the right end). The number in the box is log10 of it; 4 means max."))
        self.plot = gui.add_uplot(data=(np.zeros(2), np.ones(2)), series=({"label": "step"}, {"label": "-"}),
                                  axes=error_plot.AXES, legend=error_plot.LEGEND, padding=error_plot.PADDING,
                                  height=PLOT_HEIGHT)
        self._show_plot(s.snapshot())
        self.book_button = c(gui.add_button(
            "Reproduce the book", icon=viser.Icon.BOOK,
            hint="Fig. 11.7 live: a fresh network with the book's schedules, trained to 10 000 steps, "
                 "the last arm segment lengthened at step 7000 (watch the error jump and recover)."))
        self.extend_button = c(gui.add_button(
            "Extend last segment", icon=viser.Icon.ARROWS_MAXIMIZE,
            hint="Lengthen the arm's last segment (by 0.05 for the book's arm); the learner is not told and "
                 "must re-learn from what the cameras see."))
        self.restore_button = c(gui.add_button(
            "Restore segment", icon=viser.Icon.ARROWS_MINIMIZE,
            hint="Give the last segment its original length back (only after Extend)."))
        self.robot = c(gui.add_dropdown("Robot", s.robots, initial_value=s.robot,
                                        hint="Which arm learns: a new network for it (t = 0)."))
        self.seed = c(gui.add_number("Seed", initial_value=s.seed, min=0, step=1,
                                     hint="The random seed of a new network: the same seed gives the same run."))
        self.reset_button = c(gui.add_button("Reset", icon=viser.Icon.REFRESH,
                                             hint="A new network for this robot and seed, at t = 0."))
        on_click, on_update, do = panel.on_click, panel.on_update, panel.do
        on_click(self.step_button, lambda _: do(s.step, 1))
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

    def show(self, snap) -> None:
        """The plot, and which buttons can act now (none on a view-only page)."""
        self._show_plot(snap)
        off = self.panel.view_only
        self.run_button.disabled = snap.running or off
        self.pause_button.disabled = not snap.running or off
        self.extend_button.disabled = snap.extended or off  # extending twice changes nothing
        self.restore_button.disabled = not snap.extended or off

    def _show_plot(self, snap) -> None:
        spec = error_plot.plot_spec(snap)
        if spec["series"] != self._plot_series:  # a new kind of mark: a new legend entry
            self._plot_series = spec["series"]
            self.plot.series = spec["series"]
        self.plot.scales = spec["scales"]
        self.plot.data = spec["data"]
