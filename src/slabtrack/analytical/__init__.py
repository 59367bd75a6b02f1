"""Layer 1: analytical reference solutions (infinite double beam, beam stacks, Timoshenko, semi-infinite and periodically supported beams).

The double-beam solution is re-exported here: ``slabtrack.analytical.DoubleBeam`` etc."""

from .double_beam import *  # noqa: F401,F403
from .double_beam import __all__  # noqa: F401
