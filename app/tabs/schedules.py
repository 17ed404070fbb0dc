"""The Schedules tab: the four learning rates and neighbourhoods (ε, ε′, σ, σ′), each from its
initial value at t = 0 to its final value at t_max, and t_max itself; changes apply to the running
learner. A slider's top end grows for a configuration beyond it (`slider_top`), so a loaded map's
σ = 8 fits too.
"""

from __future__ import annotations

import math

from vmc.core.schedules import SCHEDULE_NAMES as SCHEDULE_FIELDS

SCHEDULE_LABELS = {"eps": "ε", "eps_out": "ε′", "sigma": "σ", "sigma_out": "σ′"}
SCHEDULE_WORDS = {"eps": "Input step size ε", "eps_out": "Output step size ε′",
                  "sigma": "Input neighbourhood σ", "sigma_out": "Output neighbourhood σ′"}
SCHEDULE_HINTS = {
    "eps": "How far the winner and its neighbours move toward the cameras' image of the target (the lattice's learning rate).",
    "eps_out": "How far the joint angles θ and Jacobians A of the winner and its neighbours move toward their corrections.",
    "sigma": "How many lattice neighbours move with the winner in camera space (in lattice steps).",
    "sigma_out": "How many lattice neighbours share the winner's θ and A corrections (in lattice steps); 0 = no cooperation.",
}
SCHEDULE_RANGES = {"eps": (0.0, 1.0, 0.005), "eps_out": (0.0, 1.0, 0.005),
                   "sigma": (0.0, 6.0, 0.01), "sigma_out": (0.0, 6.0, 0.01)}


class SchedulesTab:
    """A slider per schedule value and end (`schedule_inputs["sigma_initial"]`, ...), t_max, and the
    values now."""

    def __init__(self, panel, gui):
        self.panel = panel
        sch = panel.session.snapshot().schedules
        self.schedule_inputs = {}
        gui.add_markdown("Each value decays from *initial* at t = 0 to *final* at t_max, geometrically; "
                         "changes apply to the running learner.")
        for field in SCHEDULE_FIELDS:
            lo, hi, step = SCHEDULE_RANGES[field]
            for end in ("initial", "final"):
                key = f"{field}_{end}"
                value = getattr(getattr(sch, field), end)
                handle = panel.control(gui.add_slider(
                    f"{SCHEDULE_WORDS[field]} {end}", min=lo, max=slider_top(hi, value), step=step,
                    initial_value=value, hint=f"{SCHEDULE_HINTS[field]} ({end} value)"))
                panel.on_update(handle, lambda e, key=key: self._set_schedule(key, e.target.value))
                self.schedule_inputs[key] = handle
        self.t_max = panel.control(gui.add_number(
            "Run length t_max", initial_value=sch.eps.t_max, min=min(1, sch.eps.t_max), step=100,
            hint="The step at which the schedules reach their final values and Run pauses. Far beyond the "
                 "book's 10 000, ε′ and σ′ stay near their initial values for thousands of steps, and a "
                 "network may diverge (its A_r run away; learning then stops and says so)."))
        panel.on_update(self.t_max, lambda e: self._set_schedule("t_max", e.target.value))
        self.schedule_values = gui.add_markdown("")

    def _set_schedule(self, key: str, value: float) -> None:
        panel = self.panel
        if panel.syncing:
            return
        if key == "t_max":
            panel.do(panel.session.set_schedules, t_max=value, _inputs="schedules")
        else:
            panel.do(panel.session.set_schedules, **{key: value}, _inputs="schedules")

    def show(self, snap) -> None:
        values = " · ".join(f"{SCHEDULE_LABELS[f]} = {snap.schedule_values[f]:.4g}" for f in SCHEDULE_FIELDS)
        self.schedule_values.content = f"now (t = {snap.t}): {values}"

    def show_values(self, schedules) -> None:
        """Show the session's schedules in the inputs (the panel's `syncing` is set)."""
        for key, handle in self.schedule_inputs.items():
            field, end = key.rsplit("_", 1)
            value = getattr(getattr(schedules, field), end)
            handle.max = slider_top(SCHEDULE_RANGES[field][1], value)  # a loaded map's σ = 8 fits too
            handle.value = value
        self.t_max.value = schedules.eps.t_max


def slider_top(default: float, value: float) -> float:
    """The slider's upper end: its default, or above `value` when a configuration lies beyond it
    (a valid configuration never crashes the panel)."""
    if value <= default:
        return float(default)
    unit = 10.0 ** math.floor(math.log10(value * 1.5))
    return math.ceil(value * 1.5 / unit) * unit  # 8 -> 20, 1000 -> 2000
