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
    """A force in the world frame applied to a body, in the form the MultibodyPlant's
    ``applied_spatial_force`` input takes.

    .. pydrake_system::

        name: PushToSpatialForce
        input_ports:
        - force
        - plant_state (with at_com)
        output_ports:
        - spatial_forces

    Input ``force`` (3, world) [N]. Output ``spatial_forces``: an abstract list of one
    ExternallyAppliedSpatialForce on ``body``, with zero torque and the force as
    ``F_Bq_W``, at the point Bq (``p_BoBq_B``):

    * ``at_com`` False: the body's default CoM;
    * ``at_com`` True: the point of the body that is at the whole robot's CoM c in the
      state of the ``plant_state`` input (q, v of ``plant``), ``p_BoBq_B = X_WB^-1 c``:
      the force then has no moment about c, like the push on the reduced model's point
      mass (eq. 1), and changes only the linear momentum.

    A non-finite force entry is applied as zero; with ``at_com``, a non-finite state drops
    the push (no point to place it at).

    The plant evaluates the output at every step while the force is piecewise
    constant, so without ``at_com`` the lists are kept per distinct force value: a cache
    of the input's values (at most a few entries), not state. With ``at_com`` a non-zero
    force is placed anew from the state at every evaluation (a scratch plant context).
    """

    def __init__(self, plant, body, at_com: bool = False):
        super().__init__()
        self._body = body
        self._p_BoBcm = body.default_com()
        self._made = {}
        self.DeclareVectorInputPort("force", 3)
        self._plant, self._ctx, self._state = plant, None, None
        if at_com:
            self._ctx = plant.CreateDefaultContext()
            self._state = self.DeclareVectorInputPort(
                "plant_state", plant.num_positions() + plant.num_velocities())
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc)

    def _make(self, force: np.ndarray, p_BoBq_B) -> list:
        f = ExternallyAppliedSpatialForce()
        f.body_index = self._body.index()
        f.p_BoBq_B = p_BoBq_B
        f.F_Bq_W = SpatialForce(np.zeros(3), force.copy())
        return [f]

    def _forces(self, force: np.ndarray) -> list:
        key = force.tobytes()
        made = self._made.get(key)
        if made is None:
            if len(self._made) > _MAX_CACHED:
                self._made.clear()
            made = self._made[key] = self._make(force, self._p_BoBcm)
        return made

    def _at_com(self, context, force: np.ndarray) -> list:
        p, ctx = self._plant, self._ctx
        q = np.asarray(self._state.Eval(context))[:p.num_positions()]
        if not np.all(np.isfinite(q)):
            return self._forces(np.zeros(3))
        p.SetPositions(ctx, q)
        c = p.CalcCenterOfMassPositionInWorld(ctx)
        p_BoBq_B = self._body.EvalPoseInWorld(ctx).inverse().multiply(c)
        if not np.all(np.isfinite(p_BoBq_B)):
            return self._forces(np.zeros(3))
        return self._make(force, p_BoBq_B)

    def _calc(self, context, output):
        force = np.asarray(self.get_input_port(0).Eval(context))
        force = np.where(np.isfinite(force), force, 0.0)
        if self._state is not None and np.any(force != 0.0):
            output.set_value(self._at_com(context, force))
        else:
            output.set_value(self._forces(force))
