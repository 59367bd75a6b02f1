"""Common random numbers across the cells of a study (docs/theory.md §13.3).

Sample i of every cell of a study draws its bed (and pad, irregularity) from
``sample_rng(seed, i, stream)`` with the study's one root seed, so every cell's sample i uses
the *same underlying standard-normal draws* z_i, whatever the cell's mean, CoV, thickness or
speed. What that means for the bed stiffness depends on what differs between two cells:

``identical``
    the same bed modulus per element (e.g. cells that differ only in speed, slab thickness,
    pad or vehicle parameters);
``transformed``
    the same z per element mapped through a different marginal (mean, CoV, distribution):
    ranks and the spatial pattern are the same, values differ monotonically;
``correlated``
    the same z, a different correlation model or length (``field``): the two beds are
    different fields built from the same white noise, positively correlated but not equal;
``lost``
    a different mesh (element length, track length or extension): element k of one cell is
    not element k of the other, and z has another length; the samples are still independent
    across indices, so the paired bootstrap remains valid, but it gains little over unpaired.

The paired interval (:func:`slabtrack.stats.multifidelity.paired_change`) is valid in every case: it
resamples the sample indices jointly, whatever the dependence between the cells; the
pairing only sets how much narrower it is than an unpaired comparison.
"""

from __future__ import annotations

__all__ = ["pairing", "PAIRING_KINDS", "shares_companion", "companion_groups", "COMPANION_FREE"]

PAIRING_KINDS = ("identical", "transformed", "correlated", "lost")

_MESH = ("length", "extension", "element_length")
_MARGINAL = ("mean", "sd", "cov", "distribution", "parameterisation", "floor", "floor_fraction")


def pairing(cfg_a: dict, cfg_b: dict) -> tuple[str, str]:
    """How sample i of two resolved configurations (same root seed) is paired.

    Returns
    -------
    (kind, reason) : (str, str)
        ``kind`` one of :data:`PAIRING_KINDS`; ``reason`` names the keys that set it.
    """
    ta, tb = cfg_a["track"], cfg_b["track"]
    mesh = [k for k in _MESH if ta.get(k) != tb.get(k)]
    ra, rb = cfg_a.get("random") or {}, cfg_b.get("random") or {}
    if mesh and (ra.get("model") in ("iid", "field") or rb.get("model") in ("iid", "field")):
        return "lost", "track." + ", track.".join(mesh) + " differ: other elements, other draws per element"
    if ra.get("model") != rb.get("model"):
        return "correlated", "random.model differs"
    spatial = sorted(k for k in set(ra) | set(rb) if k not in _MARGINAL and k != "pad" and ra.get(k) != rb.get(k))
    if spatial:
        return "correlated", "random." + ", random.".join(spatial) + " differ: other fields from the same white noise"
    marginal = sorted(k for k in _MARGINAL if ra.get(k) != rb.get(k))
    if marginal or (ra.get("pad") or {}) != (rb.get("pad") or {}):
        what = ["random." + k for k in marginal] + (["random.pad"] if (ra.get("pad") or {}) != (rb.get("pad") or {}) else [])
        return "transformed", ", ".join(what) + " differ: the same draws, another marginal"
    return "identical", "same random inputs per sample index"


#: Config keys (section, key) the observation-point companion does not depend on, apart from
#: the end of the passage (docs/theory.md §13.3): cells that differ only in these share it.
COMPANION_FREE = (("vehicle", "speed"),)


def _without_companion_free(cfg: dict) -> str:
    import copy

    from ..config.loader import config_to_json

    c = copy.deepcopy(cfg)
    for section, key in COMPANION_FREE:
        (c.get(section) or {}).pop(key, None)
    return config_to_json(c)


def shares_companion(cfg_a: dict, cfg_b: dict) -> bool:
    """Whether two resolved configurations (same root seed) can share one set of
    companion-only samples: they differ at most in :data:`COMPANION_FREE`, so sample i has
    the same bed, pads and static loads in both and the observation-point companion is the
    same function of them (bit-identical values, tests/test_pairing.py)."""
    return _without_companion_free(cfg_a) == _without_companion_free(cfg_b)


def companion_groups(cfgs) -> list[list[int]]:
    """Indices of ``cfgs`` grouped by :func:`shares_companion`, each group in the given order,
    the groups ordered by their first member."""
    groups: dict[str, list[int]] = {}
    for i, cfg in enumerate(cfgs):
        groups.setdefault(_without_companion_free(cfg), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])
