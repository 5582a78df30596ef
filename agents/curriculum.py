"""A success curriculum for parking: the success test tightens from a loose one to the env's own.

The env's own test (2 cm, 10 deg, 1 cm/s on the true pose) is met by chance almost never, so an
agent learning from scratch rarely sees the success reward. :class:`SuccessCurriculum` trains
first against a loose test and tightens it, stage by stage, once the agent passes it often enough:

    stage 0: 0.20 m, 30 deg   ->   0.10 m, 20 deg   ->   0.05 m, 15 deg   ->   the env's own test

Each stage's speed tolerance is the env's own (1 cm/s: the robot must still stop) unless a stage
gives one. A stage may also narrow where its episodes start (a start curriculum, reverse
curriculum generation in the manner of Florensa et al. 2017): a config stage written as a mapping,

    {position: 0.5, heading: 90, speed: 0.2, start_distance: [0.3, 0.8], start_spread: 0.1}

starts O 0.3-0.8 m from the goal within 0.1 x 180 deg of straight behind it, heading within
18 deg of the goal's (:class:`cfr_gym.tasks.parking.env.StartRegion`); a stage without a region
starts in the env's own (1-3 m, any bearing, any heading). The last stage is always the env's own
test in the env's own start region.

The curriculum moves to the next stage when, of the last ``window`` training episodes
finished under the current stage, a fraction of at least ``threshold`` succeeded; it never goes
back. It has no randomness of its own: given the training seed the stages follow from the
episodes, and the stage history is recorded in the run folder.

    curriculum = SuccessCurriculum(CurriculumSpec(window=100, threshold=0.7))
    model.learn(1_000_000, callback=curriculum)
    curriculum.history  # [{"stage": 0, "position_m": 0.2, ..., "timestep": 0}, ...]

Only the training env's test changes (``env_method("set_success_tolerance", ...)`` on every
sub-env); an evaluation env built apart, such as ``cfr-gym train``'s ``EvalCallback`` env, keeps
the env's own test. For ``CFRParkingGoal-v1`` the env's ``compute_reward`` reads the test in
force, so HER relabels against the current stage.
"""

from __future__ import annotations

import math
import sys
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from cfr_gym.envs.config import is_real
from cfr_gym.tasks.parking.env import StartRegion, SuccessTolerance

#: the loose stages before the env's own test: (position [m], heading [deg])
DEFAULT_STAGES: tuple[tuple[float, ...], ...] = ((0.20, 30.0), (0.10, 20.0), (0.05, 15.0))
DEFAULT_WINDOW = 100  # episodes
DEFAULT_THRESHOLD = 0.7
#: the keys of a config's ``curriculum:`` mapping
SPEC_KEYS = ("stages", "window", "threshold")


def _positive(value: Any, what: str) -> float:
    if not is_real(value) or not math.isfinite(float(value)) or float(value) <= 0:
        raise ValueError(f"{what} must be a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class CurriculumSpec:
    """What a success curriculum does.

    Attributes:
        stages: the loose tests before the env's own, loosest first, each ``(position [m],
            heading [deg])`` or ``(position [m], heading [deg], speed [m/s])`` (speed omitted:
            the env's own). The env's own test is always the last stage (added unless the last
            given one equals it).
        window: [episodes] how many of the latest episodes of a stage the success rate is taken over
            (the stage advances only once that many have finished under it).
        threshold: the success rate in (0, 1] over ``window`` episodes that moves to the next stage.
        starts: empty (every stage starts in the env's own region), or one entry per stage: ``None``
            (the env's own region) or ``(distance low [m], distance high [m], spread)`` with
            0 < low <= high and spread in (0, 1] (:class:`~cfr_gym.tasks.parking.env.StartRegion`);
            the spread never narrows from one stage to the next.
    """

    stages: tuple[tuple[float, ...], ...] = DEFAULT_STAGES
    window: int = DEFAULT_WINDOW
    threshold: float = DEFAULT_THRESHOLD
    starts: tuple[tuple[float, float, float] | None, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.stages, str) or not isinstance(self.stages, Sequence) or len(self.stages) == 0:
            raise ValueError(f"curriculum stages must be a non-empty list of (position m, heading deg[, speed m/s]), "
                             f"got {self.stages!r}")  # fmt: skip
        stages = []
        for k, stage in enumerate(self.stages):
            if isinstance(stage, str) or not isinstance(stage, Sequence) or len(stage) not in (2, 3):
                raise ValueError(f"curriculum stage {k} must be (position m, heading deg) or (position m, heading "
                                 f"deg, speed m/s), got {stage!r}")  # fmt: skip
            values = tuple(_positive(v, f"curriculum stage {k} {name}") for v, name in
                           zip(stage, ("position [m]", "heading [deg]", "speed [m/s]"), strict=False))  # fmt: skip
            if values[1] > 180.0:
                raise ValueError(f"curriculum stage {k} heading [deg] must lie in (0, 180], got {stage[1]!r}")
            stages.append(values)
        object.__setattr__(self, "stages", tuple(stages))
        window = self.window
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"curriculum window must be an integer >= 1 (episodes), got {window!r}")
        if not is_real(self.threshold) or not 0.0 < float(self.threshold) <= 1.0:
            raise ValueError(f"curriculum threshold must be a success rate in (0, 1], got {self.threshold!r}")
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "starts", self._checked_starts())

    def _checked_starts(self) -> tuple[tuple[float, float, float] | None, ...]:
        if isinstance(self.starts, str) or not isinstance(self.starts, Sequence):
            raise ValueError(f"curriculum starts must be a list of start regions, got {self.starts!r}")
        if not self.starts:
            return ()
        if len(self.starts) != len(self.stages):
            raise ValueError(f"curriculum starts must give one start region (or None) per stage: "
                             f"{len(self.stages)} stages, {len(self.starts)} regions")  # fmt: skip
        regions: list[tuple[float, float, float] | None] = []
        spread_before = 0.0
        for k, start in enumerate(self.starts):
            if start is None:
                regions.append(None)
                spread_before = 1.0
                continue
            if isinstance(start, str) or not isinstance(start, Sequence) or len(start) != 3:
                raise ValueError(f"curriculum stage {k} start region must be (distance low m, distance high m, "
                                 f"spread), got {start!r}")  # fmt: skip
            low, high, spread = (_positive(v, f"curriculum stage {k} {name}") for v, name in
                                 zip(start, ("start distance low [m]", "start distance high [m]", "start spread"),
                                     strict=True))  # fmt: skip
            if low > high:
                raise ValueError(f"curriculum stage {k} start distance must be (low, high) with low <= high [m], "
                                 f"got {start!r}")  # fmt: skip
            if spread > 1.0:
                raise ValueError(f"curriculum stage {k} start spread must lie in (0, 1], got {start[2]!r}")
            if spread < spread_before:
                raise ValueError(f"curriculum stage {k} start spread {spread:g} is narrower than the stage "
                                 f"before's ({spread_before:g}): a start curriculum only widens")  # fmt: skip
            spread_before = spread
            regions.append((low, high, spread))
        return tuple(regions)

    @classmethod
    def from_config(cls, value: Any) -> CurriculumSpec:
        """A config's ``curriculum:`` value: ``true`` (the defaults) or a mapping of :data:`SPEC_KEYS`."""
        if value is True:
            return cls()
        if not isinstance(value, dict):
            raise ValueError(f"'curriculum' must be true or a mapping of {list(SPEC_KEYS)}, "
                             f"got {value!r} ({type(value).__name__})")  # fmt: skip
        unknown = sorted(str(k) for k in set(value) - set(SPEC_KEYS))
        if unknown:
            raise ValueError(f"'curriculum' key(s) {unknown} unknown; allowed: {list(SPEC_KEYS)}")
        stages = value.get("stages", DEFAULT_STAGES)
        starts: list[tuple[float, float, float] | None] = []
        if isinstance(stages, list):
            stages, starts = _config_stages(stages)
        return cls(stages, value.get("window", DEFAULT_WINDOW), value.get("threshold", DEFAULT_THRESHOLD),
                   tuple(starts) if any(s is not None for s in starts) else ())  # fmt: skip

    def record(self) -> dict[str, Any]:
        """The spec as plain YAML/JSON (stages as lists; as mappings where stages set start regions),
        read back by :meth:`from_config`."""
        if not self.starts:
            stages: list[Any] = [list(s) for s in self.stages]
        else:
            stages = [_stage_mapping(stage, start) for stage, start in zip(self.stages, self.starts, strict=True)]
        return {"stages": stages, "window": self.window, "threshold": self.threshold}

    def _needs_final_stage(self, own: SuccessTolerance, last: SuccessTolerance) -> bool:
        return last != own or bool(self.starts and self.starts[-1] is not None)

    def regions(self, own: SuccessTolerance, own_region: StartRegion) -> list[StartRegion]:
        """The stages' start regions, one per stage of :meth:`tolerances` (the env's own region where
        a stage gives none, and always for the last)."""
        tolerances = self.tolerances(own)
        given = [None if start is None else StartRegion((start[0], start[1]), start[2])
                 for start in (self.starts or (None,) * len(self.stages))]  # fmt: skip
        regions = [own_region if region is None else region for region in given]
        return (regions + [own_region] * len(tolerances))[: len(tolerances)]

    def tolerances(self, own: SuccessTolerance) -> list[SuccessTolerance]:
        """The stages as success tests [m, rad, m/s], ending with the env's own test ``own``.

        ``ValueError`` if a stage is stricter than ``own`` in any of the three, or stricter than
        the stage after it (a curriculum only tightens).
        """
        resolved = [SuccessTolerance(s[0], math.radians(s[1]), s[2] if len(s) == 3 else own.speed) for s in self.stages]
        if self._needs_final_stage(own, resolved[-1]):
            resolved.append(own)
        own_deg = math.degrees(own.heading)
        for k, tol in enumerate(resolved):
            if tol.position < own.position or tol.heading < own.heading or tol.speed < own.speed:
                raise ValueError(
                    f"curriculum stage {k} ({_text(tol)}) is stricter than the env's own test ({_text(own)}): "
                    f"the stages must run from loose to that test (no tolerance below {own.position:g} m, "
                    f"{own_deg:g} deg, {own.speed:g} m/s)"
                )
            if k and (tol.position > resolved[k - 1].position or tol.heading > resolved[k - 1].heading
                      or tol.speed > resolved[k - 1].speed):  # fmt: skip
                raise ValueError(f"curriculum stage {k} ({_text(tol)}) is looser than stage {k - 1} "
                                 f"({_text(resolved[k - 1])}): a curriculum only tightens")  # fmt: skip
        return resolved


#: the keys of a config stage written as a mapping
STAGE_KEYS = ("position", "heading", "speed", "start_distance", "start_spread")


def _config_stages(stages: list[Any]) -> tuple[tuple[Any, ...], list[tuple[float, float, float] | None]]:
    """A config's stage list: lists ``[position, heading(, speed)]`` or mappings of :data:`STAGE_KEYS`."""
    tests: list[Any] = []
    starts: list[tuple[float, float, float] | None] = []
    for k, stage in enumerate(stages):
        if not isinstance(stage, dict):
            tests.append(tuple(stage) if isinstance(stage, list) else stage)
            starts.append(None)
            continue
        unknown = sorted(str(key) for key in set(stage) - set(STAGE_KEYS))
        missing = [key for key in ("position", "heading") if key not in stage]
        if unknown or missing:
            raise ValueError(f"curriculum stage {k}: key(s) {unknown or missing} "
                             f"{'unknown' if unknown else 'missing'}; allowed: {list(STAGE_KEYS)}")  # fmt: skip
        tests.append(tuple(stage[key] for key in ("position", "heading", "speed") if key in stage))
        if "start_distance" not in stage:
            if "start_spread" in stage:
                raise ValueError(f"curriculum stage {k}: start_spread needs start_distance [low, high] (m) too")
            starts.append(None)
            continue
        distance = stage["start_distance"]
        if isinstance(distance, str) or not isinstance(distance, Sequence) or len(distance) != 2:
            raise ValueError(f"curriculum stage {k}: start_distance must be [low, high] (m), got {distance!r}")
        starts.append((distance[0], distance[1], stage.get("start_spread", 1.0)))
    return tuple(tests), starts


def _stage_mapping(stage: tuple[float, ...], start: tuple[float, float, float] | None) -> dict[str, Any]:
    mapping: dict[str, Any] = dict(zip(("position", "heading", "speed"), stage, strict=False))
    if start is not None:
        mapping.update(start_distance=[start[0], start[1]], start_spread=start[2])
    return mapping


def _text(tol: SuccessTolerance, region: StartRegion | None = None) -> str:
    text = f"{tol.position:g} m, {math.degrees(tol.heading):g} deg, {tol.speed:g} m/s"
    if region is None:
        return text
    low, high = region.distance
    return f"{text}; starts {low:g}-{high:g} m out, spread {region.spread:g}"


def stage_record(
    stage: int,
    tol: SuccessTolerance,
    timestep: int,
    episodes: int,
    rate: float | None,
    region: StartRegion | None = None,
) -> dict[str, Any]:
    """One entry of the stage history: the stage, its test [m, deg, m/s], its start region where the
    curriculum sets one (distance [m], spread), when it began (environment steps, episodes
    finished) and the success rate that moved training to it."""
    record: dict[str, Any] = {
        "stage": stage,
        "position_m": tol.position,
        "heading_deg": round(math.degrees(tol.heading), 6),
        "speed_m_s": tol.speed,
        "timestep": int(timestep),
        "episodes": int(episodes),
        "success_rate_before": rate,
    }
    if region is not None:
        record["start_distance_m"] = list(region.distance)
        record["start_spread"] = region.spread
    return record


class CurriculumSchedule:
    """The stage logic, apart from SB3: fed the successes of finished episodes, it says when to tighten.

    Args:
        tolerances: the stages' success tests, loosest first (:meth:`CurriculumSpec.tolerances`).
        window, threshold: see :class:`CurriculumSpec`.
        regions: the stages' start regions (:meth:`CurriculumSpec.regions`), or None: the start
            region is not the curriculum's to set.
    """

    def __init__(
        self,
        tolerances: Sequence[SuccessTolerance],
        window: int,
        threshold: float,
        regions: Sequence[StartRegion] | None = None,
    ) -> None:
        self.tolerances = list(tolerances)
        self.regions = None if regions is None else list(regions)
        if self.regions is not None and len(self.regions) != len(self.tolerances):
            raise ValueError(f"{len(self.regions)} start regions for {len(self.tolerances)} stages")
        self.window = window
        self.threshold = threshold
        self.stage = 0
        self.episodes = 0
        self._recent: deque[bool] = deque(maxlen=window)
        self.history: list[dict[str, Any]] = [stage_record(0, self.tolerances[0], 0, 0, None, self.region)]

    @property
    def tolerance(self) -> SuccessTolerance:
        """The success test of the current stage."""
        return self.tolerances[self.stage]

    @property
    def region(self) -> StartRegion | None:
        """The start region of the current stage (None: the curriculum sets none)."""
        return None if self.regions is None else self.regions[self.stage]

    @property
    def final(self) -> bool:
        """Whether the current stage is the env's own test."""
        return self.stage == len(self.tolerances) - 1

    @property
    def window_episodes(self) -> int:
        """How many episodes of the current stage the success rate is over (at most ``window``)."""
        return len(self._recent)

    @property
    def success_rate(self) -> float | None:
        """The success rate of the latest episodes (at most ``window``) of the current stage; None before one."""
        return sum(self._recent) / len(self._recent) if self._recent else None

    def record(self, successes: Iterable[bool], timestep: int) -> bool:
        """Count finished episodes (``True``: succeeded) at ``timestep`` [environment steps]; True if that
        moved the curriculum to its next stage (the window then starts empty: the new test's episodes only)."""
        for success in successes:
            self._recent.append(bool(success))
            self.episodes += 1
        rate = self.success_rate
        if self.final or len(self._recent) < self.window or rate is None or rate < self.threshold:
            return False
        self.stage += 1
        self._recent.clear()
        self.history.append(stage_record(self.stage, self.tolerance, timestep, self.episodes, rate, self.region))
        return True

    def state(self) -> dict[str, Any]:
        """Where the schedule stands, as plain JSON (for resuming an interrupted run: :meth:`restore`)."""
        return {"stage": self.stage, "episodes": self.episodes, "recent": list(self._recent), "history": self.history}

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state`; ``ValueError`` if it does not fit these stages."""
        stage = state.get("stage")
        if not isinstance(stage, int) or not 0 <= stage < len(self.tolerances):
            raise ValueError(f"curriculum state: stage must be 0..{len(self.tolerances) - 1}, got {stage!r}")
        self.stage = stage
        self.episodes = int(state.get("episodes", 0))
        self._recent.clear()
        self._recent.extend(bool(v) for v in state.get("recent", []))
        self.history = list(state.get("history", self.history))


class SuccessCurriculum(BaseCallback):
    """SB3 callback: the training env's success test follows the curriculum's stages (see the module's doc).

    At the start of training it reads the env's own test (``get_attr("success_tolerance")``),
    sets stage 0 on every sub-env, then after each step counts the episodes that ended
    (``info["is_success"]``) and tightens when :class:`CurriculumSchedule` says so. It logs
    ``curriculum/stage`` and ``curriculum/position_tolerance`` [m]. ``history`` holds the stages
    entered (:func:`stage_record`); ``schedule`` the logic, once training has begun.
    """

    def __init__(
        self, spec: CurriculumSpec | None = None, verbose: int = 0, state: dict[str, Any] | None = None
    ) -> None:
        super().__init__(verbose)
        self.spec = spec if spec is not None else CurriculumSpec()
        self.schedule: CurriculumSchedule | None = None
        self._resume_state = state  # CurriculumSchedule.state() of an interrupted run

    @property
    def history(self) -> list[dict[str, Any]]:
        return [] if self.schedule is None else self.schedule.history

    def _init_callback(self) -> None:
        env = self.training_env
        try:
            own = env.get_attr("success_tolerance", indices=[0])[0]
        except AttributeError:
            raise ValueError(
                "a success curriculum needs a parking env (CFRParking-v1, CFRParkingGoal-v1): this env has no "
                "success tolerance"
            ) from None
        regions = None
        if self.spec.starts:
            try:
                own_region = env.get_attr("start_region", indices=[0])[0]
            except AttributeError:
                raise ValueError("a start curriculum needs a parking env that can set its start region") from None
            regions = self.spec.regions(own, own_region)
        tolerances = self.spec.tolerances(own)
        self.schedule = CurriculumSchedule(tolerances, self.spec.window, self.spec.threshold, regions)
        self.schedule.history[0]["timestep"] = int(self.num_timesteps)
        if self._resume_state is not None:
            self.schedule.restore(self._resume_state)
        self._apply()

    def _apply(self) -> None:
        assert self.schedule is not None
        tol = self.schedule.tolerance
        self.training_env.env_method("set_success_tolerance", tol.position, tol.heading, tol.speed)
        region = self.schedule.region
        if region is not None:
            self.training_env.env_method("set_start_region", region.distance, region.spread)
        self.logger.record("curriculum/stage", self.schedule.stage)
        self.logger.record("curriculum/position_tolerance", tol.position)

    def _on_step(self) -> bool:
        assert self.schedule is not None
        ended = [bool(info.get("is_success", False)) for info, done in
                 zip(self.locals["infos"], self.locals["dones"], strict=True) if done]  # fmt: skip
        if ended and self.schedule.record(ended, self.num_timesteps):
            self._apply()
            if self.verbose:
                entry = self.schedule.history[-1]
                print(f"curriculum: stage {entry['stage']} of {len(self.schedule.tolerances) - 1} from step "
                      f"{entry['timestep']:,} ({_text(self.schedule.tolerance, self.schedule.region)})",
                      file=sys.stderr)  # fmt: skip
        return True
