"""Print the fast simulator's figures beside MuJoCo's for the engine-agreement scenarios.

    python tools/engine_agreement.py                     # all scenarios, mu = 5, 0.6, 0.2, 10 s
    python tools/engine_agreement.py --duration 6 --scenario turn_c_max_after_cruise --mu 0.2
    python tools/engine_agreement.py --convergence       # also MuJoCo with finer strip / stiffer contacts

For every scenario and friction coefficient: the pose of O after the run, the final bend
``psi_m = (delta_f - delta_r)/2`` and S-shape ``beta = (delta_f + delta_r)/2``, the first time a
contact slides faster than 5 mm/s, the slip distance summed over the four wheels and the largest
motor voltage, for MuJoCo (``cfr_gym.sim.mujoco_engine``), the fast model (``SimConfig()``) and its
rolling ablation (``SimConfig(contact="rolling")``). Needs the ``mujoco`` extra.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim.mujoco_engine import EngineSettings, Trace, run_fast, run_mujoco, standard_scenarios

ONSET_THRESHOLD = 0.005  # [m/s] well above MuJoCo's creep of sticking contacts (below 0.5 mm/s)


def _figures(trace: Trace, reference: Trace | None) -> dict[str, float]:
    pose = trace.pose[-1]
    d = trace.deflection[-1]
    figures = {
        "x": pose[0],
        "y": pose[1],
        "phi": pose[2],
        "psi_m": 0.5 * (d[0] - d[1]),
        "beta": 0.5 * (d[0] + d[1]),
        "onset": trace.slip_onset(ONSET_THRESHOLD),
        "slip": float(trace.slip_distance[-1].sum()),
        "max_volt": float(np.abs(trace.voltages).max()),
    }
    if reference is not None:
        ref = reference.pose[-1]
        figures["gap_m"] = math.hypot(*(pose[:2] - ref[:2]))
        figures["gap_rad"] = pose[2] - ref[2]
    return figures


def _row(label: str, trace: Trace, reference: Trace | None) -> str:
    f = _figures(trace, reference)
    text = (
        f"  {label:<22} x {f['x']:8.4f} y {f['y']:8.4f} phi {f['phi']:8.4f} | psi_m {f['psi_m']:7.4f} "
        f"beta {f['beta']:7.4f} | onset {f['onset']:6.3f} s | slip {f['slip']:7.4f} m | max |V| {f['max_volt']:5.1f}"
    )
    if reference is not None:
        text += f" | vs MuJoCo: {f['gap_m']:.4f} m, {f['gap_rad']:+.4f} rad"
    return text


def _markdown_row(scenario: str, mu: float, label: str, trace: Trace, reference: Trace | None) -> str:
    f = _figures(trace, reference)
    gap = "" if reference is None else f"{f['gap_m']:.3f} m, {f['gap_rad']:+.3f} rad"
    onset = "never" if math.isinf(f["onset"]) else f"{f['onset']:.2f} s"
    return (
        f"| {scenario} | {mu:g} | {label} | {f['x']:.3f}, {f['y']:.3f}, {f['phi']:.3f} | {gap} | "
        f"{f['psi_m']:.3f} | {f['beta']:.3f} | {onset} | {f['slip']:.3f} m | {f['max_volt']:.1f} V |"
    )


MARKDOWN_HEADER = (
    "| scenario | mu | engine | O x, y [m], phi [rad] | gap to MuJoCo | psi_m [rad] | beta [rad] "
    "| slip onset | slip | max motor voltage |\n|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per scenario")
    parser.add_argument("--mu", type=float, nargs="+", default=[5.0, 0.6, 0.2], help="friction coefficients")
    parser.add_argument("--scenario", nargs="+", default=None, help="scenario names (default all)")
    parser.add_argument(
        "--convergence", action="store_true", help="also run MuJoCo with a finer strip and stiffer contacts"
    )
    parser.add_argument("--markdown", action="store_true", help="print one markdown table instead")
    args = parser.parse_args()
    base = pctr_robot()
    scenarios = standard_scenarios(base, args.duration)
    names = args.scenario or list(scenarios)
    if args.markdown:
        print(MARKDOWN_HEADER)
    for name in names:
        for mu in args.mu:
            robot = base.replace(friction_coefficient=mu)
            start = time.perf_counter()
            reference = run_mujoco(scenarios[name], robot)
            wall = time.perf_counter() - start
            runs: list[tuple[str, Trace]] = []
            if args.convergence:
                for label, settings in (
                    ("MuJoCo 20 segments", EngineSettings(segments=20)),
                    ("MuJoCo contact 1 ms", EngineSettings(contact_time_constant=0.001, substeps=4)),
                    ("MuJoCo no noslip", EngineSettings(noslip_iterations=0)),
                ):
                    runs.append((label, run_mujoco(scenarios[name], robot, settings)))
            runs.append(("fast", run_fast(scenarios[name], robot, "friction")))
            runs.append(('fast contact="rolling"', run_fast(scenarios[name], robot, "rolling")))
            if args.markdown:
                print(_markdown_row(name, mu, "MuJoCo", reference, None))
                for label, trace in runs:
                    print(_markdown_row(name, mu, label, trace, reference))
                continue
            print(f"{name}, mu = {mu:g}, {args.duration:g} s (MuJoCo {wall:.1f} s wall)")
            print(_row("MuJoCo", reference, None))
            for label, trace in runs:
                print(_row(label, trace, reference))


if __name__ == "__main__":
    main()
