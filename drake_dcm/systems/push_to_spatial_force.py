"""PushToSpatialForce: a world force on a body as the plant's applied spatial force."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

# distinct force values kept by the cache below: a push is zero, then one value, then zero
_MAX_CACHED = 16


class PushToSpatialForce(LeafSystem):
    """A force in the world frame applied at a body's centre of mass, in the form the
    MultibodyPlant's ``applied_spatial_force`` input takes.

    .. pydrake_system::

        name: PushToSpatialForce
        input_ports:
        - force
        output_ports:
        - spatial_forces

    Input ``force`` (3, world) [N]. Output ``spatial_forces``: an abstract list of one
    ExternallyAppliedSpatialForce on ``body``, at its default CoM (``p_BoBq_B``),
    with zero torque and the force as ``F_Bq_W``. A non-finite force entry is
    applied as zero.

    The plant evaluates the output at every step while the force is piecewise
    constant, so the lists are kept per distinct force value: a cache of the input's
    values (at most a few entries), not state.
    """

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
        force = np.where(np.isfinite(force), force, 0.0)
        key = force.tobytes()
        made = self._made.get(key)
        if made is None:
            if len(self._made) > _MAX_CACHED:
                self._made.clear()
            f = ExternallyAppliedSpatialForce()
            f.body_index = self._body.index()
            f.p_BoBq_B = self._p_BoBcm
            f.F_Bq_W = SpatialForce(np.zeros(3), force.copy())
            made = self._made[key] = [f]
        return made

    def _calc(self, context, output):
        output.set_value(self._forces(np.asarray(self.get_input_port(0).Eval(context))))
