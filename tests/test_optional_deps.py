"""dask and distributed are optional (``slabtrack[dask]``): without them the dask features
fail with a one-line ConfigError that says what to install."""

from __future__ import annotations

import sys

import pytest

from slabtrack.base.errors import ConfigError


def test_dask_executor_without_distributed_says_what_to_install(monkeypatch):
    from slabtrack.mc import executors

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'slabtrack\[dask\]'") as exc:
        with executors.make_executor("dask", workers=1):
            pass
    assert "\n" not in str(exc.value)
