"""Published slab-track types as :class:`~slabtrack.model.trackstack.TrackStack` presets (SI, per rail).

Each function returns the single-rail model of one track type: one rail, the rail fastenings
(discrete spring–dashpots at the rail-seat spacing, or smeared into a continuous layer), the slab,
the layers under it, and a Winkler bed on a rigid base. The parameter values, their sources and
every value that could not be confirmed in a source are listed in ``docs/track-types.md``; the
data classes below keep the geometry and material values as published (full track width) and
form the per-rail beam and layer values from them in one place:

* a plate of full width ``b``, thickness ``t``, modulus ``E`` and density ``rho`` carries, per
  rail, half of the full section: ``EI = E b t^3 / 24``, ``m = rho b t / 2``;
* an elastic interlayer (CA mortar, self-compacting concrete) of modulus ``E``, thickness ``t``
  and width ``b`` is a continuous layer of modulus ``k = E b / (2 t)`` per rail (uniaxial
  compression of the layer, no shear spreading);
* two concrete layers cast on each other (no elastic interlayer) are joined by the compression of
  their half thicknesses, ``1/k = t_u / (2 E_u b_u) + t_l / (2 E_l b_l)`` (full track), halved per
  rail; the beams do not act compositely (no shear connection), which is the flexible bound;
* the formation under the lowest plate is a Winkler bed from Vesić's (1961) formula
  ``k = 0.65 (E_s b^4 / (E I))^(1/12) E_s / (1 - nu_s^2)`` with the lowest plate's full width and
  full bending stiffness, halved per rail.

The functions take the formation modulus as an argument because it is a property of the site,
not of the track system (default: 120 MPa, see ``docs/track-types.md`` §1.6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..base.errors import ConfigError
from .trackstack import Beam, Connection, TrackStack

__all__ = ["RailSection", "Fastening", "Plate", "ElasticLayer", "Formation", "SlabTrackType",
           "UIC60", "CHN60", "RHEDA2000", "CRTS2", "CRTS3", "TRACK_TYPES",
           "paper", "rheda2000", "crts2", "crts3", "bonded_modulus", "vesic_modulus"]

#: Formation modulus used when none is given (Pa): top of the frost protection layer, see
#: docs/track-types.md §1.6.
DEFAULT_FORMATION_MODULUS = 120e6


@dataclass(frozen=True)
class RailSection:
    """A rail profile (one rail).

    Parameters
    ----------
    name : str
    E : float
        Young's modulus (Pa).
    I : float
        Second moment of area about the horizontal axis (m^4).
    mass : float
        Mass per length (kg/m).
    area : float
        Cross-section area (m^2).
    shear_coefficient : float
        Timoshenko shear coefficient kappa (-) for vertical bending.
    G : float
        Shear modulus (Pa).
    """

    name: str
    E: float
    I: float
    mass: float
    area: float
    shear_coefficient: float
    G: float

    @property
    def EI(self) -> float:
        """Bending stiffness (N m^2)."""
        return self.E * self.I

    @property
    def shear_stiffness(self) -> float:
        """``kappa G A`` (N)."""
        return self.shear_coefficient * self.G * self.area

    def beam(self, model: str = "euler-bernoulli") -> Beam:
        """The rail as a :class:`Beam` (``model``: "euler-bernoulli" or "timoshenko")."""
        if model == "euler-bernoulli":
            return Beam("rail", self.EI, self.mass)
        if model == "timoshenko":
            return Beam("rail", self.EI, self.mass, shear_stiffness=self.shear_stiffness)
        raise ConfigError("track.rail.model", model, 'must be "euler-bernoulli" or "timoshenko"')


@dataclass(frozen=True)
class Fastening:
    """Rail fastening system, per rail seat.

    Parameters
    ----------
    name : str
    stiffness : float
        Static vertical stiffness of one rail seat (N/m).
    damping : float
        Viscous damping of one rail seat (N s/m).
    spacing : float
        Rail-seat spacing (m).
    """

    name: str
    stiffness: float
    damping: float
    spacing: float

    def connection(self, mode: str = "discrete", offset: float = 0.0) -> Connection:
        """Discrete supports every ``spacing`` (at ``offset``), or the same seats smeared.

        Smeared: ``k = stiffness / spacing`` (N/m^2), ``c = damping / spacing`` (N s/m^2).
        """
        if mode == "discrete":
            return Connection(self.stiffness, self.damping, spacing=self.spacing, offset=offset)
        if mode == "smeared":
            return Connection(self.stiffness / self.spacing, self.damping / self.spacing)
        raise ConfigError("track.fastenings", mode, 'must be "discrete" or "smeared"')


@dataclass(frozen=True)
class Plate:
    """A concrete plate of the track (slab, base plate, hydraulically bonded layer), full width.

    Parameters
    ----------
    name : str
        "slab" or "base".
    width, thickness : float
        Full width and thickness (m).
    E : float
        Young's modulus (Pa).
    density : float
        kg/m^3.
    segment_length : float, optional
        Pitch of prefabricated slabs including the joint gap (m); None: continuous.
    """

    name: str
    width: float
    thickness: float
    E: float
    density: float
    segment_length: float | None = None

    @property
    def EI_full(self) -> float:
        """Bending stiffness of the full section (N m^2)."""
        return self.E * self.width * self.thickness**3 / 12.0

    def beam(self, joint_offset: float = 0.0) -> Beam:
        """Per-rail beam: half of the full section's ``EI`` and mass."""
        return Beam(self.name, 0.5 * self.EI_full, 0.5 * self.density * self.width * self.thickness,
                    segment_length=self.segment_length,
                    joint_offset=joint_offset if self.segment_length is not None else 0.0)


@dataclass(frozen=True)
class ElasticLayer:
    """An interlayer in uniaxial compression (CA mortar, self-compacting concrete).

    Parameters
    ----------
    name : str
    E : float
        Young's modulus (Pa).
    thickness, width : float
        m (width: the full loaded width).
    damping : float
        Per rail, N s/m^2.
    """

    name: str
    E: float
    thickness: float
    width: float
    damping: float = 0.0

    @property
    def modulus(self) -> float:
        """Per-rail layer modulus ``E b / (2 t)`` (N/m^2)."""
        return self.E * self.width / (2.0 * self.thickness)


@dataclass(frozen=True)
class Formation:
    """The formation under the lowest plate: an elastic half-space seen as a Winkler bed.

    Parameters
    ----------
    E : float
        Young's modulus of the formation (Pa).
    poisson : float
    damping : float
        Per rail, N s/m^2.
    """

    E: float
    poisson: float
    damping: float


def bonded_modulus(upper: Plate, lower: Plate) -> float:
    """Per-rail modulus (N/m^2) joining two plates cast on each other: their half thicknesses in compression."""
    flex = upper.thickness / (2 * upper.E * upper.width) + lower.thickness / (2 * lower.E * lower.width)
    return 0.5 / flex


def vesic_modulus(formation: Formation, plate: Plate) -> float:
    """Per-rail Winkler modulus (N/m^2) of ``formation`` under ``plate`` (Vesić 1961).

    ``k = 0.65 (E_s b^4 / (E I))^(1/12) E_s / (1 - nu^2)`` for the full plate (width ``b``,
    bending stiffness ``E I``), halved per rail.
    """
    Es, b = formation.E, plate.width
    k_full = 0.65 * (Es * b**4 / plate.EI_full) ** (1.0 / 12.0) * Es / (1.0 - formation.poisson**2)
    return 0.5 * k_full


@dataclass(frozen=True)
class SlabTrackType:
    """A slab-track system: rail, fastenings, slab, interlayer, optional base, formation.

    ``interlayer`` None: the slab is cast on the base (``bonded_modulus``). ``base`` None: the
    slab lies on the formation (through ``interlayer`` if given, in series with the bed).
    """

    name: str
    rail: RailSection
    fastening: Fastening
    slab: Plate
    interlayer: ElasticLayer | None
    base: Plate | None
    formation: Formation
    reference: str = "docs/track-types.md"

    def stack(self, fastenings: str = "discrete", rail: str = "euler-bernoulli",
              formation_modulus: float | None = None) -> TrackStack:
        """The single-rail :class:`TrackStack` of this track type.

        Parameters
        ----------
        fastenings : {"discrete", "smeared"}
            Rail seats as discrete supports (a fastening at x = 0, then every ``spacing``) or
            smeared into a continuous layer.
        rail : {"euler-bernoulli", "timoshenko"}
        formation_modulus : float, optional
            Young's modulus of the formation (Pa); default ``self.formation.E``.

        Notes
        -----
        A segmented slab gets its joints half-way between two rail seats (joint at
        ``spacing / 2``), so that no fastening falls on a joint.
        """
        form = self.formation
        if formation_modulus is not None:
            if not (math.isfinite(formation_modulus) and formation_modulus > 0):
                raise ConfigError("track.formation.E", formation_modulus, "must be finite and > 0 Pa")
            form = Formation(formation_modulus, form.poisson, form.damping)
        lowest = self.base if self.base is not None else self.slab
        k_bed = vesic_modulus(form, lowest)
        slab = self.slab.beam(joint_offset=0.5 * self.fastening.spacing)
        beams = [self.rail.beam(rail), slab]
        cons = [self.fastening.connection(fastenings)]
        if self.base is not None:
            if self.interlayer is not None:
                cons.append(Connection(self.interlayer.modulus, self.interlayer.damping))
            else:
                cons.append(Connection(bonded_modulus(self.slab, self.base), 0.0))
            beams.append(self.base.beam())
            cons.append(Connection(k_bed, form.damping))
        else:
            if self.interlayer is not None:  # interlayer in series with the bed
                k_il = self.interlayer.modulus
                cons.append(Connection(k_il * k_bed / (k_il + k_bed), form.damping))
            else:
                cons.append(Connection(k_bed, form.damping))
        return TrackStack(tuple(beams), tuple(cons))


# ---------------------------------------------------------------------------------------
# data (docs/track-types.md: sources, and every value that is not confirmed)
# ---------------------------------------------------------------------------------------

#: 60E1 (UIC60), EN 13674-1 section values (docs/track-types.md §1.1).
UIC60 = RailSection("60E1", E=210e9, I=3038.3e-8, mass=60.21, area=76.70e-4, shear_coefficient=0.4,
                    G=80.8e9)
#: Chinese 60 kg/m rail (CHN60), docs/track-types.md §1.1.
CHN60 = RailSection("CHN60", E=2.059e11, I=3.217e-5, mass=60.64, area=77.45e-4,
                    shear_coefficient=0.5329, G=80.8e9)

#: Formation (docs/track-types.md §1.6): top of the frost protection layer / subgrade surface.
_FORMATION = Formation(E=DEFAULT_FORMATION_MODULUS, poisson=0.3, damping=3.115e4 / 0.6)

_G = 9.81
RHEDA2000 = SlabTrackType(
    "Rheda 2000",
    rail=UIC60,
    fastening=Fastening("Vossloh System 300", stiffness=22.5e6, damping=5.0e4, spacing=0.65),
    slab=Plate("slab", width=3.2, thickness=0.24, E=34e9, density=25e3 / _G),
    interlayer=None,
    base=Plate("base", width=3.8, thickness=0.30, E=17.87e9, density=24e3 / _G),
    formation=_FORMATION,
)

CRTS2 = SlabTrackType(
    "CRTS II",
    rail=CHN60,
    fastening=Fastening("WJ-8", stiffness=4.0e7, damping=5.0e4, spacing=0.65),
    slab=Plate("slab", width=2.55, thickness=0.20, E=3.6e10, density=2500.0),
    interlayer=ElasticLayer("CA mortar", E=8.0e9, thickness=0.03, width=2.55, damping=8.3e4),
    base=Plate("base", width=2.95, thickness=0.30, E=3.0e10, density=2500.0),
    formation=_FORMATION,
)

CRTS3 = SlabTrackType(
    "CRTS III",
    rail=CHN60,
    fastening=Fastening("WJ-8B", stiffness=4.0e7, damping=5.0e4, spacing=0.63),
    # slab and self-compacting concrete act as one plate (bonded by the U-shaped rebars):
    # 0.20 m slab + 0.09 m SCC, pitch 5.6 m + 0.07 m joint gap = 9 rail seats
    slab=Plate("slab", width=2.5, thickness=0.29, E=3.6e10, density=2500.0, segment_length=5.67),
    interlayer=None,
    base=Plate("base", width=3.1, thickness=0.30, E=3.15e10, density=2500.0),
    formation=_FORMATION,
)

TRACK_TYPES = {"rheda2000": RHEDA2000, "crts2": CRTS2, "crts3": CRTS3}


def paper(fastening_spacing: float | None = None, bed_stiffness: float = 5.04e8) -> TrackStack:
    """The paper's track (Mehrali et al., Table 2), single rail: rail on a pad layer on a slab on a bed.

    Parameters
    ----------
    fastening_spacing : float, optional
        None (default): the continuous pad layer of the paper (k1 = 40e6 N/m^2,
        c1 = 6.3e3 N s/m^2). A spacing s (m): the same pads as discrete rail seats of
        ``k1 s`` (N/m) and ``c1 s`` (N s/m) every s (the paper gives no spacing).
    bed_stiffness : float
        Winkler modulus of the bed (N/m^2 per rail); default the Table 1 mean read as N/m^2
        (docs/theory.md §11.1).

    See docs/track-types.md §2.
    """
    rail = Beam("rail", 6.65e6, 60.34)
    slab = Beam("slab", 233.3e6, 3500.0)
    k1, c1 = 40e6, 6.3e3
    if fastening_spacing is None:
        pads = Connection(k1, c1)
    else:
        if not fastening_spacing > 0:
            raise ConfigError("track.fastening_spacing", fastening_spacing, "must be > 0 m")
        pads = Connection(k1 * fastening_spacing, c1 * fastening_spacing, spacing=fastening_spacing)
    if not bed_stiffness > 0:
        raise ConfigError("track.bed_stiffness", bed_stiffness, "must be > 0 N/m^2")
    return TrackStack((rail, slab), (pads, Connection(bed_stiffness, 41.8e3)))


def rheda2000(fastenings: str = "discrete", rail: str = "euler-bernoulli",
              formation_modulus: float | None = None) -> TrackStack:
    """Rheda 2000: bi-block sleepers cast in a continuous slab on a hydraulically bonded layer.

    Rail 60E1 on Vossloh System 300 at 0.65 m; slab and HBL as two bonded beams on the
    formation. Arguments as :meth:`SlabTrackType.stack`. See docs/track-types.md §3.
    """
    return RHEDA2000.stack(fastenings, rail, formation_modulus)


def crts2(fastenings: str = "discrete", rail: str = "euler-bernoulli",
          formation_modulus: float | None = None) -> TrackStack:
    """CRTS II: longitudinally connected (continuous) precast slabs on CA mortar on a concrete base.

    Arguments as :meth:`SlabTrackType.stack`. See docs/track-types.md §4.
    """
    return CRTS2.stack(fastenings, rail, formation_modulus)


def crts3(fastenings: str = "discrete", rail: str = "euler-bernoulli",
          formation_modulus: float | None = None) -> TrackStack:
    """CRTS III: 5.6 m precast slabs bonded to self-compacting concrete, on a concrete base.

    The slab is cut into segments (joints half-way between rail seats, no dowels).
    Arguments as :meth:`SlabTrackType.stack`. See docs/track-types.md §5.
    """
    return CRTS3.stack(fastenings, rail, formation_modulus)
