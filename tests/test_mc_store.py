"""Monte Carlo store: layout, attributes, histories and the overwrite/resume rules."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import zarr

from slabtrack.base.errors import ConfigError
from slabtrack.mc import create_store, load_history, open_store, run_monte_carlo, store_info
from slabtrack.mc.confighash import config_diff, config_hash, flatten
from slabtrack.mc.store import FORMAT_KEY, FORMAT_VERSION

from toy_model import evaluate

N = 12
CONFIG = {"n_el": 5, "n_steps": 20, "fail": [2], "track": {"bed": {"k": 1.0e8, "cov": 0.3}}}


def run(path, config=CONFIG, n=N, **kwargs) -> Path:
    options = dict(evaluate=evaluate, executor="serial", progress=False)
    options.update(kwargs)
    return run_monte_carlo(config, n, path, **options)


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    return run(tmp_path_factory.mktemp("store") / "mc.zarr", history_indices=[1, 2, 7], seed=5)


def snapshot(path: Path) -> dict:
    """Every file below ``path`` with its bytes, to prove that nothing was touched."""
    return {p.relative_to(path): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_attributes_identify_the_run(store):
    attrs = zarr.open_group(store, mode="r").attrs.asdict()
    assert attrs[FORMAT_KEY] == FORMAT_VERSION
    canonical = json.dumps(CONFIG, sort_keys=True, separators=(",", ":"))
    assert attrs["config_hash"] == hashlib.sha256(canonical.encode()).hexdigest()
    assert attrs["config"] == CONFIG
    assert (attrs["root_seed"], attrs["n_samples"]) == (5, N)
    assert attrs["slabtrack_version"]
    assert attrs["history_indices"] == [1, 2, 7]


def test_open_store_gives_a_dataset_along_sample(store):
    ds = open_store(store)
    assert ds.sizes["sample"] == N and ds.sizes["element"] == 5
    assert list(ds.sample.values) == list(range(N))
    assert ds.done.dtype == bool and ds.done.all()
    assert ds.error.dtype == object and ds.error.values[2].startswith("FloatingPointError")
    assert ds.max_deflection.attrs == {"role": "summary", "units": "m"}
    assert ds.bed_stiffness.attrs == {"role": "input", "units": "N/m"}
    assert ds.seed.dtype == np.int64
    assert json.loads(ds.attrs["config"]) == CONFIG
    assert ds.attrs["root_seed"] == 5
    lazy = open_store(store, lazy=True)
    assert lazy.bed_stiffness.chunks is not None  # dask-backed
    for name in ds.variables:
        equal_nan = ds[name].dtype.kind == "f"
        assert np.array_equal(lazy[name].values, ds[name].values, equal_nan=equal_nan), name
    # plain xarray can read the store as well
    raw = xr.open_zarr(store, consolidated=False, mask_and_scale=False)
    assert np.array_equal(raw.bed_stiffness.values, ds.bed_stiffness.values)


def test_histories_are_kept_for_the_chosen_samples(store):
    info = store_info(store)
    assert info["histories"] == [1, 7]  # sample 2 failed
    history = load_history(store, 7)
    assert history.deflection.dims == ("time", "element")
    assert history.deflection.attrs["units"] == "m"
    direct = evaluate(CONFIG, np.array([7]), 5, N, frozenset({7})).histories[7]
    assert history.identical(direct)
    for index in (0, 2):
        with pytest.raises(ConfigError, match="no time history stored"):
            load_history(store, index)
    with pytest.raises(ConfigError, match=r"must be in \[0, 12\)"):
        load_history(store, 12)


def test_store_info(store):
    info = store_info(store)
    assert info["n_samples"] == N and info["root_seed"] == 5
    assert (info["n_done"], info["n_failed"], info["complete"]) == (N, 1, True)
    assert info["summaries"] == ["max_deflection", "mean_bed_stiffness", "rms_deflection"]
    assert info["inputs"] == ["bed_stiffness", "load_factor", "seed"]
    assert info["config_hash"] == config_hash(CONFIG)


def test_new_store_has_no_results_yet(tmp_path):
    path = create_store(tmp_path / "new.zarr", {"a": 1}, 7, 3)
    ds = open_store(path)
    assert list(ds.data_vars) == ["done", "error"]
    assert not ds.done.any() and list(ds.error.values) == [""] * 7
    assert store_info(path)["n_done"] == 0


def test_existing_store_is_not_overwritten_without_force(store):
    before = snapshot(store)
    with pytest.raises(ConfigError) as info:
        run(store, seed=5)
    message = str(info.value)
    assert str(store) in message
    assert "exists; use --force to overwrite or --resume to continue" in message
    with pytest.raises(ConfigError, match="exists"):
        create_store(store, CONFIG, N, 5)
    assert snapshot(store) == before


def test_force_replaces_a_store(tmp_path):
    path = run(tmp_path / "old.zarr", n=4, config={"n_el": 3, "n_steps": 5})
    create_store(path, {"other": True}, 9, 1, force=True)
    info = store_info(path)
    assert (info["n_samples"], info["n_done"], info["config"]) == (9, 0, {"other": True})
    assert info["summaries"] == []
    run(path, n=4, config={"n_el": 3, "n_steps": 5}, force=True)
    assert store_info(path)["n_done"] == 4
    assert not list(tmp_path.glob(".*creating*"))


def test_an_empty_directory_can_become_a_store(tmp_path):
    path = tmp_path / "empty"
    path.mkdir()
    run(path, n=3, config={"n_steps": 5})
    assert store_info(path)["complete"]


def test_a_directory_that_is_not_a_store_is_refused_and_kept(tmp_path):
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "notes.txt").write_text("precious")
    for call in (
        lambda: open_store(folder),
        lambda: store_info(folder),
        lambda: run(folder, resume=True),
        lambda: run(folder, force=True),
        lambda: create_store(folder, {}, 3, 0, force=True),
    ):
        with pytest.raises(ConfigError, match="not a slabtrack Monte Carlo store"):
            call()
    assert (folder / "notes.txt").read_text() == "precious"
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt"]
    with pytest.raises(ConfigError, match="does not exist"):
        open_store(tmp_path / "missing.zarr")


def test_resume_refuses_another_config_naming_the_keys(store):
    before = snapshot(store)
    changed = json.loads(json.dumps(CONFIG))
    changed["track"]["bed"]["k"] = 2.0e8
    changed["n_steps"] = 21
    with pytest.raises(ConfigError) as info:
        run(store, config=changed, seed=5, resume=True)
    message = str(info.value)
    assert info.value.key == "store" and "another configuration" in message and "\n" not in message
    assert "track.bed.k (stored 100000000.0, given 200000000.0)" in message
    assert "n_steps (stored 20, given 21)" in message
    assert "track.bed.cov" not in message
    with pytest.raises(ConfigError, match=r"n_samples = 13: store .* created with 12 samples"):
        run(store, n=13, seed=5, resume=True)
    with pytest.raises(ConfigError, match=r"seed = 6: store .* seed = 5"):
        run(store, seed=6, resume=True)
    assert snapshot(store) == before


def test_resume_of_a_missing_store_starts_it(tmp_path):
    path = run(tmp_path / "fresh.zarr", n=3, config={"n_steps": 5}, resume=True)
    assert store_info(path)["n_done"] == 3


def test_config_hash_and_diff():
    a = {"x": 1, "sub": {"b": [1, 2], "a": "s"}}
    b = {"sub": {"a": "s", "b": (1, 2)}, "x": 1}
    assert config_hash(a) == config_hash(b)
    assert config_hash(a) != config_hash(dict(a, x=1.0))
    assert flatten(a) == {"x": 1, "sub.b": [1, 2], "sub.a": "s"}
    assert config_diff(a, {"x": 2, "sub": {"b": [1, 2]}, "new": None}) == [
        ("new", "<missing>", None),
        ("sub.a", "s", "<missing>"),
        ("x", 1, 2),
    ]
    with pytest.raises(ConfigError, match="JSON-serialisable"):
        config_hash({"x": float("nan")})
    with pytest.raises(ConfigError, match="must be a dict"):
        config_hash([1, 2])
