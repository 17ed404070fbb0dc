"""The Beyond tab: choices beyond the book that shape the **next** network (Reset in Learn makes it).

The camera sensors (ideal, pixels, sub-pixel centroids, noise only), pixels across, image noise,
fast re-learning (vmc.beyond.relearn), rapid learning (vmc.beyond.rapid), and the input map
(the book's Kohonen lattice or a neural gas); below them, the next network and this one in words.
"""

from __future__ import annotations

SENSOR_CHOICES = {"ideal": "ideal (no pixels)", "center": "pixel centres", "centroid": "sub-pixel centroid",
                  "exact": "noise only (no pixel grid)"}
MAP_CHOICES = {"lattice": "Kohonen lattice (book)", "gas": "neural gas"}


class BeyondTab:
    """The options for the next network, and what the next network and this one are."""

    def __init__(self, panel, gui):
        self.panel = panel
        opt = panel.session.snapshot().options
        c = panel.control
        gui.add_markdown("Beyond the book: these shape the **next** network (press Reset in Learn).")
        self.sensor = c(gui.add_dropdown("Camera sensors", tuple(SENSOR_CHOICES.values()),
                                         initial_value=SENSOR_CHOICES[opt.sensor],
                                         hint="How the cameras report the end effector: exact (the book), or "
                                              "quantised to pixels, sub-pixel centroids, or with noise only."))
        self.pixels = c(gui.add_number("Pixels across", initial_value=opt.pixels, min=2, step=1,
                                       hint="Pixels across each camera sensor (not for ideal cameras)."))
        self.noise = c(gui.add_number("Image noise (px)", initial_value=opt.noise_px, min=0.0, step=0.1,
                                      hint="Gaussian noise on each image coordinate, in pixels."))
        self.relearn = c(gui.add_checkbox("Fast re-learning", opt.relearn,
                                          hint="Notice a change (arm or camera) from the images and re-learn "
                                               "quickly for a while."))
        self.rapid = c(gui.add_checkbox("Rapid learning", opt.rapid, hint="Learn in fewer movements: a head start for the "
                                        "schedules, replayed targets and a self-model from the moves (vmc.beyond.rapid)."))
        self.input_map = c(gui.add_dropdown("Input map", tuple(MAP_CHOICES.values()),
                                            initial_value=MAP_CHOICES[opt.input_map],
                                            hint="The book's Kohonen lattice, or a neural gas (nodes without a "
                                                 "lattice, neighbours by rank)."))
        self.options_text = gui.add_markdown("")
        sensors = {v: k for k, v in SENSOR_CHOICES.items()}
        maps = {v: k for k, v in MAP_CHOICES.items()}
        on_update = panel.on_update
        on_update(self.sensor, lambda e: self._set_option(sensor=sensors.get(e.target.value, e.target.value)))
        on_update(self.pixels, lambda e: self._set_option(pixels=e.target.value))
        on_update(self.noise, lambda e: self._set_option(noise_px=e.target.value))
        on_update(self.relearn, lambda e: self._set_option(relearn=bool(e.target.value)))
        on_update(self.rapid, lambda e: self._set_option(rapid=bool(e.target.value)))
        on_update(self.input_map, lambda e: self._set_option(input_map=maps.get(e.target.value, e.target.value)))

    def _set_option(self, **change) -> None:
        if self.panel.syncing:
            return
        self.panel.do(self.panel.session.set_options, **change, _inputs="options")

    def show(self, snap) -> None:
        self.options_text.content = (f"**Next network** (Reset): {snap.options.describe()}.  \n"
                                     f"This one: {snap.network}" + (", a camera moved" if snap.cameras_moved else "") + ".")

    def show_options(self, opt) -> None:
        """Show the session's options in the inputs (the panel's `syncing` is set)."""
        self.sensor.value = SENSOR_CHOICES[opt.sensor]
        self.pixels.value = opt.pixels
        self.noise.value = opt.noise_px
        self.relearn.value = opt.relearn
        self.rapid.value = opt.rapid
        self.input_map.value = MAP_CHOICES[opt.input_map]
