"""The panel's fixed top, above the tabs: where the run is and one message line.

The progress line says the step of t_max, the state (steps/s, time left, paused, done, or why it
has not started yet), the arm, and the latest errors and when they were measured; a progress bar
shows t of t_max. Below it, the message line, whose text the panel chooses (`Panel._message_line`:
a refused input, what a command did, the reach feedback).

Both are blocks of a fixed height (three lines and two; longer text is cut with an ellipsis, the
whole of it in the block's tooltip), so the tabs and the buttons below never move as the text grows and
shrinks. They are HTML, every text in them escaped (a map name is typed by a visitor).
"""

from __future__ import annotations

import html

from ..words import duration_text, error_text

# Two lines of the panel's text, cut with an ellipsis beyond; the height stays the same.
_BLOCK = ("<div title=\"{title}\" style=\"box-sizing:content-box;height:calc({lines} * 1.45em);line-height:1.45;"
          "font-size:0.875rem;padding:0 0.75rem;margin-bottom:0.3rem;overflow:hidden;display:-webkit-box;-webkit-box-orient:vertical;"
          "-webkit-line-clamp:{lines};overflow-wrap:anywhere\">{body}</div>")


def block(text: str, lines: int = 2, bold_head: str = "") -> str:
    """`text` as an HTML block of `lines` lines' height (escaped; `bold_head` first, in bold)."""
    head = f"<b>{html.escape(bold_head)}</b>" if bold_head else ""
    body = head + html.escape(text).replace("\n", "<br>")
    return _BLOCK.format(title=html.escape(bold_head + text, quote=True), lines=lines, body=body or "&nbsp;")


class TopLines:
    """The fixed top's text as one plain string (`.content`): the progress line, then the message line."""

    def __init__(self, top):
        self.top = top

    @property
    def content(self) -> str:
        return self.top.progress_text + "\n\n" + self.top.message_text


class FixedTop:
    """The progress line, its bar and the message line, shown above every tab."""

    def __init__(self, gui):
        self.progress_text, self.message_text = "starting…", ""
        self.progress = gui.add_html(block(self.progress_text, lines=3))
        self.progress_bar = gui.add_progress_bar(0.0, color="blue")
        self.message = gui.add_html(block(""))
        self.status = TopLines(self)

    def show(self, snap, message: str) -> None:
        head, rest = progress_line(snap)
        self.progress_text = head + rest
        self.progress.content = block(rest, lines=3, bold_head=head)
        self.progress_bar.value = 100.0 * min(1.0, snap.t / snap.schedules.end_step)
        self.message_text = message
        self.message.content = block(message)


def progress_line(snap) -> tuple[str, str]:
    """("step t of t_max", the rest): the state, steps/s and time left, the arm; then the latest
    errors and when they were measured."""
    t_max = snap.schedules.end_step
    head = f"step {snap.t} of {t_max:g}"
    if snap.running:
        if snap.rate > 0:
            state = f"{snap.rate:,.0f} steps/s"
        else:
            state = f"starting… ({snap.note})" if snap.note else "starting…"
        if snap.t < t_max and snap.rate > 0:
            state += f" · {duration_text((t_max - snap.t) / snap.rate)} left"
        elif snap.t >= t_max:
            state += " · past t_max, until Pause"
    else:
        state = "done: at t_max" if snap.t == t_max else ("paused" if snap.t < t_max else "paused, past t_max")
    arm = f"{snap.robot}, seed {snap.seed}" + (", last segment extended" if snap.extended else "")
    steps, gross, once, twice = snap.history
    if len(steps):
        errors = (f"error {error_text(gross[-1])} after the gross move, {error_text(once[-1])} after 1 correction, "
                  f"{error_text(twice[-1])} after 2 (step {int(steps[-1])})")
    else:
        errors = "no error measured yet"
    return head, f" · {state} · {arm}\n{errors}"
