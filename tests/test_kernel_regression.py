"""The paper's two-beam track through today's kernels reproduces the results of the hand-kept
kernels they replaced (commit 5bb83c2), recorded by benchmarks/make_kernel_regression.py: every
raw output of ``run_batch`` (records, envelopes, summaries, failure and iteration counts) for a
vehicle with irregularity and random bed and pad, two moving loads with the measured zone at
the mesh ends, and a two-car train with linearised contact, each through one lane group and
one scalar run. Tolerance 1e-9 of each output's largest magnitude per quantity (measured: every
output bit-identical; the general operator's envelopes, not used for this track, agreed to 5e-15)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("make_kernel_regression", ROOT / "benchmarks" / "make_kernel_regression.py")
gen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gen)
QUANTITY_AXIS = {"rec_obs": 1, "env_max": 0, "env_min": 0, "obs_max": 0, "summ": 0, "rec_z": 1, "rec_zdd": 1}
DATA = np.load(ROOT / "tests" / "data" / "kernel_regression.npz")


@pytest.mark.parametrize("lanes", [None, False])
@pytest.mark.parametrize("name", list(gen.CASES))
def test_paper_track_reproduces_the_replaced_kernels_to_1e9(name, lanes):
    got = gen.run_case(name, gen.CASES[name], lanes)
    assert got["status"].tolist() == [0] * 5
    for f in gen.FIELDS:
        ref = DATA[f"{name}/{f}"]
        x = got[f]
        if f in ("env_max", "env_min"):
            x = x[:ref.shape[0]]  # the paper's six zone quantities come first
        assert x.shape == ref.shape, f
        # one scale per quantity (a displacement is not compared on the scale of a moment)
        axis = QUANTITY_AXIS.get(f)
        parts = [(x, ref)] if axis is None else [(np.take(x, q, axis), np.take(ref, q, axis)) for q in range(ref.shape[axis])]
        for q, (xq, rq) in enumerate(parts):
            scale = np.max(np.abs(rq[np.isfinite(rq)]), initial=0.0)
            np.testing.assert_allclose(xq, rq, rtol=0, atol=1e-9 * max(scale, 1e-300), err_msg=f"{f}[{q}]")
