"""A real camera's sensor: finite resolution, quantised image coordinates, Gaussian image noise.

A `SensorModel` turns the ideal pinhole image u (length units on the image plane) into what a
camera with a pixel array reports: each coordinate gets Gaussian noise (in pixels), then is
quantised to the pixel centre ("center") or to a fraction of a pixel as a blob's centroid would
be ("centroid"), or left as it is ("exact"). Points that fall off the sensor are not seen (NaN).

The sensor is square, centred on the optical axis, and `half_width` long on each side of it; by
default (None) it is fitted once to the image of the work space with a margin, so each camera's
pixels cover what it has to see (a camera that is later shifted keeps its sensor).

`SensorArray` holds the resolved sensors of a stereo pair and is applied inside `World.look` and
`World.move`: the learner sees only the sensor output. Its noise comes from generators of each
network's own (seeded from its seed alone), so a network sees the same noise whichever networks
learn beside it and in whatever order threads run them; what it sees while learning and what it
sees when measured (learning off) are two streams, so measuring never changes a run.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.checks import ConfigError, number

SENSOR_MODES = ("center", "centroid", "exact")


def _fail(message: str):
    raise ConfigError(message)


def _check(name: str, value, **limits):
    return number(f"sensor {name}", value, **limits)


@dataclasses.dataclass(frozen=True)
class SensorModel:
    """One camera's pixel array.

    pixels: pixels across the sensor's width (square pixels, so as many in height).
    mode: "center" (coordinates at pixel centres), "centroid" (at `centroid_precision` of a pixel,
        the precision of a blob's centroid) or "exact" (no quantisation, noise only).
    noise_std: standard deviation of the Gaussian image noise, in pixels, added before quantising.
    half_width: half the sensor's width on the image plane (length units); None fits it to the
        work space's image times `margin` (see `SensorArray.fit`).
    """

    pixels: int = 512
    mode: str = "center"
    noise_std: float = 0.0
    centroid_precision: float = 0.1
    half_width: float | None = None
    margin: float = 1.25

    def __post_init__(self):
        object.__setattr__(self, "pixels", _check("pixels", self.pixels, minimum=2, integer=True))
        if self.mode not in SENSOR_MODES:
            _fail(f"unknown sensor mode {self.mode!r}; choose one of {list(SENSOR_MODES)}")
        object.__setattr__(self, "noise_std", _check("noise_std", self.noise_std, minimum=0))
        object.__setattr__(self, "centroid_precision",
                           _check("centroid_precision", self.centroid_precision, positive=True))
        if self.centroid_precision > 1:
            _fail(f"sensor centroid_precision is a fraction of a pixel, <= 1, got {self.centroid_precision}")
        if self.half_width is not None:
            object.__setattr__(self, "half_width", _check("half_width", self.half_width, positive=True))
        object.__setattr__(self, "margin", _check("margin", self.margin, minimum=1))

    @property
    def pixel(self) -> float:
        """Pixel pitch on the image plane (length units); needs a resolved `half_width`."""
        if self.half_width is None:
            raise ValueError("sensor half_width is not resolved yet (use SensorArray.fit)")
        return 2.0 * self.half_width / self.pixels

    @property
    def step(self) -> float:
        """The quantisation step of the reported coordinates (0 for "exact")."""
        if self.mode == "center":
            return self.pixel
        if self.mode == "centroid":
            return self.pixel * self.centroid_precision
        return 0.0

    def quantise(self, uv: np.ndarray) -> np.ndarray:
        """Ideal image coordinates (..., 2) -> reported ones; NaN off the sensor. No noise here."""
        hw = self.half_width
        uv = np.asarray(uv, dtype=float)
        with np.errstate(invalid="ignore"):
            on = np.all(np.abs(uv) < hw, axis=-1, keepdims=True)
        q = self.step
        if q > 0:
            # Cells of width q from the sensor's edge; report the cell's centre.
            uv = (np.floor((uv + hw) / q) + 0.5) * q - hw
        return np.where(on, uv, np.nan)

    def read(self, uv: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Noise (if any) then quantisation: what this camera reports for ideal coordinates (..., 2)."""
        if self.noise_std > 0:
            if rng is None:
                raise ValueError("a noisy sensor needs a random generator")
            return self.quantise(self.noisy(uv, rng.standard_normal(np.shape(uv))))
        return self.quantise(uv)

    def noisy(self, uv: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Ideal coordinates (..., 2) plus the noise that standard normal draws (..., 2) make."""
        return uv + (self.noise_std * self.pixel) * normals


# Each network's noise generators are children of its seed's SeedSequence, after those the learner
# spawns itself (0-2: initial state, training targets, evaluation targets; 3: a redundant arm's
# exploration): 4 while learning, 5 when measured.
_LEARNING, _MEASURING = 4, 5


@dataclasses.dataclass
class SensorArray:
    """The two resolved sensors of a stereo pair (None: an ideal camera) and the noise generators.

    rngs[k] draws network k's noise while it learns (and while its initial state is drawn),
    measure_rngs[k] when it is measured or drawn with learning off.
    """

    sensors: tuple[SensorModel | None, SensorModel | None]
    rngs: list[np.random.Generator]
    measure_rngs: list[np.random.Generator]

    @classmethod
    def fit(cls, sensors, cameras, workspace, seeds) -> "SensorArray":
        """Resolve each sensor's `half_width` to the work space's image (times its margin).

        `seeds` (the config's seeds, one per network) seed each network's own noise generators.
        """
        if len(sensors) != 2:
            _fail(f"sensors must give one SensorModel (or None) per camera, got {len(sensors)}")
        corners = workspace.corners()
        grid = workspace.sample(np.random.default_rng(0), 4000)
        points = np.concatenate([corners, grid])
        resolved = []
        for c, (sensor, camera) in enumerate(zip(sensors, cameras.cameras)):
            if sensor is not None and sensor.half_width is None:
                extent = float(np.nanmax(np.abs(camera.project(points))))
                sensor = dataclasses.replace(sensor, half_width=sensor.margin * extent)
            resolved.append(sensor)
        return cls(tuple(resolved), *noise_generators(seeds))

    @property
    def noisy(self) -> bool:
        return any(s is not None and s.noise_std > 0 for s in self.sensors)

    def apply(self, u: np.ndarray, network: int | None = None, measure: bool = False) -> np.ndarray:
        """Ideal stereo images u -> what the two sensors report, of the same shape (..., 4).

        network None: u is (K, ..., 4), network k's images in row k, each row noised from that
        network's generator (any shape for a single network); an int: all of u is that network's.
        `measure`: the measuring stream.
        """
        out = np.array(u, dtype=float, copy=True)
        normals = self._normals(out.shape, network, measure) if self.noisy else None
        for c, sensor in enumerate(self.sensors):
            if sensor is not None:
                uv = out[..., 2 * c:2 * c + 2]
                if sensor.noise_std > 0:
                    uv = sensor.noisy(uv, normals[..., 2 * c:2 * c + 2])
                out[..., 2 * c:2 * c + 2] = sensor.quantise(uv)
        return out

    def _normals(self, shape: tuple, network: int | None, measure: bool) -> np.ndarray:
        """Standard normal draws of `shape`, each network's from its own generator."""
        rngs = self.measure_rngs if measure else self.rngs
        if network is not None or len(rngs) == 1:  # (one network's: rows or not, the same draws)
            return rngs[network or 0].standard_normal(shape)
        if len(shape) < 2 or shape[0] != len(rngs):
            raise ValueError(f"noisy sensors need one row of images per network ({len(rngs)}), got shape "
                             f"{list(shape)}; name the network (network=k) for the images of one")
        return np.stack([rng.standard_normal(shape[1:]) for rng in rngs])

    def describe(self) -> str:
        parts = []
        for c, s in enumerate(self.sensors):
            if s is None:
                parts.append(f"camera {c + 1}: ideal")
            else:
                parts.append(f"camera {c + 1}: {s.pixels} px over ±{s.half_width:.4g} ({s.pixel:.3g}/px), "
                             f"{s.mode}, noise {s.noise_std:g} px")
        return "; ".join(parts)


def noise_generators(seeds) -> tuple[list[np.random.Generator], list[np.random.Generator]]:
    """(learning, measuring) noise generators, one of each per seed, each from its seed alone."""
    def child(seed, key):
        return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(key,)))
    return [child(s, _LEARNING) for s in seeds], [child(s, _MEASURING) for s in seeds]


def parse_sensor(text: str) -> SensorModel:
    """'PIXELS[:MODE[:NOISE]]', e.g. '512', '1024:centroid', '512:center:0.5' -> SensorModel."""
    parts = text.split(":")
    if not 1 <= len(parts) <= 3:
        _fail(f"sensor must look like PIXELS[:MODE[:NOISE_PX]], got {text!r}")
    try:
        pixels = int(parts[0])
        noise = float(parts[2]) if len(parts) > 2 else 0.0
    except ValueError:
        _fail(f"sensor must look like PIXELS[:MODE[:NOISE_PX]], got {text!r}")
    mode = parts[1] if len(parts) > 1 and parts[1] else "center"
    return SensorModel(pixels=pixels, mode=mode, noise_std=noise)
