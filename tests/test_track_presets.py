"""Track-type and train presets (track_presets, train_presets): static checks against physics and
published ranges (docs/track-types.md §6 and §7), not against numbers typed in."""

import numpy as np
import pytest

from slabtrack.analytical.beams import periodic_supports_static
from slabtrack.analytical.stack import BeamStack, stack_moving_load_response
from slabtrack.base.errors import ConfigError
from slabtrack.model import track_presets as tp
from slabtrack.model.train_presets import Train, ave_s103
from slabtrack.model.trackstack import Beam, Connection, TrackStack, build_stack, static_deflection
from slabtrack.model.vehicle import GRAVITY, PRESETS, TenDofVehicle

#: static wheel load of the ICE 3 / AVE S103 coach (single-rail vehicle): g (Mc + 2 Mt + 4 Mw) / 8
P0 = TenDofVehicle.build(PRESETS["ice3"]).static_wheel_load
#: rail deflection expected for slab track under a 75-85 kN wheel (docs/track-types.md §6)
W_RANGE = (0.8e-3, 1.6e-3)

PRESETS_3 = {"rheda2000": (tp.rheda2000, tp.RHEDA2000), "crts2": (tp.crts2, tp.CRTS2),
             "crts3": (tp.crts3, tp.CRTS3)}


def _elements_per_seat(data: tp.SlabTrackType) -> int:
    """Elements per rail seat: 4, or 6 where a slab joint (half-way between seats) must fall on a node."""
    return 4 if data.slab.segment_length is None else 6


def _model(stack: TrackStack, h: float, half_length: float = 60.0):
    n_half = int(round(half_length / h))
    return build_stack(stack, -n_half * h, h, 2 * n_half)


def _rail_deflection(stack, h, x):
    return static_deflection(_model(stack, h), [(0, x, P0)])[0]


def test_wheel_load_is_in_the_range_of_the_check():
    assert 75e3 <= P0 <= 85e3


@pytest.mark.parametrize("name", sorted(PRESETS_3))
@pytest.mark.parametrize("rail", ["euler-bernoulli", "timoshenko"])
def test_static_rail_deflection_lies_in_the_slab_track_range_and_above_the_rigid_base(name, rail):
    make, data = PRESETS_3[name]
    s = data.fastening.spacing
    h = s / _elements_per_seat(data)
    m = _model(make("discrete", rail), h)
    # the element size divides the fastening spacing: the supports are every s, on nodes
    assert abs(s / h - round(s / h)) < 1e-12
    assert np.allclose(np.diff(m.nodes[m.supports[0]]), s, rtol=0, atol=1e-9)
    for at, x in (("support", 0.0), ("midspan", 0.5 * s)):
        w = static_deflection(m, [(0, x, P0)])[0]
        assert W_RANGE[0] < w < W_RANGE[1], (name, rail, at, w)
        # any compliance below the rail seats can only add to the rail on the seats on a rigid base
        rigid = periodic_supports_static(data.rail.EI, data.fastening.stiffness, s, P0, at)
        assert w > rigid, (name, at)


@pytest.mark.parametrize("name", sorted(PRESETS_3))
def test_discrete_and_smeared_fastenings_agree_within_2_percent_and_bracket_each_other(name):
    make, data = PRESETS_3[name]
    s = data.fastening.spacing
    h = s / _elements_per_seat(data)
    disc, smear = _model(make("discrete"), h), _model(make("smeared"), h)
    for x, sign in ((0.0, -1), (0.5 * s, +1)):
        wd = static_deflection(disc, [(0, x, P0)])[0]
        ws = static_deflection(smear, [(0, x, P0)])[0]
        assert abs(wd / ws - 1) < 0.02, (name, x)
        # a load on a seat finds the rail stiffer than the smeared layer, a load between seats softer
        assert sign * (wd - ws) > 0, (name, x, wd, ws)


@pytest.mark.parametrize("name", ["rheda2000", "crts2"])
def test_smeared_continuous_presets_match_the_infinite_beam_stack_within_1_percent(name):
    make, data = PRESETS_3[name]
    st = make("smeared")
    ref = stack_moving_load_response(
        BeamStack(EI=[b.EI for b in st.beams], m=[b.mass for b in st.beams],
                  k=[float(c.stiffness) for c in st.connections], c=[0.0] * len(st.beams)),
        [0.0], 0.0, P0)["displacement"]
    m = _model(st, data.fastening.spacing / 4)
    for j in range(len(st.beams)):
        got = static_deflection(m, [(0, 0.0, P0)], beam=j, x=[0.0])[0]
        assert abs(got / ref[j, 0] - 1) < 0.01, (name, j)


def test_paper_preset_continuous_pads_match_the_double_beam_and_a_discrete_version_converges():
    st = tp.paper()
    ref = stack_moving_load_response(BeamStack(EI=[b.EI for b in st.beams], m=[b.mass for b in st.beams],
                                               k=[c.stiffness for c in st.connections], c=(0.0, 0.0)),
                                     [0.0], 0.0, P0)["displacement"][0, 0]
    w = _rail_deflection(st, 0.125, 0.0)
    assert abs(w / ref - 1) < 0.01
    assert W_RANGE[0] < w < W_RANGE[1]
    wd = _rail_deflection(tp.paper(fastening_spacing=0.625), 0.125, 0.0)
    assert wd < w and abs(wd / w - 1) < 0.02


def test_crts3_slab_joints_soften_the_track_where_the_load_stands_over_a_joint():
    data = tp.CRTS3
    s = data.fastening.spacing
    h = s / 6
    joint_x = 0.5 * s  # a joint lies half-way between two rail seats (SlabTrackType.stack)
    jointed = tp.crts3()
    m = _model(jointed, h)
    assert m.n_dof > 2 * len(jointed.beams) * m.nodes.size  # the joints add DOF pairs
    continuous = TrackStack((jointed.beams[0], Beam("slab", jointed.beams[1].EI, jointed.beams[1].mass),
                             jointed.beams[2]), jointed.connections)
    w_joint = _rail_deflection(jointed, h, joint_x)
    w_cont = _rail_deflection(continuous, h, joint_x)
    assert w_joint > w_cont
    # away from the joints (mid-slab, 2.835 m from the joint) the cut slab barely matters
    mid_slab = joint_x + 0.5 * data.slab.segment_length
    assert abs(_rail_deflection(jointed, h, mid_slab) / _rail_deflection(continuous, h, mid_slab) - 1) \
        < 0.5 * (w_joint / w_cont - 1)


@pytest.mark.parametrize("name", sorted(PRESETS_3))
def test_softer_formation_gives_a_softer_track(name):
    make, data = PRESETS_3[name]
    h = data.fastening.spacing / _elements_per_seat(data)
    ws = [_rail_deflection(make("smeared", formation_modulus=E), h, 0.0) for E in (60e6, 120e6, 240e6)]
    assert ws[0] > ws[1] > ws[2]


def test_per_rail_plates_are_half_of_the_full_section():
    for data in tp.TRACK_TYPES.values():
        for plate in (data.slab, data.base):
            b = plate.beam()
            assert 2 * b.EI == pytest.approx(plate.E * plate.width * plate.thickness**3 / 12, rel=1e-12)
            assert 2 * b.mass == pytest.approx(plate.density * plate.width * plate.thickness, rel=1e-12)


def test_bad_preset_options_name_the_key():
    with pytest.raises(ConfigError, match="track.fastenings"):
        tp.rheda2000("glued")
    with pytest.raises(ConfigError, match="track.rail.model"):
        tp.crts2(rail="bernoulli")
    with pytest.raises(ConfigError, match="track.formation.E"):
        tp.crts3(formation_modulus=-1.0)
    with pytest.raises(ConfigError, match="track.fastening_spacing"):
        tp.paper(fastening_spacing=0.0)
    # an element size that does not divide the fastening spacing is refused
    with pytest.raises(ConfigError, match="multiple of the element size"):
        _model(tp.rheda2000(), 0.2)


# ---------------------------------------------------------------------------------------
# train
# ---------------------------------------------------------------------------------------

def test_ave_s103_axles_increase_cars_do_not_overlap_and_loads_sum_to_the_weight():
    t = ave_s103()
    x = t.axle_positions()
    assert x.shape == (32,) and x[0] == 0.0
    assert np.all(np.diff(x) > 0)
    ext = t.car_extents()
    assert np.all(ext[1:, 0] >= ext[:-1, 1] - 1e-9)  # no two car bodies overlap
    assert np.all(t.coupling_distances() > 0)
    loads = t.static_axle_loads()
    assert loads.sum() == pytest.approx(GRAVITY * t.total_mass(), rel=1e-12)
    ml = t.moving_loads()
    assert ml.loads.sum() == pytest.approx(0.5 * GRAVITY * t.total_mass(), rel=1e-12)
    assert np.array_equal(ml.offsets, x)


def test_ave_s103_geometry_and_loads_match_the_published_unit():
    t = ave_s103()
    # overall length of the 8-car unit: 200 m (docs/track-types.md §7), given to the metre
    assert abs(t.length() - 200.0) < 0.5
    # axle loads: at most the 16 t quoted for the S103 and within 2 t of it for the heaviest car
    axle_t = t.static_axle_loads() / GRAVITY / 1e3
    assert axle_t.max() <= 16.0 and axle_t.max() > 14.0
    # the cars' axle loads are those of the single-rail vehicle model used by the solver
    for p, _ in t.cars:
        assert TenDofVehicle.build(p).static_wheel_load * 2 == pytest.approx(
            GRAVITY * (p.car_body_mass / 4 + p.bogie_mass / 2 + p.wheelset_mass), rel=1e-12)


def test_train_refuses_overlapping_cars_and_a_shifted_start():
    c = PRESETS["ice3"]
    with pytest.raises(ConfigError, match=r"cars\[1\]\.offset.*behind the last axle"):
        Train(((c, 0.0), (c, 10.0)))
    with pytest.raises(ConfigError, match=r"cars\[0\]\.offset"):
        Train(((c, 1.0),))
    with pytest.raises(ConfigError, match=r"car body starts"):
        Train(((c, 0.0), (c, 21.0)), overhangs=((2.0, 2.0), (2.0, 2.0)))
