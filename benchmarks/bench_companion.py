"""Cost of the quasi-static companion against a dynamic passage (paper case: 10-DOF vehicle,
80 km/h, 50 m zone + 25 m extensions, h = 0.25 m, dt = 1e-4 s, iid normal bed, CoV 0.3).

    .venv/bin/python benchmarks/bench_companion.py [--json benchmarks/results/companion.json]

Measured in one process, interleaved (best of 3), so the ratios are robust to the load of a
shared machine: seconds per sample of a dynamic lane group of 4 (``run_batch``), of the
companion at the observation points only (what the companion-only samples of a precision
run compute) and with the zone maxima (what every dynamic sample adds), and the companion-only
worker (``evaluate_companion``, inputs drawn included) on 1 000 samples.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from slabtrack.mc.evaluate import evaluate_companion, prepare
from slabtrack.solve.quasistatic import Companion
from slabtrack.solve.solver import run_batch

CFG = {"random": {"model": "iid", "distribution": "normal", "parameterisation": "paper", "sd": 1.005e7, "cov": 0.3}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    real = prepare(CFG, 100000, 0)
    model = real.model
    kb = np.stack([real.inputs(i)[0] for i in range(64)])
    comp = Companion(model)
    run_batch(model, kb[:4], record=False)
    comp.evaluate(kb[:4])
    evaluate_companion(CFG, np.arange(8), 0, 100000)
    best = {"dynamic": np.inf, "obs": np.inf, "zone": np.inf, "worker": np.inf}
    for _ in range(3):
        t = time.perf_counter(); run_batch(model, kb[:4], record=False); best["dynamic"] = min(best["dynamic"], (time.perf_counter() - t) / 4)
        t = time.perf_counter(); comp.evaluate(kb, zone=False); best["obs"] = min(best["obs"], (time.perf_counter() - t) / 64)
        t = time.perf_counter(); comp.evaluate(kb, zone=True); best["zone"] = min(best["zone"], (time.perf_counter() - t) / 64)
        t = time.perf_counter(); evaluate_companion(CFG, np.arange(1000, 2000), 0, 100000); best["worker"] = min(best["worker"], (time.perf_counter() - t) / 1000)
    res = {"n_steps": int(model.n_steps), "n_dof": int(model.mesh.n_dof), "seconds_per_sample": best,
           "ratio_dynamic_to_companion_obs": best["dynamic"] / best["obs"],
           "ratio_dynamic_to_companion_zone": best["dynamic"] / best["zone"],
           "ratio_dynamic_to_companion_worker": best["dynamic"] / best["worker"],
           "companion_only_1e5_samples_2_cores_s": 1e5 * best["worker"] / 2, "load": os.getloadavg()[0]}
    for k, v in best.items():
        print(f"{k:>8}: {1e3 * v:9.3f} ms per sample")
    print(f"dynamic / companion: obs {res['ratio_dynamic_to_companion_obs']:.0f}x, with zone maxima "
          f"{res['ratio_dynamic_to_companion_zone']:.0f}x, worker (inputs drawn) {res['ratio_dynamic_to_companion_worker']:.0f}x")
    print(f"1e5 companion-only samples on 2 cores: {res['companion_only_1e5_samples_2_cores_s']:.0f} s (load {res['load']:.2f})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
