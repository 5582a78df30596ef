"""Nonlinear model-predictive control (CasADi + IPOPT) on the equivalent-curvature model.

The model is the robot's kinematics in (u, c), (16)-(18), with speed and curvature as states
driven by their rates, so that the bounds on u, c and their rates are all constraints:

.. math::
    x' = u \\cos\\phi, \\quad y' = u \\sin\\phi, \\quad \\phi' = u c, \\quad u' = a, \\quad c' = \\sigma

with ``|u| <= u_max`` (``0 <= u`` in the forward class), ``|c| <= c_max``, ``|a| <= a_max``
[m/s^2] and ``|sigma| <= sigma_max`` [1/(m s)]. The horizon has ``horizon`` steps of the env's
own step (20 Hz by default), integrated with RK4 and solved by IPOPT in multiple shooting,
warm-started from the previous solution shifted by one step, as in safe-control-gym's
``MPC`` controller. Each step the policy sends the first step's (u, c) and records how long
IPOPT took in ``solve_seconds`` (one entry per solve) for the benchmark to report.

* :class:`MPCParking` (CFRParking-v1): stage and terminal cost on the goal-frame pose.
* :class:`MPCPath` (CFRPathFollow-v1): stage cost on the distance to the reference point moving
  at ``s_des`` along the observed path preview, and on ``u - s_des``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, FloatArray, positive

MOTION_CLASSES = ("forward", "reversing")


def _casadi() -> Any:
    try:
        import casadi
    except ImportError as exc:  # an optional extra
        raise ImportError("the MPC policies need CasADi: pip install 'cfr-gym[plan]'") from exc
    return casadi


class _Solver:
    """The multiple-shooting NLP over ``horizon`` steps of ``dt`` [s] with a parametrised cost.

    Decision variables: states ``Z`` (5 x (N+1)) and rates ``V`` (2 x N). Parameters: the initial
    state (5), then ``reference`` parameters of the cost built by ``cost(Z, V, P)``.
    """

    def __init__(self, dt: float, horizon: int, bounds: dict[str, float], n_ref: int, cost: Any) -> None:
        ca = _casadi()
        self.N = horizon
        self.dt = dt
        z, v = ca.SX.sym("z", 5), ca.SX.sym("v", 2)
        rhs = ca.vertcat(z[3] * ca.cos(z[2]), z[3] * ca.sin(z[2]), z[3] * z[4], v[0], v[1])
        f = ca.Function("f", [z, v], [rhs])
        k1 = f(z, v)
        k2 = f(z + dt / 2 * k1, v)
        k3 = f(z + dt / 2 * k2, v)
        k4 = f(z + dt * k3, v)
        step = ca.Function("step", [z, v], [z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        Z, V = ca.SX.sym("Z", 5, horizon + 1), ca.SX.sym("V", 2, horizon)
        P = ca.SX.sym("P", 5 + n_ref)
        g = [Z[:, 0] - P[:5]]
        for k in range(horizon):
            g.append(Z[:, k + 1] - step(Z[:, k], V[:, k]))
        w = ca.vertcat(ca.reshape(Z, -1, 1), ca.reshape(V, -1, 1))
        nlp = {"x": w, "p": P, "f": cost(Z, V, P), "g": ca.vertcat(*g)}
        options = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": 60,
                   "ipopt.warm_start_init_point": "yes", "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4}  # fmt: skip
        self.solver = ca.nlpsol("mpc", "ipopt", nlp, options)
        inf = math.inf
        z_low = [-inf, -inf, -inf, bounds["u_low"], -bounds["c_max"]]
        z_high = [inf, inf, inf, bounds["u_max"], bounds["c_max"]]
        v_low = [-bounds["a_max"], -bounds["sigma_max"]]
        v_high = [bounds["a_max"], bounds["sigma_max"]]
        self.lbx = np.concatenate([np.tile(z_low, horizon + 1), np.tile(v_low, horizon)])
        self.ubx = np.concatenate([np.tile(z_high, horizon + 1), np.tile(v_high, horizon)])
        self.n_z = 5 * (horizon + 1)
        self.guess: FloatArray | None = None

    def seed_guess(self, states: FloatArray) -> None:
        """Start the next solve from ``states`` ``(N+1, 5)`` (rates from their differences)."""
        rates = np.diff(states[:, 3:5], axis=0) / self.dt
        self.guess = np.concatenate([states.reshape(-1), rates.reshape(-1)])

    def solve(self, z0: FloatArray, reference: FloatArray) -> tuple[FloatArray, float]:
        """The optimal states ``(N+1, 5)`` from ``z0`` and the wall time of the solve [s]."""
        if self.guess is None:
            self.guess = np.concatenate([np.tile(z0, self.N + 1), np.zeros(2 * self.N)])
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        # the measured (u, c) may lie a little outside the bounds (wheel-loop overshoot)
        lbx[3:5] = np.minimum(lbx[3:5], z0[3:5])
        ubx[3:5] = np.maximum(ubx[3:5], z0[3:5])
        started = time.perf_counter()
        out = self.solver(x0=self.guess, p=np.concatenate([z0, reference]), lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        seconds = time.perf_counter() - started
        w = np.asarray(out["x"]).reshape(-1)
        states = w[: self.n_z].reshape(self.N + 1, 5)
        rates = w[self.n_z :].reshape(self.N, 2)
        # warm start: shifted by one step, the last step repeated
        self.guess = np.concatenate(
            [np.vstack([states[1:], states[-1:]]).reshape(-1), np.vstack([rates[1:], rates[-1:]]).reshape(-1)]
        )
        return states, seconds


class _MPCBase(BasePolicy):
    def __init__(
        self,
        env: Any,
        motion_class: str,
        horizon: int,
        a_max: float,
        sigma_max: float,
        u_max: float | None,
        model_dt: float | None = None,
    ) -> None:
        super().__init__(env)
        self.model_dt = self.dt if model_dt is None else positive("model_dt", model_dt)
        if self.model_dt < self.dt - 1e-12:
            raise ValueError(f"model_dt must be at least the env's step {self.dt:g} s, got {model_dt!r}")
        if motion_class not in MOTION_CLASSES:
            raise ValueError(f"motion_class must be one of {MOTION_CLASSES}, got {motion_class!r}")
        if isinstance(horizon, bool) or not isinstance(horizon, int) or not 2 <= horizon <= 400:
            raise ValueError(f"horizon must be an integer in [2, 400] steps, got {horizon!r}")
        self.motion_class = motion_class
        self.horizon = horizon
        self.u_max = self.speed_limit(self.facts.scaling.u_max if u_max is None else u_max)
        self.bounds = {
            "u_low": 0.0 if motion_class == "forward" else -self.u_max,
            "u_max": self.u_max,
            "c_max": self.c_max,
            "a_max": positive("a_max", a_max),
            "sigma_max": positive("sigma_max", sigma_max),
        }
        self.solvers: list[_Solver] = []
        #: [s] IPOPT's wall time of every solve, in order
        self.solve_seconds: list[float] = []
        self._command = np.zeros((0, 2))

    def _allocate(self, n: int) -> None:
        self.solvers = [self._build() for _ in range(n)]
        self._command = np.zeros((n, 2))

    def _build(self) -> _Solver:
        raise NotImplementedError

    def _state_and_reference(self, obs: FloatArray, i: int) -> tuple[FloatArray, FloatArray]:
        raise NotImplementedError

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        for i in np.flatnonzero(mask):
            self.solvers[i].guess = None
            self._command[i] = (self.read(obs, "speed")[i], self.read(obs, "curvature")[i])

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        u, c = np.zeros(self.num_envs), np.zeros(self.num_envs)
        for i in range(self.num_envs):
            z0, reference = self._state_and_reference(obs, i)
            z0[3:5] = self._command[i]  # the commands it sent last: what the rate bounds apply to
            states, seconds = self.solvers[i].solve(z0, reference)
            self.solve_seconds.append(seconds)
            # the plan's (u, c) one env step in (the rates are constant over a model step)
            fraction = self.dt / self.model_dt
            u[i] = states[0, 3] + fraction * (states[1, 3] - states[0, 3])
            c[i] = states[0, 4] + fraction * (states[1, 4] - states[0, 4])
            self._command[i] = (u[i], c[i])
        return u, c


class MPCParking(_MPCBase):
    """Nonlinear MPC parking (CFRParking-v1); see the module docstring.

    Cost over the horizon, goal-frame pose (x, y, phi):
    ``sum_k q_pos (x^2 + y^2) + q_phi (1 - cos phi) + r_rate (a^2/a_max^2 + sigma^2/sigma_max^2)``
    and ``terminal`` times the pose terms at the end, plus ``q_stop u^2`` near the goal (weighted by
    ``exp(-(x^2 + y^2) / 0.1^2)``) so it comes to rest there.
    """

    def __init__(
        self,
        env: Any,
        motion_class: str = "forward",
        horizon: int = 30,
        a_max: float = 1.0,
        sigma_max: float = 10.0,
        u_max: float | None = None,
        model_dt: float = 0.3,
        q_pos: float = 1.0,
        q_phi: float = 0.2,
        q_stop: float = 2.0,
        r_rate: float = 1e-3,
        terminal: float = 10.0,
    ) -> None:
        self.weights = {
            "q_pos": positive("q_pos", q_pos),
            "q_phi": positive("q_phi", q_phi),
            "q_stop": positive("q_stop", q_stop),
            "r_rate": positive("r_rate", r_rate),
            "terminal": positive("terminal", terminal),
        }
        super().__init__(env, motion_class, horizon, a_max, sigma_max, u_max, model_dt)

    def _build(self) -> _Solver:
        ca = _casadi()
        w, b = self.weights, self.bounds

        def cost(Z: Any, V: Any, P: Any) -> Any:
            total = 0
            for k in range(1, Z.shape[1]):
                x, y, phi, u = Z[0, k], Z[1, k], Z[2, k], Z[3, k]
                r2 = x**2 + y**2
                pose = w["q_pos"] * r2 + w["q_phi"] * (1 - ca.cos(phi))
                near = ca.exp(-r2 / 0.01)
                total += (w["terminal"] if k == Z.shape[1] - 1 else 1.0) * pose + w["q_stop"] * near * u**2
            for k in range(V.shape[1]):
                total += w["r_rate"] * ((V[0, k] / b["a_max"]) ** 2 + (V[1, k] / b["sigma_max"]) ** 2)
            return total

        return _Solver(self.model_dt, self.horizon, b, 0, cost)

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        """Warm-start the first solve from the shortest path of the class, driven at u_max."""
        from cfr_gym.paths.bounded_curvature import sample_path

        super()._start(obs, mask)
        for i in np.flatnonzero(mask):
            start = tuple(float(v) for v in self._state_and_reference(obs, int(i))[0][:3])
            path = sample_path(start, (0.0, 0.0, 0.0), 1.0 / self.c_max, self.motion_class, 0.01)
            times = path.arc / self.u_max
            t = np.minimum(np.arange(self.horizon + 1) * self.model_dt, times[-1])
            poses = np.column_stack([np.interp(t, times, path.poses[:, k]) for k in range(2)])
            heading = np.interp(t, times, np.unwrap(path.poses[:, 2]))
            moving = t < times[-1]
            speed = np.where(moving, self.u_max * np.interp(t, times, path.direction), 0.0)
            turn = np.gradient(np.unwrap(path.poses[:, 2]), path.arc, edge_order=1) if path.arc.size > 2 else 0 * times
            curvature = np.clip(np.interp(t, times, turn * path.direction), -self.c_max, self.c_max)
            self.solvers[i].seed_guess(np.column_stack([poses, heading, speed, curvature]))

    def _state_and_reference(self, obs: FloatArray, i: int) -> tuple[FloatArray, FloatArray]:
        phi = float(self.heading(obs, "sin_heading", "cos_heading")[i])
        x, y = self.read(obs, "x")[i], self.read(obs, "y")[i]
        return np.array([x, y, phi, self.read(obs, "speed")[i], self.read(obs, "curvature")[i]]), np.zeros(0)


class MPCPath(_MPCBase):
    """Nonlinear MPC path following (CFRPathFollow-v1); see the module docstring.

    Works in the robot frame at each step: the reference points at ``s_des (k dt)`` ahead of the
    nearest path point come from the observation's path preview (linear between its points).
    Cost: ``sum_k q_pos |p_k - r_k|^2 + q_speed (u_k - s_des)^2 + r_rate (...)``, the last step
    weighted by ``terminal``.
    """

    def __init__(
        self,
        env: Any,
        horizon: int = 20,
        a_max: float = 1.0,
        sigma_max: float = 10.0,
        u_max: float | None = None,
        q_pos: float = 100.0,
        q_speed: float = 1.0,
        r_rate: float = 1e-3,
        terminal: float = 5.0,
    ) -> None:
        self.weights = {
            "q_pos": positive("q_pos", q_pos),
            "q_speed": positive("q_speed", q_speed),
            "r_rate": positive("r_rate", r_rate),
            "terminal": positive("terminal", terminal),
        }
        super().__init__(env, "forward", horizon, a_max, sigma_max, u_max)

    def _build(self) -> _Solver:
        w, b, n = self.weights, self.bounds, self.horizon

        def cost(Z: Any, V: Any, P: Any) -> Any:
            total = 0
            s_des = P[5 + 2 * n]
            for k in range(1, n + 1):
                rx, ry = P[5 + 2 * (k - 1)], P[6 + 2 * (k - 1)]
                weight = w["terminal"] if k == n else 1.0
                total += weight * w["q_pos"] * ((Z[0, k] - rx) ** 2 + (Z[1, k] - ry) ** 2)
                total += w["q_speed"] * (Z[3, k] - s_des) ** 2
            for k in range(n):
                total += w["r_rate"] * ((V[0, k] / b["a_max"]) ** 2 + (V[1, k] / b["sigma_max"]) ** 2)
            return total

        return _Solver(self.model_dt, n, b, 2 * n + 1, cost)

    def _state_and_reference(self, obs: FloatArray, i: int) -> tuple[FloatArray, FloatArray]:
        from cfr_gym.tasks.path.env import PREVIEW_DISTANCES

        d = self.read(obs, "lateral_error")[i]
        sin_h, cos_h = self.read(obs, "sin_heading_error")[i], self.read(obs, "cos_heading_error")[i]
        s_des = float(self.read(obs, "s_des")[i])
        # the nearest path point in the robot frame, then the preview points
        nearest = -d * np.array([sin_h, cos_h])
        points = np.vstack([nearest, self.read(obs, "preview")[i].reshape(-1, 2)])
        distances = np.concatenate([[0.0], PREVIEW_DISTANCES])
        ahead = s_des * self.model_dt * np.arange(1, self.horizon + 1)
        ref = np.column_stack([np.interp(ahead, distances, points[:, 0]), np.interp(ahead, distances, points[:, 1])])
        z0 = np.array([0.0, 0.0, 0.0, self.read(obs, "speed")[i], self.read(obs, "curvature")[i]])
        return z0, np.concatenate([ref.reshape(-1), [s_des]])


class MPCParkingReversing(MPCParking):
    """:class:`MPCParking` in the reversing class (u of either sign)."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(env, motion_class="reversing", **kwargs)
