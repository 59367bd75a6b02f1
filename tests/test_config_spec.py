"""The typed configuration (config/spec.py, config/study.py): derived once from the resolved dict,
deterministic, frozen, and what the Monte Carlo evaluation draws its inputs from."""

import copy
import dataclasses
import tomllib

import numpy as np
import pytest

from slabtrack.base.canonical import canonical_json
from slabtrack.config.loader import load_config, preset_text, vehicle_cars
from slabtrack.config.spec import RunSpec, resolve, run_spec
from slabtrack.config.study import StudySpec, resolve_study
from slabtrack.config.track import fastening_cells, track_stack
from slabtrack.inputs.bed import StiffnessSampler, StiffnessSpec
from slabtrack.study import grid


def _paper_mc():
    return load_config(tomllib.loads(preset_text("paper-mc")))


def test_run_spec_holds_the_resolved_values_and_leaves_the_dict_unchanged():
    cfg = _paper_mc()
    before = canonical_json(cfg)
    spec = run_spec(cfg)
    assert canonical_json(cfg) == before and spec.config is cfg
    tr = cfg["track"]
    assert spec.track.stack == track_stack(cfg) and spec.track.double_beam and spec.track.type == "double_beam"
    assert spec.track.mesh.x_left == -tr["extension"] and spec.track.mesh.element_length == tr["element_length"]
    assert spec.track.mesh.n_elements * tr["element_length"] == pytest.approx(tr["length"] + 2 * tr["extension"])
    assert spec.vehicle.cars == tuple(vehicle_cars(cfg)) and spec.vehicle.loads is None
    assert spec.vehicle.speed == cfg["vehicle"]["speed"] and spec.solver.dt == cfg["solver"]["dt"]
    assert spec.output.observation_points == tuple(cfg["output"]["observation_points"])
    assert spec.random.bed == StiffnessSpec.from_dict({k: v for k, v in cfg["random"].items() if k != "pad"})
    assert spec.random.pad is None and spec.irregularity is None


def test_run_spec_is_deterministic_frozen_and_resolve_is_load_then_type(tmp_path):
    cfg = _paper_mc()
    assert run_spec(cfg) == run_spec(copy.deepcopy(cfg))
    path = tmp_path / "c.toml"
    path.write_text(preset_text("paper-mc"))
    assert resolve(path) == run_spec(cfg)
    spec = run_spec(cfg)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.solver.dt = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.track = None
    assert isinstance(spec, RunSpec)


def test_moving_loads_and_a_train_are_typed_as_such():
    ml = run_spec(load_config({"vehicle": {"type": "moving_load", "load": [80e3, 60e3], "load_offsets": [0.0, 2.5]}}))
    assert ml.vehicle.cars == () and np.array_equal(ml.vehicle.loads.loads, [80e3, 60e3])
    two = run_spec(load_config({"vehicle": {"cars": 2, "coupling_distance": 4.9}}))
    (p0, o0), (p1, o1) = two.vehicle.cars
    assert o0 == 0.0 and o1 == pytest.approx(2 * (p0.half_bogie_spacing + p0.half_wheelbase) + 4.9)


def test_the_evaluation_draws_the_rail_seats_from_the_spec_one_value_per_seat():
    from slabtrack.mc.evaluate import Realisation

    # the double beam: the realisation's samplers are the spec's
    cfg = load_config({**tomllib.loads(preset_text("paper-mc")), "random": {"cov": 0.2, "pad": {"cov": 0.1}}})
    real = Realisation(cfg, 8, 3)
    spec = run_spec(cfg)
    assert real.bed.spec == spec.random.bed and real.pad.spec == spec.random.pad
    k_bed, k_pad, _ = real.inputs(5)
    ref = StiffnessSampler(spec.random.bed, real.model.mesh.edges, 8, 3, "bed").sample(5)
    assert np.array_equal(k_bed, ref)
    # discrete seats: the pad spec is per seat (N/m) on the seats' cells
    seats = load_config({"track": {"type": "rheda2000", "element_length": 0.1625, "length": 52.0, "extension": 26.0},
                         "random": {"pad": {"cov": 0.2, "model": "iid"}}})
    s = run_spec(seats)
    assert np.array_equal(s.random.pad_cells, fastening_cells(seats))
    draw = StiffnessSampler(s.random.pad, s.random.pad_cells, 4, 0, "pad").sample(1)
    assert draw.size == s.random.pad_cells.size - 1 == 161  # 104 m of track, a seat every 0.65 m
    assert abs(draw.mean() / s.random.pad.mean - 1) < 4 * 0.2 / np.sqrt(draw.size)


def test_a_study_file_resolves_to_a_typed_study_spec_through_one_function():
    assert grid.load_study is resolve_study and grid.Study is StudySpec
    st = resolve_study("paper-table3")
    assert isinstance(st, StudySpec)
    assert st.keys and st.shape == tuple(len(v) for v in st.values)
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.n_samples = 3
