"""Gravity feed-forward of the simulated KRC (the controller compensates the arm's weight)."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem


class GravityFeedForward(LeafSystem):
    """Joint torques that hold a model against gravity: τ = −τ_g(q) [N·m].

    Input ``state`` ([q; v] of the model, rad and rad/s); output ``torque`` (nq).
    The model plant is owned by this system (a scratch context is used for evaluation only;
    nothing persistent lives outside the Context).
    """

    def __init__(self, model: MultibodyPlant):
        super().__init__()
        self._model = model
        self._scratch = model.CreateDefaultContext()
        n = model.num_positions()
        self._n = n
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("torque", BasicVector(n), self._calc)

    def _calc(self, context, output) -> None:
        x = self._state.Eval(context)
        q = np.asarray(x[: self._n])
        if not np.all(np.isfinite(q)):
            output.SetFromVector(np.zeros(self._n))
            return
        self._model.SetPositions(self._scratch, q)
        output.SetFromVector(-self._model.CalcGravityGeneralizedForces(self._scratch))
