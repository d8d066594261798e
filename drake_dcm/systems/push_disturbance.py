"""PushDisturbance: a constant force applied over [start, start + duration).

Output port:
    force (3)  world force in N: ``force`` while start <= t < start + duration, else zero.
The force is a numeric parameter of the context (``set_force``), so it can be changed
in a running simulation and the output's cache follows. It is sampled by discrete
consumers at their update times, so with a 1 ms plant a 0.1 s push gives exactly 100
samples of the full force.
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def push_active(t: float, start: float, duration: float) -> bool:
    """Whether the push acts at time t: start <= t < start + duration. The small epsilon
    makes a push of duration D cover D / dt whole plant steps."""
    return start - 1e-9 <= t < start + duration - 1e-9


def force3(force) -> np.ndarray:
    f = np.zeros(3)
    f[:len(force)] = force
    if not np.all(np.isfinite(f)):
        raise ValueError(f"push.force: must be finite, got {list(force)}")
    return f


class PushDisturbance(LeafSystem):
    """The push (see the module docstring); the force is a numeric parameter.

    .. pydrake_system::

        name: PushDisturbance
        output_ports:
        - force
    """

    def __init__(self, force, start: float, duration: float):
        super().__init__()
        if start < 0 or duration < 0:
            raise ValueError("push: start and duration must be >= 0")
        self.start, self.duration = float(start), float(duration)
        self._force = self.DeclareNumericParameter(BasicVector(force3(force)))
        self._zero = np.zeros(3)
        self.DeclareVectorOutputPort("force", 3, self._calc)

    def set_force(self, context, force) -> None:
        context.get_mutable_numeric_parameter(self._force).SetFromVector(force3(force))

    def _calc(self, context, out):
        if push_active(context.get_time(), self.start, self.duration):
            out.SetFromVector(context.get_numeric_parameter(self._force).value())
        else:
            out.SetFromVector(self._zero)
