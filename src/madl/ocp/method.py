"""Which solver runs an optimal control problem (the *how*; the problem itself is :class:`~madl.ocp.problem.OcpSpec`)."""

from __future__ import annotations

import enum

__all__ = ["Method"]


class Method(enum.Enum):
    """The two transcriptions of the same problem."""

    INDIRECT = "indirect"  # Pontryagin's principle, a collocated two-point boundary-value problem (the paper's)
    DIRECT = "direct"  # direct collocation, an NLP solved by IPOPT
