"""Vehicle models: the 10-DOF rail vehicle and constant moving loads.

10-DOF vehicle (Zhai 2020; docs/theory.md §3.1): car body bounce z_c and pitch φ_c, two bogies (z_t, φ_t),
four wheelsets z_w; displacements positive downward, pitch positive nose-down, front bogie at
+L_c, front axle of each bogie at +L_t. DOF order
``[z_c, φ_c, z_t1, φ_t1, z_t2, φ_t2, z_w1, z_w2, z_w3, z_w4]``; wheel 1 leads.

Preset values are full-vehicle masses and per-side suspension values (docs/theory.md §3.2). The
track model carries one rail, so the default ``single_rail=True`` halves masses and inertias
and keeps the per-side suspension; ``single_rail=False`` is the whole-track 2D model with full
masses and twice the per-side suspension (docs/theory.md §3.1).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["VehicleParameters", "PRESETS", "TenDofVehicle", "TrainVehicle", "MovingLoads", "GRAVITY"]

GRAVITY = 9.81  # m/s²


@dataclass(frozen=True)
class VehicleParameters:
    """Parameters of the 10-DOF vehicle (full-vehicle masses, suspension per side), SI units."""

    car_body_mass: float  # kg
    car_body_pitch_inertia: float  # kg m²
    bogie_mass: float  # kg
    bogie_pitch_inertia: float  # kg m²
    wheelset_mass: float  # kg
    primary_stiffness: float  # N/m per axle box
    primary_damping: float  # N s/m per axle box
    secondary_stiffness: float  # N/m per side
    secondary_damping: float  # N s/m per side
    half_bogie_spacing: float  # m, L_c
    half_wheelbase: float  # m, L_t
    wheel_radius: float  # m
    source: str = ""

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls) if f.name != "source"]


#: Vehicle presets with their sources (docs/theory.md §3.2).
PRESETS: dict[str, VehicleParameters] = {
    "ice3": VehicleParameters(
        47800.0, 1.958e6, 3500.0, 1715.0, 1800.0, 1.20e6, 10e3, 350e3, 20e3, 8.6875, 1.25, 0.46,
        source="ICE3 / AVE S103 coach C2,3,6,7: Goicolea (2014), as used in TTB-2D (Cantero 2022); "
        "wheel radius 0.46 m (new Ø920 mm wheel).",
    ),
    "manchester": VehicleParameters(
        32000.0, 1.97e6, 2615.0, 1476.0, 1813.0, 1.22e6, 4e3, 430e3, 20e3, 9.5, 1.28, 0.46,
        source="Manchester benchmark vehicle: Iwnicki (1998), Vehicle System Dynamics 30, via TTB-2D.",
    ),
    "crh380a": VehicleParameters(
        43862.5, 1.654e6, 2400.0, 1314.0, 1850.0, 1.176e6, 13e3, 190e3, 40e3, 8.75, 1.25, 0.43,
        source="CRH380A: public Matlab parameter file Par_Vehicle_CRH380A (original paper unknown); "
        "its nonlinear primary damper is linearised at the small-velocity slope 13 kN s/m.",
    ),
}


def _spring_matrix(vectors: list[np.ndarray], values: list[float]) -> np.ndarray:
    n = vectors[0].size
    K = np.zeros((n, n))
    for a, k in zip(vectors, values):
        K += k * np.outer(a, a)
    return K


@dataclass(frozen=True)
class TenDofVehicle:
    """Assembled 10-DOF vehicle: matrices, gravity load and wheel offsets.

    Attributes
    ----------
    M, C, K : ndarray (10, 10)
    gravity : ndarray (10,)
        Weight forces (N), positive downward.
    wheel_offsets : ndarray (4,)
        Wheel x relative to the car-body centre (m), leading wheel first.
    wheel_dofs : ndarray (4,)
        Indices of the wheel DOFs.
    """

    params: VehicleParameters
    single_rail: bool
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    gravity: np.ndarray
    wheel_offsets: np.ndarray
    wheel_dofs: np.ndarray

    dof_names = ("car_body_bounce", "car_body_pitch", "bogie1_bounce", "bogie1_pitch",
                 "bogie2_bounce", "bogie2_pitch", "wheel1", "wheel2", "wheel3", "wheel4")
    dof_units = ("m", "rad", "m", "rad", "m", "rad", "m", "m", "m", "m")

    @classmethod
    def build(cls, p: VehicleParameters, single_rail: bool = True) -> "TenDofVehicle":
        f = 0.5 if single_rail else 1.0
        Lc, Lt = p.half_bogie_spacing, p.half_wheelbase
        e = np.eye(10)
        # relative compressions s = a·z of the secondary (2) and primary (4) suspensions
        sec = [e[0] + Lc * e[1] - e[2], e[0] - Lc * e[1] - e[4]]
        pri = [e[2] + Lt * e[3] - e[6], e[2] - Lt * e[3] - e[7],
               e[4] + Lt * e[5] - e[8], e[4] - Lt * e[5] - e[9]]
        sides = 1.0 if single_rail else 2.0  # whole-track 2D model: both sides' suspension
        K = sides * _spring_matrix(sec + pri, [p.secondary_stiffness] * 2 + [p.primary_stiffness] * 4)
        C = sides * _spring_matrix(sec + pri, [p.secondary_damping] * 2 + [p.primary_damping] * 4)
        masses = f * np.array([p.car_body_mass, p.car_body_pitch_inertia, p.bogie_mass,
                               p.bogie_pitch_inertia, p.bogie_mass, p.bogie_pitch_inertia]
                              + [p.wheelset_mass] * 4)
        M = np.diag(masses)
        translational = np.array([1, 0, 1, 0, 1, 0, 1, 1, 1, 1], dtype=float)
        gravity = GRAVITY * masses * translational
        offsets = np.array([Lc + Lt, Lc - Lt, -Lc + Lt, -Lc - Lt])
        return cls(p, single_rail, M, C, K, gravity, offsets, np.arange(6, 10))

    @property
    def static_wheel_load(self) -> float:
        """Static load per wheel (N): total weight / 4 (statically determinate suspension)."""
        return float(self.gravity.sum() / 4.0)

    @property
    def span(self) -> float:
        """Distance between the outer axles (m)."""
        return float(self.wheel_offsets[0] - self.wheel_offsets[-1])


@dataclass(frozen=True)
class TrainVehicle:
    """Several 10-DOF cars running together: the vehicle side of the coupled system.

    The cars do not interact through couplers (vertical coupler forces are neglected, as in
    most vertical train–track models); they share the track. DOFs are the cars' 10 DOFs one
    car after the other; wheels are numbered along the train, 1 = the leading wheel of the
    leading car (docs/theory.md §3.5). A one-car train is the :class:`TenDofVehicle` itself
    (same matrices).

    Attributes
    ----------
    cars : tuple of TenDofVehicle
    axle_positions : ndarray (4 n_cars,)
        Distance of every wheel behind the leading wheel (m), increasing.
    M, C, K : ndarray (10 n_cars, 10 n_cars)
        Block-diagonal mass, damping and stiffness.
    gravity : ndarray (10 n_cars,)
    wheel_offsets : ndarray (4 n_cars,)
        Wheel x relative to the leading wheel (m): ``-axle_positions``.
    wheel_dofs : ndarray (4 n_cars,)
    car_of_wheel : ndarray (4 n_cars,)
        Car index (0 = leading car) of every wheel.
    """

    cars: tuple
    axle_positions: np.ndarray
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    gravity: np.ndarray
    wheel_offsets: np.ndarray
    wheel_dofs: np.ndarray
    car_of_wheel: np.ndarray

    @classmethod
    def build(cls, cars, single_rail: bool = True) -> "TrainVehicle":
        """Assemble a train from ``[(VehicleParameters, leading-axle offset behind the train's
        leading axle in m), …]`` (offsets increasing from 0; see :class:`train_presets.Train`)."""
        built = [TenDofVehicle.build(p, single_rail) for p, _ in cars]
        n = len(built)
        M, C, K = (np.zeros((10 * n, 10 * n)) for _ in range(3))
        for c, v in enumerate(built):
            sl = slice(10 * c, 10 * c + 10)
            M[sl, sl], C[sl, sl], K[sl, sl] = v.M, v.C, v.K
        axles = np.concatenate([float(off) + (v.wheel_offsets[0] - v.wheel_offsets) for v, (_, off) in zip(built, cars)])
        gravity = np.concatenate([v.gravity for v in built])
        wheel_dofs = np.concatenate([10 * c + v.wheel_dofs for c, v in enumerate(built)])
        return cls(tuple(built), axles, M, C, K, gravity, -axles, wheel_dofs, np.repeat(np.arange(n), 4))

    @property
    def n_cars(self) -> int:
        return len(self.cars)

    @property
    def n_dof(self) -> int:
        return 10 * self.n_cars

    @property
    def static_wheel_loads(self) -> np.ndarray:
        """Static load of every wheel (N): its car's weight / 4."""
        return np.repeat([v.static_wheel_load for v in self.cars], 4)

    @property
    def static_wheel_load(self) -> float:
        """Mean static wheel load (N) over the train."""
        return float(self.static_wheel_loads.mean())

    @property
    def span(self) -> float:
        """Distance between the leading and the last wheel (m)."""
        return float(self.axle_positions[-1])

    @property
    def dof_names(self) -> tuple:
        names = TenDofVehicle.dof_names
        if self.n_cars == 1:
            return names
        return tuple(f"car{c + 1}_{nm}" for c in range(self.n_cars) for nm in names)

    @property
    def dof_units(self) -> tuple:
        return TenDofVehicle.dof_units * self.n_cars


@dataclass(frozen=True)
class MovingLoads:
    """Constant point loads (N, downward) moving together; offsets (m) behind the first load."""

    loads: np.ndarray
    offsets: np.ndarray

    @property
    def wheel_offsets(self) -> np.ndarray:
        return -self.offsets

    @property
    def span(self) -> float:
        return float(self.offsets.max() - self.offsets.min())
