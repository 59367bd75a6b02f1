"""CoV of the companion's observation-point deflections at h = 0.5, 0.25, 0.125 m for an iid and a field bed
(paper case, d = 0.4 m, bed CoV 0.3, paper parameterisation, 400 samples; docs/theory.md §13.5).

    .venv/bin/python benchmarks/mesh_dependence.py
"""
import numpy as np
from slabtrack.config.loader import load_config
from slabtrack.mc.evaluate import evaluate_companion
for model in ("iid", "field"):
    out = []
    for h in (0.5, 0.25, 0.125):
        rnd = {"model": model, "distribution": "normal", "parameterisation": "paper", "sd": 1.005e7, "cov": 0.3}
        if model == "field":
            rnd["correlation_length"] = 2.0
        cfg = load_config({"track": {"element_length": h, "slab": {"thickness": 0.4}}, "random": rnd})
        r = evaluate_companion(cfg, np.arange(400), 0, 400)
        out.append([np.std(r.summaries["qs_" + q], ddof=1) / np.mean(r.summaries["qs_" + q]) for q in ("obs_rail_displacement", "obs_slab_displacement")])
    print(model, np.round(np.array(out), 4).tolist())
