"""Scenario configuration of the pedestrians: which model moves them, and each one's
walk (docs/pedestrians.md). Imported by ``sim/config.py``; the models are in
``sim/pedestrians/``.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import field
from typing import Annotated, Literal

from pydantic import ConfigDict, Field
from pydantic.dataclasses import dataclass

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

Coordinate = Annotated[float, Field(ge=-1e6, le=1e6)]
Point = tuple[Coordinate, Coordinate]
SignedSpeed = Annotated[float, Field(ge=-100, le=100)]
Size = Annotated[float, Field(gt=0, le=100)]
#: A walking speed [m/s], within (0, 100]: no pedestrian is faster.
Speed = Annotated[float, Field(gt=0, le=100)]
#: A time of the run [s], within [0, 1e7]: far beyond the longest run (``MAX_STEPS``).
Time = Annotated[float, Field(ge=0, le=1e7)]

PedestrianModelName = Literal["constant_velocity", "orca", "social_force", "replay"]
RecordingFormatName = Literal["auto", "eth", "csv"]
#: A listed obstacle's model: a recording's people are not listed.
ObstacleModelName = Literal["constant_velocity", "orca", "social_force"]

#: The module each optional model needs, and its distribution (the ``crowds`` extra).
EXTRA_MODULES = {"orca": ("rvo2", "pyrvo2-danieldugas"),
                 "social_force": ("pysocialforce", "pysocialforce")}


@dataclass(config=_STRICT)
class OrcaConfig:
    """ORCA's settings (van den Berg et al. 2011, through RVO2); defaults are CrowdNav's."""

    neighbor_dist: Annotated[float, Field(gt=0, le=1e3)] = 10.0
    """Farthest agent an agent reacts to [m]."""
    max_neighbors: Annotated[int, Field(ge=1, le=1000)] = 10
    """Most agents an agent reacts to (the nearest)."""
    time_horizon: Annotated[float, Field(gt=0, le=1e3)] = 5.0
    """Time within which velocities stay collision-free with other agents [s]."""
    time_horizon_obst: Annotated[float, Field(gt=0, le=1e3)] = 5.0
    """Time within which velocities stay collision-free with walls [s]."""
    max_speed: Speed = 1.0
    """Largest speed of a pedestrian [m/s]; one with a faster ``preferred_speed`` (or
    ``velocity``) gets that as its largest."""
    safety_space: Annotated[float, Field(ge=0, le=1)] = 0.0
    """Added to every agent's radius as ORCA sees it, the robot's too [m], within [0, 1]:
    ORCA picks the least change of velocity, so agents pass at exactly the distance it
    sees, and with 0 people brush past the robot at contact. CrowdNav's ORCA adds 0.01 m
    (``radius + 0.01 + safety_space``, its humans' ``safety_space`` 0). [0]"""


#: Largest departure of a rotation matrix from orthonormal: a matrix written with nine
#: decimals (cos 30 deg = 0.866025404) is within it, a scaled or sheared one is not.
ROTATION_TOL = 1e-6


@dataclass(config=_STRICT)
class TransformConfig:
    """A rigid transform from a recording's frame into the scenario's:
    ``p = rotation (mirror p_recorded) + translation``."""

    rotation: float | tuple[tuple[float, float], tuple[float, float]] = 0.0
    """An angle [deg], within [-360, 360], or a 2x2 rotation matrix (rows), which must be
    orthonormal with determinant 1 (to within 1e-6); a mirror is ``mirror``, not a
    matrix."""
    translation: Point = (0.0, 0.0)
    """Added after the rotation [m]."""
    mirror: bool = False
    """Flip the recording's y before rotating (left-hand traffic into right-hand)."""

    def __post_init__(self) -> None:
        if isinstance(self.rotation, float | int):
            if not -360.0 <= self.rotation <= 360.0:
                raise ValueError("rotation: expected an angle within [-360, 360] degrees")
            return
        (a, b), (c, d) = self.rotation
        if not all(math.isfinite(v) for v in (a, b, c, d)) or max(
                abs(a * a + c * c - 1), abs(b * b + d * d - 1), abs(a * b + c * d),
                abs(a * d - b * c - 1)) > ROTATION_TOL:
            raise ValueError("rotation: not a rotation; expected an orthonormal 2x2 matrix "
                             "with determinant 1, or an angle in degrees (a mirror is "
                             "mirror: true)")

    def matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The rotation as a 2x2 matrix."""
        if isinstance(self.rotation, float | int):
            angle = math.radians(self.rotation)
            c, s = math.cos(angle), math.sin(angle)
            return ((c, -s), (s, c))
        return self.rotation


@dataclass(config=_STRICT)
class ReplayConfig:
    """A recording replayed as the crowd (``pedestrians.model: replay``,
    ``sim/pedestrians/replay.py``)."""

    file: Annotated[str, Field(min_length=1, max_length=4096)]
    """The recording: an ETH/UCY text file (``frame id x y``) or a CSV (``t,id,x,y``);
    relative to the scenario file's folder (``sim/pedestrians/recording.py``)."""
    format: RecordingFormatName = "auto"
    """``eth``, ``csv``, or ``auto``: ``csv`` for a ``.csv`` file, else ``eth``."""
    frame_rate: Annotated[float, Field(gt=0, le=1e4)] = 25.0
    """``eth``: frames per second [1/s] (the ETH/UCY files: 25, 10 frames = 0.4 s)."""
    t0: Annotated[float, Field(ge=-1e7, le=1e7)] = 0.0
    """The recording's time at the scenario's t = 0 [s]."""
    transform: TransformConfig = field(default_factory=TransformConfig)
    """From the recording's frame into the scenario's."""
    radius: Size = 0.3
    """Every recorded person's radius [m]."""
    max_gap: Annotated[float, Field(gt=0, le=1e4)] = 1.0
    """Samples of one person further apart than this [s] are a gap, in which the person
    is absent (not interpolated across); the ETH/UCY files sample every 0.4 s."""


@dataclass(config=_STRICT)
class PedestriansConfig:
    """How the pedestrians move, for the whole scenario (docs/pedestrians.md)."""

    model: PedestrianModelName = "constant_velocity"
    """Model of every obstacle without its own ``model``: ``constant_velocity`` (each
    walks its ``velocity``; the thesis's), ``orca`` (reciprocal velocity obstacles,
    ``sim/pedestrians/orca.py``) or ``social_force`` (the extended social force model,
    ``sim/pedestrians/social_force.py``), or ``replay`` (the people of a recording,
    ``replay``, join the listed obstacles, which then name their own ``model``).
    ``orca`` and ``social_force`` need the ``crowds`` extra
    (``pip install -e '.[crowds]'``)."""
    robot_visible: bool = False
    """The pedestrians see the robot and avoid it (``orca``: an extra agent moving as the
    robot moves; ``social_force``: an extra agent pushing them). False: they ignore it,
    CrowdNav's default. No effect on ``constant_velocity``."""
    max_step: Annotated[float, Field(ge=1e-3, le=10)] = 0.1
    """Longest integration step of ``orca`` and ``social_force`` [s]: each controller
    period is split into equal substeps no longer than this."""
    orca: OrcaConfig = field(default_factory=OrcaConfig)
    """ORCA's settings."""
    replay: ReplayConfig | None = None
    """``model: replay``: the recording and how it is placed; None otherwise."""

    def __post_init__(self) -> None:
        if (self.model == "replay") != (self.replay is not None):
            raise ValueError("replay: expected the recording's settings exactly with model: "
                             "replay" if self.model == "replay" else
                             "replay: a recording is replayed with model: replay; expected "
                             "model: replay, or no replay")


@dataclass(config=_STRICT)
class ObstacleConfig:
    """A pedestrian: standing, walking at a velocity, or walking to a goal."""

    position: Point
    """Initial centre [m]."""
    velocity: tuple[SignedSpeed, SignedSpeed] = (0.0, 0.0)
    """Initial velocity [m/s], each component within 100 m/s. ``constant_velocity``: kept
    throughout; ``orca``, ``social_force`` without a ``goal``: the preferred velocity
    (zero: the pedestrian stands)."""
    radius: Size = 0.3
    """Radius [m], at most 100 m."""
    stop_at: Time | None = None
    """Time at which the pedestrian stops [s]; None: never."""
    stop_for: Annotated[float, Field(gt=0, le=1e7)] | None = None
    """How long it stands after ``stop_at`` before walking on as before [s]; None: it
    stands from ``stop_at`` on."""
    model: ObstacleModelName | None = None
    """This pedestrian's model; None: ``pedestrians.model`` (with ``replay``, a listed
    obstacle names its own). Pedestrians of different models do not see each other (each
    model moves its own)."""
    goal: Point | None = None
    """``orca``, ``social_force``: where it walks to (and stands once there) [m]; None:
    it walks its ``velocity``."""
    preferred_speed: Speed | None = None
    """``orca``, ``social_force``: its walking speed towards ``goal`` [m/s]; None: the
    speed of ``velocity`` if not zero, else 1 m/s (CrowdNav's v_pref)."""
    group: Annotated[int, Field(ge=0, le=1_000_000)] | None = None
    """``orca``, ``social_force``: pedestrians with the same number walk as a group
    (``social_force``: the group forces of Moussaid et al. 2010; ``orca``: at the group's
    slowest preferred speed, docs/pedestrians.md); None: alone."""


def model_of(obstacle: ObstacleConfig, pedestrians: PedestriansConfig) -> str:
    """The model that moves ``obstacle``."""
    return obstacle.model or pedestrians.model


def check_pedestrians(pedestrians: PedestriansConfig,
                      obstacles: list[ObstacleConfig]) -> None:
    """Raise ValueError with one line for a walk no model can do, or a model whose
    optional package is missing."""
    for i, o in enumerate(obstacles):
        model = model_of(o, pedestrians)
        if model == "replay":
            raise ValueError(f"obstacles.{i}.model: the people of a recording are not "
                             "listed; expected constant_velocity, orca or social_force "
                             "for a listed obstacle beside pedestrians.model: replay")
        if o.stop_for is not None and o.stop_at is None:
            raise ValueError(f"obstacles.{i}.stop_for: needs stop_at (when it stops)")
        if model == "constant_velocity":
            for key in ("goal", "preferred_speed", "group"):
                if getattr(o, key) is not None:
                    raise ValueError(f"obstacles.{i}.{key}: constant_velocity pedestrians "
                                     "walk their velocity; expected model: orca or "
                                     "social_force, or no " + key)
    for model in dict.fromkeys(model_of(o, pedestrians) for o in obstacles):
        if model in EXTRA_MODULES and importlib.util.find_spec(EXTRA_MODULES[model][0]) is None:
            module, dist = EXTRA_MODULES[model]
            raise ValueError(f"pedestrians model {model} needs the package {dist} (module "
                             f"{module}); install the extra: pip install 'mpc_casadi[crowds]'")
