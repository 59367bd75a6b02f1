"""Multi-car trains: 10-DOF cars at their positions along the train (sources: docs/track-types.md §7).

A :class:`Train` is a sequence of cars, each a :class:`~slabtrack.model.vehicle.VehicleParameters`
with the distance of the car's leading axle behind the train's leading axle, and optionally the
car-body overhangs beyond the outer axles (to check that car bodies do not overlap and to give
the train length). Within a car the axles lie at ``0, 2 L_t, 2 L_c, 2 (L_c + L_t)`` behind its
leading axle (``vehicle.TenDofVehicle``: wheel offsets ``L_c + L_t, L_c - L_t, -L_c + L_t,
-L_c - L_t`` from the car-body centre).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..base.errors import ConfigError
from .vehicle import GRAVITY, PRESETS, MovingLoads, VehicleParameters

__all__ = ["Train", "ave_s103", "TRAINS"]

_TOL = 1e-9


def _axles_behind_leading(p: VehicleParameters) -> np.ndarray:
    """Axle positions (m) of one car behind its leading axle, shape (4,)."""
    lc, lt = p.half_bogie_spacing, p.half_wheelbase
    return np.array([0.0, 2 * lt, 2 * lc, 2 * (lc + lt)])


@dataclass(frozen=True)
class Train:
    """A train of 10-DOF cars.

    Parameters
    ----------
    cars : tuple of (VehicleParameters, float)
        Each car and the distance (m) of its leading axle behind the train's leading axle; the
        first car's offset is 0, the others increase.
    overhangs : tuple of (float, float), optional
        Per car, the car-body length (m) ahead of its leading axle and behind its last axle
        (coupler planes included); None: not given.
    name, source : str

    Raises
    ------
    ConfigError
        No cars, a first offset other than 0, a car whose leading axle is not behind the previous
        car's last axle, negative overhangs, or car bodies that overlap.
    """

    cars: tuple
    overhangs: tuple | None = None
    name: str = ""
    source: str = ""

    def __post_init__(self):
        if len(self.cars) == 0:
            raise ConfigError("train.cars", 0, "needs at least one car")
        offsets = [float(o) for _, o in self.cars]
        if abs(offsets[0]) > _TOL:
            raise ConfigError("train.cars[0].offset", offsets[0], "must be 0 (the train's leading axle)")
        for i in range(1, len(self.cars)):
            last = offsets[i - 1] + _axles_behind_leading(self.cars[i - 1][0])[-1]
            if not offsets[i] > last + _TOL:
                raise ConfigError(f"train.cars[{i}].offset", offsets[i],
                                  f"must lie behind the last axle of car {i - 1} (at {last:g} m)")
        if self.overhangs is not None:
            if len(self.overhangs) != len(self.cars):
                raise ConfigError("train.overhangs", len(self.overhangs), f"needs one (front, rear) pair per car ({len(self.cars)})")
            for i, (front, rear) in enumerate(self.overhangs):
                if not (front >= 0 and rear >= 0):
                    raise ConfigError(f"train.overhangs[{i}]", (front, rear), "must be >= 0 m")
            ext = self.car_extents()
            for i in range(1, len(self.cars)):
                if ext[i, 0] < ext[i - 1, 1] - 1e-6:
                    raise ConfigError(f"train.cars[{i}].offset", offsets[i],
                                      f"car body starts at {ext[i, 0]:g} m, before the end of car {i - 1} at {ext[i - 1, 1]:g} m")

    @property
    def n_cars(self) -> int:
        return len(self.cars)

    def axle_positions(self) -> np.ndarray:
        """Distances (m) of all axles behind the train's leading axle, shape (4 n_cars,), increasing."""
        return np.concatenate([o + _axles_behind_leading(p) for p, o in self.cars])

    def static_axle_loads(self) -> np.ndarray:
        """Static load of each axle, both wheels (N), shape (4 n_cars,), in ``axle_positions`` order.

        Per car ``g (M_c / 4 + M_t / 2 + M_w)`` on each axle: the suspension is statically
        determinate and symmetric (bogies at equal distances from the car-body centre).
        """
        return np.concatenate([np.full(4, GRAVITY * (p.car_body_mass / 4 + p.bogie_mass / 2 + p.wheelset_mass))
                               for p, _ in self.cars])

    def total_mass(self) -> float:
        """Mass of the train (kg): per car ``M_c + 2 M_t + 4 M_w``."""
        return float(sum(p.car_body_mass + 2 * p.bogie_mass + 4 * p.wheelset_mass for p, _ in self.cars))

    def coupling_distances(self) -> np.ndarray:
        """Distance (m) from the last axle of each car to the first axle of the next, shape (n_cars - 1,)."""
        pos = self.axle_positions().reshape(-1, 4)
        return pos[1:, 0] - pos[:-1, -1]

    def car_extents(self) -> np.ndarray:
        """Front and rear end of each car body (m behind the train's leading axle), shape (n_cars, 2)."""
        if self.overhangs is None:
            raise ConfigError("train.overhangs", None, "are needed for the car extents")
        pos = self.axle_positions().reshape(-1, 4)
        oh = np.asarray(self.overhangs, dtype=float)
        return np.stack([pos[:, 0] - oh[:, 0], pos[:, -1] + oh[:, 1]], axis=1)

    def length(self) -> float:
        """Length of the train over the car bodies (m)."""
        ext = self.car_extents()
        return float(ext[-1, 1] - ext[0, 0])

    def moving_loads(self, single_rail: bool = True) -> MovingLoads:
        """The train's static axle loads as constant moving loads (per wheel if ``single_rail``)."""
        f = 0.5 if single_rail else 1.0
        return MovingLoads(f * self.static_axle_loads(), self.axle_positions())


def ave_s103() -> Train:
    """AVE S103 / ICE 3 / Velaro E, one 8-car unit (Goicolea 2014, via TTB-2D; docs/track-types.md §7).

    Cars 1, 2, 3, 6, 7, 8 are the ``ice3`` vehicle preset (Goicolea's coaches C1, C2,3,6,7 and C8
    share the mechanical values); cars 4 and 5 have a lighter body (41 200 kg,
    1 687 552 kg m^2) and a bogie pitch inertia of 1 372 kg m^2. All cars: bogie centres 17.375 m
    apart, wheelbase 2.5 m; car body 3.7 m beyond each bogie centre between cars and 4.76 m at
    the train ends, so consecutive leading axles are 24.775 m apart and the coupling distance
    (last axle to next first axle) is 4.9 m.
    """
    c = PRESETS["ice3"]
    c45 = replace(c, car_body_mass=41200.0, car_body_pitch_inertia=1687552.0, bogie_pitch_inertia=1372.0,
                  source="AVE S103 coaches C4,5: Goicolea (2014) via TTB-2D (Cantero 2022); other values as ice3.")
    end_overhang, inner_overhang = 4.76 - c.half_wheelbase, 3.7 - c.half_wheelbase
    pitch = 2 * c.half_bogie_spacing + 2 * 3.7  # leading axle to leading axle (m)
    kinds = [c, c, c, c45, c45, c, c, c]
    cars = tuple((p, i * pitch) for i, p in enumerate(kinds))
    overhangs = tuple((end_overhang if i == 0 else inner_overhang, end_overhang if i == 7 else inner_overhang)
                      for i in range(8))
    return Train(cars, overhangs, name="AVE S103 (8 cars)",
                 source="Goicolea (2014), Simplified mechanical description of AVE S-103 - ICE3 Velaro E, "
                        "oa.upm.es/43946, as transcribed in TTB-2D (Cantero 2022)")


#: Train presets by name.
TRAINS = {"ave_s103": ave_s103}
