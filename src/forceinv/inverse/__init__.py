"""Iterative force-consistent inversion (thesis sec. 5): accelerations -> (F_in, delta).

* :mod:`.target` -- the demand (:class:`Target`, eq. 80), weights, scaling, box,
  :func:`forward_target`;
* :mod:`.jacobian` -- residual/Jacobian evaluation, exact or eq. (81) finite differences;
* :mod:`.guess` -- the tire-law start point u(0);
* :mod:`.methods` -- the ten update rules of Table 7;
* :mod:`.solver` -- the prepared :class:`Solver` (one demand or a batch) and the one-shot
  :func:`solve`; outcome reasons;
* :mod:`.result` -- :class:`InverseResult` and :class:`BatchResult`;
* :mod:`.kernel` -- the compiled solve (one demand, many in one loop);
* :mod:`.lateral` -- the 1-D lateral-force inverse of Figs. 12-13.
"""

from forceinv.inverse.jacobian import exact_jacobian, fd_jacobian, friction_ellipse
from forceinv.inverse.lateral import (
                                      LateralResult,
                                      algebraic_steer,
                                      steer_for_curvature,
                                      steer_for_front_force,
                                      steer_for_lateral_accel,
)
from forceinv.inverse.methods import METHODS
from forceinv.inverse.one_shot import initial_input, solve
from forceinv.inverse.result import REASONS, BatchResult, InverseResult
from forceinv.inverse.solver import Solver
from forceinv.inverse.target import (
                                      DEFAULT_WEIGHTS,
                                      MIN_SPEED,
                                      Target,
                                      forward_target,
                                      input_box,
                                      input_scale,
                                      residual,
)

__all__ = ["DEFAULT_WEIGHTS", "METHODS", "MIN_SPEED", "REASONS", "BatchResult",
           "InverseResult", "LateralResult", "Solver", "Target", "algebraic_steer",
           "exact_jacobian", "fd_jacobian", "forward_target", "friction_ellipse",
           "initial_input", "input_box", "input_scale", "residual", "solve",
           "steer_for_curvature", "steer_for_front_force", "steer_for_lateral_accel"]
