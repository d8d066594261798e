"""PushToSpatialForce: a world force on a body as the plant's applied spatial force."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class PushToSpatialForce(LeafSystem):
    """Input ``force`` (3, world) -> output ``spatial_forces`` (abstract list of one
    ExternallyAppliedSpatialForce on ``body`` at its centre of mass).

    The plant evaluates the output every step and the force is piecewise constant
    (zero, then the push): the list is built once per distinct force value."""

    def __init__(self, plant, body):
        super().__init__()
        self._body = body
        self._p_BoBcm = body.default_com()
        self._made = {}
        self.DeclareVectorInputPort("force", 3)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc)

    def _forces(self, force: np.ndarray) -> list:
        key = force.tobytes()
        made = self._made.get(key)
        if made is None:
            if len(self._made) > 16:
                self._made.clear()
            f = ExternallyAppliedSpatialForce()
            f.body_index = self._body.index()
            f.p_BoBq_B = self._p_BoBcm
            f.F_Bq_W = SpatialForce(np.zeros(3), force.copy())
            made = self._made[key] = [f]
        return made

    def _calc(self, context, output):
        output.set_value(self._forces(self.get_input_port(0).Eval(context)))
