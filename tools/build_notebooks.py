"""Write the notebooks in notebooks/ from their cells and execute them, keeping the outputs.

    python tools/build_notebooks.py            # all five
    python tools/build_notebooks.py 04         # one

The notebooks call only the public API; this file only lays out their cells.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1] / "notebooks"

SETUP = """%matplotlib inline
import math
import numpy as np
import matplotlib.pyplot as plt
import gymnasium as gym
import cfr_gym  # registers CFRParking-v1 and CFRPathFollow-v1"""

NOTEBOOKS: dict[str, list[tuple[str, str]]] = {
    "01_quickstart": [
        (
            "md",
            "# Quickstart\n\nMake both environments, run a thesis policy and a random one, render a frame, plot the paths.",
        ),
        ("code", SETUP),
        (
            "code",
            """env = gym.make("CFRParking-v1", render_mode="rgb_array")
obs, info = env.reset(seed=0, options={"start_pose": [-2.0, 1.5, 0.0]})
print(env.observation_space)
print(env.action_space, env.unwrapped.action_scaling)""",
        ),
        (
            "code",
            """from cfr_gym.baselines import IndiveriParking
from cfr_gym.evaluation import run_episode

thesis = run_episode(env, IndiveriParking(env), options={"start_pose": [-2.0, 1.5, 0.0]})
print(f"thesis controller: success={thesis.success}, {thesis.duration:.1f} s, "
      f"final error {100 * thesis.info['position_error'][-1]:.2f} cm")

class RandomPolicy:
    def __init__(self, env):
        self.space = env.action_space
        self.space.seed(0)
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.space.sample(), state

random_run = run_episode(env, RandomPolicy(env), options={"start_pose": [-2.0, 1.5, 0.0]}, max_steps=400)
print(f"random: success={random_run.success}, final error {random_run.info['position_error'][-1]:.2f} m")""",
        ),
        (
            "code",
            """env.reset(seed=0, options={"start_pose": [-2.0, 1.5, 0.0]})
for _ in range(40):
    env.step(np.array([1.0, 0.6], dtype=np.float32))
plt.figure(figsize=(5, 5)); plt.imshow(env.render()); plt.axis("off");""",
        ),
        (
            "code",
            """from cfr_gym.evaluation.episode_figures import plot_paths
plot_paths({"thesis (Indiveri)": thesis, "random": random_run});""",
        ),
        (
            "code",
            """from cfr_gym.baselines import SignedPolarPathFollower
path_env = gym.make("CFRPathFollow-v1", path="sine", s_des=0.1)
run = run_episode(path_env, SignedPolarPathFollower(path_env), seed=0)
path = run.path
plot_paths({"signed polar": run}, goal=False, path_xy=np.column_stack([path.x, path.y]));
print(f"completed={run.success}, RMS lateral after 10 s: {1000 * np.sqrt(np.mean(run.info['lateral_error'][200:] ** 2)):.2f} mm")""",
        ),
    ],
    "02_thesis_parking": [
        (
            "md",
            "# Thesis parking, figures 17-22\n\nThe Indiveri-style law of chapter IV on the simulator: paths from the figure 17-18 starts, "
            "u and c against time, the polar states, with and without quantised encoders and the 5 cm region.",
        ),
        (
            "code",
            SETUP
            + """
from cfr_gym.baselines import IndiveriParking
from cfr_gym.evaluation.thesis_report import polar_start, THESIS_PHI0, THESIS_THETA0
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.episode_figures import plot_paths, plot_parking_run
from cfr_gym.sim import SimConfig""",
        ),
        ("md", "## Figures 17-18: e0 = 3 m, four headings, four bearings"),
        (
            "code",
            """for phi0 in THESIS_PHI0:
    env = gym.make("CFRParking-v1", success_position=0.015, success_heading=math.pi)
    runs = {f"theta0 = {t / math.pi:.2f} pi": run_episode(env, IndiveriParking(env), options={"start_pose": polar_start(3.0, t, phi0)})
            for t in THESIS_THETA0}
    fig = plot_paths(runs); fig.axes[0].set_title(f"phi0 = {phi0 / math.pi:.2f} pi")""",
        ),
        ("md", "## Figure 19: theta0 = pi/4, phi0 = -pi/2: commands, measurements and polar states"),
        (
            "code",
            """env = gym.make("CFRParking-v1", success_position=0.01, success_heading=math.pi)
scaling = env.unwrapped.action_scaling
record = run_episode(env, IndiveriParking(env), options={"start_pose": polar_start(3.0, math.pi / 4, -math.pi / 2)})
plot_parking_run(record, scaling.u_max, scaling.c_max, "figure 19 start");""",
        ),
        (
            "md",
            "## Figures 20-21: theta0 = 5 pi/4, phi0 = 0, with and without quantised encoders and the 5 cm region\n\n"
            "Near the origin the 1/e curvature amplifies the encoder steps into chatter; the region (c_d = 0 inside) removes it.",
        ),
        (
            "code",
            """start = polar_start(3.0, 5 * math.pi / 4, 0.0)
for quantised in (False, True):
    for region in (False, True):
        env = gym.make("CFRParking-v1", success_position=0.01, success_heading=math.pi,
                       sim_config=SimConfig(encoder_quantisation=quantised))
        record = run_episode(env, IndiveriParking(env, region=region), options={"start_pose": start})
        fig = plot_parking_run(record, scaling.u_max, scaling.c_max,
                               f"encoders {'500 counts' if quantised else 'ideal'}, region {'on' if region else 'off'}")
        fig.axes[1].set_xlim(record.duration - 12, record.duration)""",
        ),
        ("md", "## Figure 22: e0 = 1.8 m, theta0 = 7 pi/8, phi0 = 0, snapshots at 0, 3, 5, 12 s"),
        (
            "code",
            """env = gym.make("CFRParking-v1", render_mode="rgb_array")
policy = IndiveriParking(env)
obs, info = env.reset(options={"start_pose": polar_start(1.8, 7 * math.pi / 8, 0.0)})
policy.reset(info)
frames = {}
for step in range(int(12 / env.unwrapped.step_seconds) + 1):
    t = step * env.unwrapped.step_seconds
    if any(abs(t - s) < 1e-9 for s in (0, 3, 5, 12)):
        frames[t] = env.render()
    obs, *_ = env.step(policy.predict(obs)[0])
fig, axes = plt.subplots(1, 4, figsize=(16, 4))
for ax, (t, frame) in zip(axes, frames.items()):
    ax.imshow(frame); ax.set_title(f"t = {t:.0f} s"); ax.axis("off")""",
        ),
    ],
    "03_path_following": [
        (
            "md",
            "# Path following, figures 26-29\n\nThe line, the sine and the 1 m circle at 0.1 m/s: the thesis's signed-polar law beside "
            "pure pursuit, and the cross-track error over time. (No corrected variant ships: see docs/baselines.md.)",
        ),
        (
            "code",
            SETUP
            + """
from cfr_gym.baselines import PurePursuit, SignedPolarPathFollower, Stanley
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.episode_figures import plot_paths""",
        ),
        (
            "code",
            """for shape in ("line", "sine", "circle"):
    runs = {}
    for name, cls in (("signed polar (thesis)", SignedPolarPathFollower), ("pure pursuit", PurePursuit), ("Stanley", Stanley)):
        env = gym.make("CFRPathFollow-v1", path=shape, s_des=0.1)
        runs[name] = run_episode(env, cls(env), seed=0)
    path = runs["pure pursuit"].path
    plot_paths(runs, goal=False, path_xy=np.column_stack([path.x, path.y])).axes[0].set_title(shape)
    fig, ax = plt.subplots(figsize=(10, 3))
    for name, run in runs.items():
        t = np.arange(run.info["lateral_error"].size) * run.step_seconds
        ax.plot(t, 1000 * run.info["lateral_error"], label=name)
    ax.set(xlabel="t [s]", ylabel="cross-track error [mm]", title=shape, ylim=(-60, 60)); ax.grid(alpha=0.3); ax.legend()""",
        ),
        (
            "code",
            """from cfr_gym.evaluation.thesis_report import neglected_term_size
for shape in ("line", "sine", "circle"):
    print(f"{shape}: mean |frame-rotation term of V'| the thesis neglects = {neglected_term_size(shape):.2e}")""",
        ),
    ],
    "04_wheel_loop_design": [
        (
            "md",
            "# The wheel loop of chapter V, in python-control\n\nPlant, filter, the PI with its zero at -11, the rejected "
            "two-integrator design, K_C per wheel, and the simulator's own wheel step response over the linear prediction.",
        ),
        (
            "code",
            SETUP
            + """
import control
from cfr_gym.model.wheel_loop import pctr_robot, wheel_transfer_functions, closed_loop_step_metrics
from cfr_gym.model.parameters import WHEEL_NAMES
wheels = pctr_robot().wheels
tfs = wheel_transfer_functions(wheels, 0)
plant, controller, sensor = control.tf(*tfs.plant), control.tf(*tfs.controller), control.tf(*tfs.encoder_filter)
print("plant G_P (left front):", plant, "poles:", control.poles(plant))""",
        ),
        ("md", "## The encoder filter (97): -40 dB at 32.7 Hz with omega_f = 20.5 rad/s"),
        (
            "code",
            """omega = np.logspace(-1, 3, 400)
mag, phase, w = control.frequency_response(sensor, omega)
plt.figure(figsize=(7, 3)); plt.semilogx(w / (2 * math.pi), 20 * np.log10(mag)); plt.axvline(32.7, color="r", ls="--")
plt.xlabel("f [Hz]"); plt.ylabel("|G_F| [dB]"); plt.grid(alpha=0.3)
print(f"attenuation at 32.7 Hz: {20 * np.log10(abs(sensor(2j * math.pi * 32.7))):.1f} dB")""",
        ),
        ("md", "## The PI with its zero at -11: root locus and step response"),
        (
            "code",
            """loop = control.tf([1, 11], [1, 0]) * plant * control.tf([1, 0], [1]) * sensor
control.root_locus_plot(loop, xlim=(-40, 5), ylim=(-30, 30));
closed = control.tf(*tfs.closed_loop)
resp = control.step_response(closed, T=np.linspace(0, 2, 2001))
plt.figure(figsize=(7, 3)); plt.plot(resp.time, resp.outputs); plt.grid(alpha=0.3); plt.xlabel("t [s]"); plt.ylabel("wheel speed / step")
print(control.step_info(closed))""",
        ),
        (
            "md",
            "## The rejected design: two free integrators, zeros at -2.5, -14.1, -17.8\n\nThe thesis found 35 % overshoot "
            "and 0.74 s settling at best. The smallest overshoot this plant allows with that controller, over its gain:",
        ),
        (
            "code",
            """two_int = control.tf(np.polymul(np.polymul([1, 2.5], [1, 14.1]), [1, 17.8]), [1, 0, 0])
forward = two_int * plant * control.tf([1, 0], [1])
best = None
for gain in np.logspace(-4, -1, 120):
    cl = control.minreal(control.feedback(gain * forward, sensor), verbose=False)
    if np.all(np.real(control.poles(cl)) < 0):
        info = control.step_info(cl)
        if best is None or info["Overshoot"] < best[1]["Overshoot"]:
            best = (gain, info, cl)
gain, info, cl = best
print(f"best gain {gain:.3g}: overshoot {info['Overshoot']:.1f} %, settling {info['SettlingTime']:.2f} s (thesis: about 35 %, 0.74 s)")
resp = control.step_response(cl, T=np.linspace(0, 3, 3001))
plt.figure(figsize=(7, 3)); plt.plot(resp.time, resp.outputs); plt.grid(alpha=0.3); plt.title("two-integrator design");""",
        ),
        ("md", "## K_C for each wheel, and the calibrated plants"),
        (
            "code",
            """for name, kc, kc_si, b, p, m in zip(WHEEL_NAMES, wheels.k_c, wheels.k_c_si, wheels.plant_gains, wheels.plant_poles,
                                   closed_loop_step_metrics(wheels)):
    print(f"{name:12s} K_C {kc:5.1f} (thesis) = {kc_si:.3f} V/(rad/s), b = {b:.3f} rad/(V s^2), p = {p:.1f} 1/s, "
          f"overshoot {100 * m.overshoot:.2f} %, settling {m.settling_time:.2f} s")""",
        ),
        ("md", "## The simulator's wheel step response over the linear prediction"),
        (
            "code",
            """from cfr_gym.sim import CFRSimulator
sim = CFRSimulator(1); sim.reset(); sim.command_wheels(np.full((1, 4), 4.0))
speeds = []
for _ in range(2000):
    sim.advance(1); speeds.append(sim.wheel_speeds[0])
speeds = np.array(speeds); t = np.arange(1, 2001) * 1e-3
plt.figure(figsize=(8, 3.5))
for i, name in enumerate(WHEEL_NAMES):
    lin = control.step_response(control.tf(*wheel_transfer_functions(wheels, i).closed_loop), T=t)
    plt.plot(t, speeds[:, i] / 4.0, label=f"{name} simulator (500 counts, 1 kHz)")
    plt.plot(t, lin.outputs, "k--", lw=0.8)
plt.xlabel("t [s]"); plt.ylabel("speed / step"); plt.legend(fontsize=7); plt.grid(alpha=0.3);""",
        ),
    ],
    "05_learned_vs_lyapunov": [
        (
            "md",
            "# Learned vs Lyapunov\n\nThe shipped agents beside the thesis controllers on the standard suite (the test suite runs "
            "this notebook on the quick suite: set `CFR_NOTEBOOK_SUITE`).",
        ),
        (
            "code",
            SETUP
            + """
import os
from pathlib import Path
from IPython.display import Markdown, Image, display
from cfr_gym.evaluation.array_policy import shipped_policies
from cfr_gym.evaluation.benchmark import run_benchmark, summarise, summary_markdown, write_outputs
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.evaluation.scenarios import suite
SUITE = os.environ.get("CFR_NOTEBOOK_SUITE", "standard")
print("shipped agents:", sorted(shipped_policies()))""",
        ),
        (
            "code",
            """scenarios = suite(SUITE)
policies = parse_policies(",".join(["indiveri", "signed_polar", *sorted(shipped_policies())]), [])
episodes = run_benchmark(scenarios, policies, workers=2, progress=False)
markdown = write_outputs(Path("benchmark_notebook"), SUITE, 0, episodes, scenarios, overwrite=True)
display(Markdown(markdown))""",
        ),
        (
            "code",
            """display(Image(filename="benchmark_notebook/metrics_parking.png"))
display(Image(filename="benchmark_notebook/metrics_path.png"))""",
        ),
    ],
}


def build(name: str, execute: bool = True) -> Path:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    for kind, text in NOTEBOOKS[name]:
        nb.cells.append(nbformat.v4.new_markdown_cell(text) if kind == "md" else nbformat.v4.new_code_cell(text))
    if execute:
        NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    path = ROOT / f"{name}.ipynb"
    nbformat.write(nb, path)
    return path


if __name__ == "__main__":
    wanted = [n for n in NOTEBOOKS if not sys.argv[1:] or any(n.startswith(a) for a in sys.argv[1:])]
    for name in wanted:
        print(build(name))
