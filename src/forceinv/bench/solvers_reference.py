"""Achievability reference of ``forceinv bench solvers`` (independent of the solvers
under test).

The forward model is evaluated on a dense grid over the input box; every
demand takes the best local minima of its weighted residual over the grid (up
to :data:`LOCAL_MINIMA`; every basin of the residual holds one) and those are
polished with ``scipy.optimize.least_squares`` (bounded, exact model
Jacobian).  The smallest weighted residual found is the demand's *reference
minimum* (eq. 80 residual, weights W).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.inverse.target import input_box, input_scale
from forceinv.vehicle import planar

LOCAL_MINIMA = 6
"""Local minima of the grid residual polished per demand."""


@njit(cache=True)
def _grid_accelerations(response, state, p, forces, steers, out):
    """out[i * n_steer + j] = y_hat(forces[i], steers[j]) (first three response rows)."""
    n_steer = steers.shape[0]
    for i in range(forces.shape[0]):
        for j in range(n_steer):
            r = response(state, forces[i], steers[j], p)
            k = i * n_steer + j
            out[k, 0] = r[0]
            out[k, 1] = r[1]
            out[k, 2] = r[2]


@njit(cache=True)
def _local_minima(grid, n_force, n_steer, targets, weights, keep, best_value, best_index):
    """Per target, the ``keep`` best local minima of the weighted residual over the grid.

    A node is a local minimum when no 4-neighbour is smaller; every basin of
    the residual contains one (up to the grid resolution), so polishing them
    all is a multi-start global search.  Unused slots hold (inf, -1).
    """
    distance = np.empty(n_force * n_steer)
    for t in range(targets.shape[0]):
        for g in range(grid.shape[0]):
            d0 = grid[g, 0] - targets[t, 0]
            d1 = grid[g, 1] - targets[t, 1]
            d2 = grid[g, 2] - targets[t, 2]
            distance[g] = math.sqrt(weights[0] * d0 * d0 + weights[1] * d1 * d1
                                    + weights[2] * d2 * d2)
        for k in range(keep):
            best_value[t, k] = np.inf
            best_index[t, k] = -1
        for i in range(n_force):
            for j in range(n_steer):
                g = i * n_steer + j
                value = distance[g]
                if ((i > 0 and distance[g - n_steer] < value)
                        or (i < n_force - 1 and distance[g + n_steer] < value)
                        or (j > 0 and distance[g - 1] < value)
                        or (j < n_steer - 1 and distance[g + 1] < value)):
                    continue
                if value >= best_value[t, keep - 1]:
                    continue
                k = keep - 1
                while k > 0 and best_value[t, k - 1] > value:
                    best_value[t, k] = best_value[t, k - 1]
                    best_index[t, k] = best_index[t, k - 1]
                    k -= 1
                best_value[t, k] = value
                best_index[t, k] = g


class _Problem:
    """The weighted, scaled least-squares residual of one demand, for scipy."""

    def __init__(self, model, p, state, y_star, weights, scale):
        self.model = model
        self.p = p
        self.state = state
        self.y_star = np.asarray(y_star, float)
        self.root_w = np.sqrt(np.asarray(weights, float))
        self.scale = np.asarray(scale, float)

    def _response(self, z):
        u = z * self.scale
        return self.model.response_packed(self.state, float(u[0]), float(u[1]), self.p)

    def fun(self, z):
        r = self._response(z)
        return self.root_w * (r[:3] - self.y_star)

    def jac(self, z):
        r = self._response(z)
        j = np.array([[r[planar.R_DVX_DF], r[planar.R_DVX_DSTEER]],
                      [r[planar.R_DVY_DF], r[planar.R_DVY_DSTEER]],
                      [r[planar.R_DR_DF], r[planar.R_DR_DSTEER]]])
        return self.root_w[:, None] * j * self.scale[None, :]


def _least_squares(problem, z0, lower, upper):
    from scipy.optimize import least_squares

    z0 = np.clip(z0, lower, upper)
    fit = least_squares(problem.fun, z0, jac=problem.jac, bounds=(lower, upper), method="trf",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    return fit.x, float(np.sqrt(np.sum(fit.fun ** 2)))


def reference_minimum(model, p, state, y_stars, weights, grid_size):
    """Reference minimum weighted residual per demand (grid + polished multi-start)."""
    lower, upper = input_box(model, p)
    scale = input_scale(model, p)
    forces = np.linspace(lower[0], upper[0], grid_size)
    steers = np.linspace(lower[1], upper[1], grid_size)
    grid = np.empty((grid_size * grid_size, 3))
    _grid_accelerations(model.response_packed, state, p, forces, steers, grid)
    force_of = np.repeat(forces, grid_size)
    steer_of = np.tile(steers, grid_size)
    w = np.asarray(weights, float)
    # Largest residual change between neighbouring nodes: a bound on the grid's resolution.
    cube = grid.reshape(grid_size, grid_size, 3)
    root_w = np.sqrt(w)
    step_f = np.sqrt(np.sum((np.diff(cube, axis=0) * root_w) ** 2, axis=2)).max()
    step_s = np.sqrt(np.sum((np.diff(cube, axis=1) * root_w) ** 2, axis=2)).max()
    resolution = float(step_f + step_s)
    best_value = np.empty((len(y_stars), LOCAL_MINIMA))
    best_index = np.empty((len(y_stars), LOCAL_MINIMA), dtype=np.int64)
    _local_minima(grid, grid_size, grid_size, np.ascontiguousarray(y_stars), w, LOCAL_MINIMA,
                  best_value, best_index)
    minimum = best_value[:, 0].copy()
    arg = np.empty((len(y_stars), 2))
    lower_z, upper_z = lower / scale, upper / scale
    polished = 0
    for t, y_star in enumerate(y_stars):
        g = best_index[t, 0]
        arg[t] = force_of[g], steer_of[g]
        if minimum[t] > 2.0 * resolution + 1e-6:
            continue  # no point of the box can come within tol of this demand
        problem = _Problem(model, p, state, y_star, w, scale)
        for k in range(LOCAL_MINIMA):
            if best_index[t, k] < 0 or best_value[t, k] > best_value[t, 0] + 2.0 * resolution:
                continue
            g = best_index[t, k]
            z, value = _least_squares(problem, np.array([force_of[g], steer_of[g]]) / scale,
                                      lower_z, upper_z)
            polished += 1
            if value < minimum[t]:
                minimum[t] = value
                arg[t] = z * scale
    return minimum, arg, {"grid": grid_size, "resolution": resolution, "n_polished": polished}
