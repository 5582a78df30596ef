"""Nonlinear model-predictive control (CasADi + IPOPT) on the deflection model of the robot.

Both controllers predict with the equivalent-curvature model (16), (18) with the frame's
deflection psi as a state, as :mod:`cfr_gym.paths.minimum_time` writes it:

.. math::
    x' = u \\cos\\phi, \\quad y' = u \\sin\\phi, \\quad \\phi' = u\\, \\frac{2\\psi}{l \\cos\\psi}, \\quad
    u' = a, \\quad \\psi' = w

with the robot's limits as constraints: ``|u| <= u_max`` (``u >= 0`` forward), ``|psi| <= psi_max``,
``|a| <= 2 m/s^2`` (the loaded wheel loops' measured peak), ``|w| <= 1.5 rad/s`` (the set-point
generator's bending rate). Multiple shooting, one RK4 step an interval, solved by IPOPT warm-started
primal and dual from the last solution moved on one env step. The (u, psi) the policy commanded
last is the prediction's start (the rate limits apply to the commands). Each solve's wall time is
recorded in ``solve_seconds``; the benchmark reports the median and the longest (``solve [ms]``).

* :class:`MPCParking` (CFRParking-v1): a shrinking-horizon minimum-time NMPC over the whole
  remaining manoeuvre, with a traction envelope and a terminal set inside the success test.
* :class:`MPCPath` (CFRPathFollow-v1): tracks the path ``s_des`` ahead over a fixed horizon of env
  steps, read from a spline through the observation's preview.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, FloatArray, fraction, positive
from cfr_gym.model.kinematics import curvature_from_deflection, deflection_from_curvature
from cfr_gym.paths.bounded_curvature import check_motion_class


def _casadi() -> Any:
    try:
        import casadi
    except ImportError as exc:  # an optional extra
        raise ImportError("the MPC policies need CasADi: pip install 'cfr-gym[plan]'") from exc
    return casadi


MAX_ITERATIONS = 40
"""IPOPT's iterations a solve at most (a median of 5-9 suffice from the warm start; about 1 ms each here)."""

IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": MAX_ITERATIONS,
                 "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-3, "ipopt.mu_init": 1e-3,
                 "ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                 "ipopt.warm_start_mult_bound_push": 1e-6}  # fmt: skip
"""IPOPT warm-started primal and dual, with a small initial barrier (the warm start is near the optimum)."""


class _WarmStartedNLP:
    """An IPOPT NLP re-solved every step from its last solution and multipliers."""

    def __init__(self, nlp: dict[str, Any], lbg: list[float], ubg: list[float]) -> None:
        self.solver = _casadi().nlpsol("nmpc", "ipopt", nlp, IPOPT_OPTIONS)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        self.guess = np.zeros(0)
        self.multipliers: tuple[FloatArray, FloatArray] | None = None
        #: IPOPT's iteration count of every solve, in order
        self.iterations: list[int] = []

    def run(self, parameters: Any, lbx: FloatArray, ubx: FloatArray) -> tuple[float, bool]:
        """Solve from the guess; the wall time [s] and whether IPOPT converged. An unconverged result is
        kept only if it is finite and keeps the constraints (to 1e-4); otherwise the guess stays (the last
        plan moved on) and the multipliers start afresh."""
        arguments: dict[str, Any] = {"x0": self.guess, "p": parameters, "lbx": lbx, "ubx": ubx,
                                     "lbg": self.lbg, "ubg": self.ubg}  # fmt: skip
        if self.multipliers is not None:
            arguments["lam_x0"], arguments["lam_g0"] = self.multipliers
        started = time.perf_counter()
        out = self.solver(**arguments)
        seconds = time.perf_counter() - started
        stats = self.solver.stats()
        converged = bool(stats["success"])
        self.iterations.append(int(stats.get("iter_count", -1)))
        w, g = np.asarray(out["x"]).reshape(-1), np.asarray(out["g"]).reshape(-1)
        violation = max(float(np.max(self.lbg - g, initial=0.0)), float(np.max(g - self.ubg, initial=0.0)),
                        float(np.max(lbx - w, initial=0.0)), float(np.max(w - ubx, initial=0.0)))  # fmt: skip
        if np.all(np.isfinite(w)) and (converged or violation <= 1e-4):
            self.guess = w
            self.multipliers = (np.asarray(out["lam_x"]).reshape(-1), np.asarray(out["lam_g"]).reshape(-1))
        else:
            self.multipliers = None
        return seconds, converged


def _shooting(Z: Any, V: Any, step: Any, length: float) -> list[Any]:
    """Multiple shooting's gaps, one RK4 step of the deflection model an interval."""
    from cfr_gym.paths.minimum_time import rk4_step

    return [Z[:, k + 1] - rk4_step(Z[:, k], V[:, k], step, length) for k in range(V.shape[1])]


def _state_bounds(
    limits: Any, motion_class: str, accel: float
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Bounds of a state (x, y, phi, u, psi) and of a control (u', psi')."""
    low = 0.0 if motion_class == "forward" else -limits.u_max
    z_low = [-math.inf, -math.inf, -math.inf, low, -limits.psi_max]
    z_high = [math.inf, math.inf, math.inf, limits.u_max, limits.psi_max]
    return z_low, z_high, [-accel, -limits.psi_rate], [accel, limits.psi_rate]


def _fix_start(lbx: FloatArray, ubx: FloatArray, z0: FloatArray) -> None:
    """Pin the first node to ``z0``; the measured start may lie a little outside the state bounds."""
    lbx[:5] = ubx[:5] = z0


def _measured_motion(policy: Any, obs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The observed speed [m/s] and the deflection [rad] of the observed curvature (18), every row: an
    episode's first commands, from which the rate limits start."""
    speed = policy.read(obs, "speed")
    return speed, deflection_from_curvature(policy.read(obs, "curvature"), policy.limits.length)


def _effort(V: Any, limits: Any) -> Any:
    """The summed squared rates, normalised by their limits."""
    return sum((V[0, k] / limits.accel) ** 2 + (V[1, k] / limits.psi_rate) ** 2 for k in range(V.shape[1]))


MIN_REMAINING_TIME = 0.05
"""[s] the shortest remaining time the NMPC plans (one env step)."""
MAX_REMAINING_TIME = 200.0
"""[s] the longest."""


class _MinimumTimeSolver:
    """The shrinking-horizon minimum-time NLP of :class:`MPCParking` (see its docstring).

    Decision variables: states ``Z`` = (x, y, phi, u, psi) at ``intervals + 1`` nodes, controls ``V`` =
    (u', psi') held over each interval, and the remaining time ``T`` [s]; the grid's step is ``T / intervals``.
    Parameter: the final heading's winding (0 or a whole turn, fixed by the first plan).
    """

    def __init__(self, limits: Any, motion_class: str, intervals: int, envelope: float, terminal: tuple[float, float],
                 smoothing: float) -> None:  # fmt: skip
        ca = _casadi()
        self.limits, self.motion_class, self.N = limits, motion_class, intervals
        self.terminal_position, self.terminal_heading = terminal
        N = intervals
        Z, V, T = ca.SX.sym("Z", 5, N + 1), ca.SX.sym("V", 2, N), ca.SX.sym("T")
        winding = ca.SX.sym("winding")
        g = _shooting(Z, V, T / N, limits.length)
        lbg, ubg = [0.0] * (5 * N), [0.0] * (5 * N)
        # the traction envelope of cfr_gym.paths.minimum_time: neither full speed nor full acceleration
        # in a full bend (|u psi| <= e u_max psi_max, |u' psi| <= e a_max psi_max)
        turning = envelope * limits.u_max * limits.psi_max
        pushing = envelope * limits.accel * limits.psi_max
        # (not at node 0: it is the measured start, which a command read between two nodes may put a
        # little outside the envelope, u psi being bilinear; pinned there, the NLP would be infeasible)
        g += [Z[3, k] * Z[4, k] for k in range(1, N + 1)] + [V[0, k] * Z[4, k] for k in range(N)]
        lbg += [-turning] * N + [-pushing] * N
        ubg += [turning] * N + [pushing] * N
        effort = _effort(V, limits)
        # the time, a small effort term (a unique, smooth optimum) and a pull to the terminal set's centre
        cost = (
            T * (1.0 + smoothing * effort / N) + 20.0 * (Z[0, N] ** 2 + Z[1, N] ** 2) + 0.5 * (Z[2, N] - winding) ** 2
        )
        w = ca.vertcat(ca.reshape(Z, -1, 1), ca.reshape(V, -1, 1), T)
        self.nlp = _WarmStartedNLP({"x": w, "p": winding, "f": cost, "g": ca.vertcat(*g)}, lbg, ubg)
        z_low, z_high, v_low, v_high = _state_bounds(limits, motion_class, envelope * limits.accel)
        self.lbx = np.concatenate([np.tile(z_low, N + 1), np.tile(v_low, N), [MIN_REMAINING_TIME]])
        self.ubx = np.concatenate([np.tile(z_high, N + 1), np.tile(v_high, N), [MAX_REMAINING_TIME]])
        self.n_z = 5 * (N + 1)
        self.winding = 0.0

    def plan_from_shortest_path(self, z0: FloatArray) -> None:
        """Seed the first solve of an episode from the class's shortest path, driven at 0.8 u_max."""
        from cfr_gym.paths.minimum_time import initial_guess

        states, controls, time_guess = initial_guess(tuple(z0[:3]), self.limits, self.motion_class, self.N)
        self.winding = round(float(states[2, -1]) / math.tau) * math.tau
        self.nlp.guess = np.concatenate([states.T.reshape(-1), controls.T.reshape(-1), [time_guess]])
        self.nlp.multipliers = None

    def shift(self, dt: float) -> None:
        """Move the last solution on by ``dt`` [s]: the next solve's warm start (its time ``dt`` shorter)."""
        N, guess = self.N, self.nlp.guess
        states, controls = guess[: self.n_z].reshape(N + 1, 5), guess[self.n_z : -1].reshape(N, 2)
        total = float(guess[-1])
        remaining = max(total - dt, MIN_REMAINING_TIME)
        old_nodes = np.linspace(0.0, total, N + 1)
        new_nodes = np.minimum(dt + np.linspace(0.0, remaining, N + 1), total)
        old_mid, new_mid = 0.5 * (old_nodes[1:] + old_nodes[:-1]), 0.5 * (new_nodes[1:] + new_nodes[:-1])
        states = np.column_stack([np.interp(new_nodes, old_nodes, states[:, j]) for j in range(5)])
        controls = np.column_stack([np.interp(new_mid, old_mid, controls[:, j]) for j in range(2)])
        self.nlp.guess = np.concatenate([states.reshape(-1), controls.reshape(-1), [remaining]])

    def solve(self, z0: FloatArray) -> tuple[FloatArray, float, bool]:
        """The plan from ``z0``: node times [s] and states ``(N + 1, 5)`` as one array ``(N + 1, 6)``, the
        solve's wall time [s], and whether IPOPT converged (see :class:`MPCParking` for what is used if not)."""
        z0 = z0.copy()
        # the observed heading is wrapped to (-pi, pi]; the plan's is continuous (its end is the winding)
        z0[2] = self.nlp.guess[2] + math.remainder(z0[2] - self.nlp.guess[2], math.tau)
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        _fix_start(lbx, ubx, z0)
        last = 5 * self.N  # the terminal set: inside the env's success test, at rest with the frame straight
        reach, turn = self.terminal_position, self.terminal_heading
        lbx[last : last + 5] = [-reach, -reach, self.winding - turn, 0.0, 0.0]
        ubx[last : last + 5] = [reach, reach, self.winding + turn, 0.0, 0.0]
        self.nlp.guess[:5] = z0
        seconds, converged = self.nlp.run(self.winding, lbx, ubx)
        guess = self.nlp.guess
        times = np.linspace(0.0, float(guess[-1]), self.N + 1)
        return np.column_stack([times, guess[: self.n_z].reshape(self.N + 1, 5)]), seconds, converged


class MPCParking(BasePolicy):
    """Nonlinear MPC parking (CFRParking-v1): a shrinking-horizon minimum-time NMPC.

    Every env step it solves, from the observed pose and the (u, psi) it commanded last, the
    minimum-time problem of :mod:`cfr_gym.paths.minimum_time` over the *whole* remaining manoeuvre:

    * the equivalent-curvature model (16), (18) with the frame's deflection psi as a state, so the
      plan bends no faster than the set-point generator (1.5 rad/s) and changes speed no faster
      than the wheel loops (2 m/s^2 times the envelope);
    * ``|u| <= u_max`` (``u >= 0`` in the forward class), ``|psi| <= psi_max``;
    * traction: the envelope ``|u psi| <= e u_max psi_max``, ``|u' psi| <= e a_max psi_max``,
      ``|u'| <= e a_max`` with ``e = envelope``. It is not derived in closed form: it was found by
      driving minimum-time trajectories through the loaded robot until no wheel asked more than
      0.95 mu N (``cfr_gym.evaluation.achievable``). In closed loop it keeps the reversing class
      above mu N for 0.9 % of its time on the standard suite, the forward class for 2.8 %: re-planned
      every step at the envelope's edge while the wheel loops lag the commands, the forward plan
      hunts in some long turns (``docs/benchmark.md`` gives the settings tried);
    * ``bend_margin`` in (0, 1]: the plan bends at most ``bend_margin psi_max``;
    * a terminal set inside the env's success test (2 cm, 10 deg, 1 cm/s): within
      ``terminal_position`` [m] of the goal in x and in y, within ``terminal_heading`` [rad] of its
      heading, at rest with the frame straight (stopping in a full bend asks the braked wheels up to
      2 mu N on the loaded robot);
    * the cost: the remaining time ``T``, plus ``smoothing`` times the mean squared normalised rates
      (so the optimum is unique and smooth), plus a pull to the terminal set's centre.

    ``intervals`` RK4 shooting intervals span ``T``, so the grid refines as the goal nears. IPOPT
    solves it, warm-started primal and dual from the last solution moved on by one env step; the
    episode's first solve starts from the class's shortest path. The policy sends the plan's (u, c)
    one env step in and records each solve's wall time in ``solve_seconds`` (the first, cold solve
    of each episode also in ``first_solve_seconds``) and the solves IPOPT did not converge in
    ``unconverged_solves`` (IPOPT stops after ``MAX_ITERATIONS``; the last iterate is used if it keeps
    the constraints, else the last plan moved on).

    Why IPOPT: with a primal-dual warm start it converges in a median of about 9 iterations here,
    inside the 10 ms target on this CPU; fatrop needs a stage-wise structure the free final time
    breaks (it would become a sixth state), and an SQP with qrqp was not needed.
    """

    def __init__(
        self,
        env: Any,
        motion_class: str = "forward",
        intervals: int = 30,
        envelope: float = 0.6,
        terminal_position: float = 0.01,
        terminal_heading: float = 0.08,
        smoothing: float = 0.01,
        bend_margin: float = 1.0,
    ) -> None:
        from cfr_gym.paths.minimum_time import RobotLimits

        super().__init__(env)
        if isinstance(intervals, bool) or not isinstance(intervals, int) or not 4 <= intervals <= 200:
            raise ValueError(f"intervals must be an integer in [4, 200], got {intervals!r}")
        self.motion_class = check_motion_class(motion_class)
        self.intervals = intervals
        self.envelope = fraction("envelope", envelope)
        if not 0.0 < terminal_position <= 0.014:
            raise ValueError(
                f"terminal_position must lie in (0, 0.014] m (inside the 2 cm success test), got {terminal_position!r}"
            )
        if not 0.0 < terminal_heading <= 0.17:
            raise ValueError(
                f"terminal_heading must lie in (0, 0.17] rad (inside the 10 deg success test), got {terminal_heading!r}"
            )
        self.terminal = (float(terminal_position), float(terminal_heading))
        self.smoothing = float(smoothing)
        if not (0.0 <= self.smoothing < math.inf):
            raise ValueError(f"smoothing must be a finite number >= 0, got {smoothing!r}")
        robot = RobotLimits.of_robot(self.facts.scaling.u_max, self.facts.robot.frame)
        self.bend_margin = fraction("bend_margin", bend_margin)
        self.limits = dataclasses.replace(robot, psi_max=self.bend_margin * robot.psi_max)
        self.solvers: list[_MinimumTimeSolver] = []
        self._command = np.zeros((0, 2))
        #: [s] IPOPT's wall time of every solve, in order
        self.solve_seconds: list[float] = []
        #: [s] the first (cold) solve of each episode, in order (also in ``solve_seconds``)
        self.first_solve_seconds: list[float] = []
        #: how many solves IPOPT ended without converging (see the class docstring for what is used then)
        self.unconverged_solves = 0
        self._fresh = np.zeros(0, dtype=bool)

    def _allocate(self, n: int) -> None:
        self.solvers = [
            _MinimumTimeSolver(
                self.limits, self.motion_class, self.intervals, self.envelope, self.terminal, self.smoothing
            )
            for _ in range(n)
        ]
        self._command = np.zeros((n, 2))
        self._fresh = np.zeros(n, dtype=bool)

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        x, y, phi = self.goal_frame_pose(obs)
        speed, psi = _measured_motion(self, obs)
        for i in np.flatnonzero(mask):
            self._command[i] = (speed[i], psi[i])
            self.solvers[i].plan_from_shortest_path(np.array([x[i], y[i], phi[i], 0.0, 0.0]))
            self._fresh[i] = True

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        x, y, phi = self.goal_frame_pose(obs)
        u, psi = np.zeros(self.num_envs), np.zeros(self.num_envs)
        for i in range(self.num_envs):
            solver = self.solvers[i]
            if not self._fresh[i]:
                solver.shift(self.dt)
            z0 = np.array([x[i], y[i], phi[i], *self._command[i]])  # the rate bounds apply to the commands
            plan, seconds, converged = solver.solve(z0)
            self.solve_seconds.append(seconds)
            if self._fresh[i]:
                self.first_solve_seconds.append(seconds)
                self._fresh[i] = False
            self.unconverged_solves += not converged
            # u and psi are piecewise linear in time on the plan: exact one env step in
            step = min(self.dt, float(plan[-1, 0]))
            u[i], psi[i] = (float(np.interp(step, plan[:, 0], plan[:, j])) for j in (4, 5))
            self._command[i] = (u[i], psi[i])
        if self.motion_class == "forward":  # IPOPT keeps bounds to its tolerance (-1e-8 m/s): the class never backs up
            u = np.maximum(u, 0.0)
        c = curvature_from_deflection(psi, self.limits.length)  # (16)
        return u, np.clip(c, -self.c_max, self.c_max)


class MPCPath(BasePolicy):
    """Nonlinear MPC path following (CFRPathFollow-v1) on the deflection model.

    Every env step, in the robot's frame: the reference is the path ``s_des k dt`` ahead of the
    nearest path point, k = 1 ... ``horizon``, read from a cubic spline through the nearest point
    (its position and tangent from the lateral and heading errors) and the observation's five
    preview points (straight lines between them would cut a 0.5 m circle's chords by up to 10 mm).
    The model and limits are :class:`MPCParking`'s (deflection psi as a state, its rate at most
    1.5 rad/s, the speed's at most ``accel``, u >= 0). Cost:
    ``sum_k q_pos |p_k - r_k|^2 + q_heading (phi_k - phi_r,k)^2 + q_speed (u_k - s_des)^2
    + r_rate (normalised rates)^2``, the last node's position weighted by ``terminal``. IPOPT,
    warm-started primal and dual from the last solution moved on one step; ``solve_seconds`` records
    each solve's wall time.
    """

    def __init__(
        self,
        env: Any,
        horizon: int = 20,
        u_max: float | None = None,
        q_pos: float = 100.0,
        q_heading: float = 1.0,
        q_speed: float = 100.0,
        r_rate: float = 1e-3,
        terminal: float = 5.0,
    ) -> None:
        from cfr_gym.paths.minimum_time import RobotLimits

        super().__init__(env)
        if isinstance(horizon, bool) or not isinstance(horizon, int) or not 2 <= horizon <= 200:
            raise ValueError(f"horizon must be an integer in [2, 200] steps, got {horizon!r}")
        self.horizon = horizon
        speed = self.speed_limit(self.facts.scaling.u_max if u_max is None else u_max)
        self.limits = RobotLimits.of_robot(speed, self.facts.robot.frame)
        self.weights = {"q_pos": positive("q_pos", q_pos), "q_heading": positive("q_heading", q_heading),
                        "q_speed": positive("q_speed", q_speed),
                        "r_rate": positive("r_rate", r_rate), "terminal": positive("terminal", terminal)}  # fmt: skip
        self.nlps: list[_WarmStartedNLP] = []
        self._command = np.zeros((0, 2))
        #: [s] IPOPT's wall time of every solve, in order
        self.solve_seconds: list[float] = []
        #: how many solves IPOPT ended without converging (as :class:`MPCParking`)
        self.unconverged_solves = 0

    def _build(self) -> _WarmStartedNLP:
        ca = _casadi()
        n, w, limits = self.horizon, self.weights, self.limits
        Z, V = ca.SX.sym("Z", 5, n + 1), ca.SX.sym("V", 2, n)
        P = ca.SX.sym("P", 3 * n + 1)  # the reference poses (x, y, phi), then s_des
        cost = w["r_rate"] * _effort(V, limits)
        for k in range(1, n + 1):
            weight = w["terminal"] if k == n else 1.0
            cost += weight * w["q_pos"] * ((Z[0, k] - P[3 * k - 3]) ** 2 + (Z[1, k] - P[3 * k - 2]) ** 2)
            cost += w["q_heading"] * (Z[2, k] - P[3 * k - 1]) ** 2
            cost += w["q_speed"] * (Z[3, k] - P[3 * n]) ** 2
        g = _shooting(Z, V, self.dt, limits.length)
        nlp = {"x": ca.vertcat(ca.reshape(Z, -1, 1), ca.reshape(V, -1, 1)), "p": P, "f": cost, "g": ca.vertcat(*g)}
        return _WarmStartedNLP(nlp, [0.0] * (5 * n), [0.0] * (5 * n))

    def _allocate(self, n: int) -> None:
        self.nlps = [self._build() for _ in range(n)]
        self._command = np.zeros((n, 2))
        z_low, z_high, v_low, v_high = _state_bounds(self.limits, "forward", self.limits.accel)
        self._lbx = np.concatenate([np.tile(z_low, self.horizon + 1), np.tile(v_low, self.horizon)])
        self._ubx = np.concatenate([np.tile(z_high, self.horizon + 1), np.tile(v_high, self.horizon)])

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        speed, psi = _measured_motion(self, obs)
        for i in np.flatnonzero(mask):
            self._command[i] = (speed[i], psi[i])
            self.nlps[i].guess = np.zeros(0)
            self.nlps[i].multipliers = None

    def reference(self, obs: FloatArray, i: int) -> tuple[FloatArray, float]:
        """Env ``i``'s reference poses ``(horizon, 3)`` (x [m], y [m], phi [rad]) in the robot frame and its
        s_des [m/s]."""
        from scipy.interpolate import CubicSpline

        from cfr_gym.tasks.path.env import PREVIEW_DISTANCES

        d = float(self.read(obs, "lateral_error")[i])
        sin_e, cos_e = float(self.read(obs, "sin_heading_error")[i]), float(self.read(obs, "cos_heading_error")[i])
        s_des = float(self.read(obs, "s_des")[i])
        # heading error e = phi - phi_path: the path's tangent in the robot frame is (cos e, -sin e) and
        # its left normal (sin e, cos e); the robot lies d to the left of the nearest point
        nearest = -d * np.array([sin_e, cos_e])
        points = np.vstack([nearest, self.read(obs, "preview")[i].reshape(-1, 2)])
        distances = np.concatenate([[0.0], PREVIEW_DISTANCES])
        spline = CubicSpline(distances, points, bc_type=((1, np.array([cos_e, -sin_e])), "natural"))
        ahead = np.minimum(s_des * self.dt * np.arange(1, self.horizon + 1), distances[-1])
        tangent = spline(ahead, 1)
        heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
        return np.column_stack([spline(ahead), heading]), s_des

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        u, psi = np.zeros(self.num_envs), np.zeros(self.num_envs)
        n = self.horizon
        for i in range(self.num_envs):
            ref, s_des = self.reference(obs, i)
            nlp = self.nlps[i]
            z0 = np.array([0.0, 0.0, 0.0, *self._command[i]])  # the robot frame; the rate bounds apply to the commands
            if nlp.guess.size == 0:  # the first solve: the reference itself, at s_des, frame straight
                start = np.array([[0.0, 0.0, float(ref[0, 2])]])
                states = np.column_stack([np.vstack([start, ref]), np.full(n + 1, s_des), np.zeros(n + 1)])
                nlp.guess = np.concatenate([states.reshape(-1), np.zeros(2 * n)])
            else:  # the last solution in the robot's new frame, one step on
                nlp.guess = self._shifted(nlp.guess)
            nlp.guess[:5] = z0
            lbx, ubx = self._lbx.copy(), self._ubx.copy()
            _fix_start(lbx, ubx, z0)
            seconds, converged = nlp.run(np.concatenate([ref.reshape(-1), [s_des]]), lbx, ubx)
            self.solve_seconds.append(seconds)
            self.unconverged_solves += not converged
            u[i], psi[i] = nlp.guess[5 + 3], nlp.guess[5 + 4]
            self._command[i] = (u[i], psi[i])
        c = curvature_from_deflection(psi, self.limits.length)  # (16)
        return u, np.clip(c, -self.c_max, self.c_max)

    def _shifted(self, guess: FloatArray) -> FloatArray:
        """The last solution one step on, in the frame of its node 1 (where it expected the robot)."""
        n = self.horizon
        states = guess[: 5 * (n + 1)].reshape(n + 1, 5).copy()
        controls = guess[5 * (n + 1) :].reshape(n, 2)
        x1, y1, phi1 = states[1, :3]
        dx, dy = states[:, 0] - x1, states[:, 1] - y1
        cos1, sin1 = math.cos(phi1), math.sin(phi1)
        states[:, 0], states[:, 1] = cos1 * dx + sin1 * dy, -sin1 * dx + cos1 * dy
        states[:, 2] -= phi1
        states = np.vstack([states[1:], states[-1:]])
        controls = np.vstack([controls[1:], controls[-1:]])
        return np.concatenate([states.reshape(-1), controls.reshape(-1)])


class MPCParkingReversing(MPCParking):
    """:class:`MPCParking` in the reversing class (u of either sign)."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(env, motion_class="reversing", **kwargs)
