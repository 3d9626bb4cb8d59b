"""Simulated tabletop episodes in parallel worker processes, with crash recovery.

Every evaluation script that needs robosuite rollouts (demonstrations, BC checkpoint
selection, value labels, Table I) goes through :class:`RolloutPool`. Each worker process owns
one :class:`~salt_ros.envs.robosuite_tabletop.TabletopSim`; an episode is fully determined by
its task (seed, goal, policy), so results do not depend on which worker ran it. A worker that
dies is restarted and its episode run again; an episode that kills workers ``max_attempts``
times raises :class:`RolloutError`. Nothing is dropped silently.

Ground truth per step is :func:`salt_ros.rollouts.batched.step_outcome` on the 20D state:
REACHED when the goal object is lifted with no failure before, FAILED when h > 0, TIMED_OUT at
``max_steps``.
"""

from __future__ import annotations

import io
import multiprocessing as mp
import os
import traceback
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection, wait

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.outcome import Outcome, step_outcome


class RolloutError(RuntimeError):
    """An episode could not be run (its worker crashed every time)."""


@dataclass(frozen=True)
class PolicySpec:
    """Which policy a worker runs: the scripted expert, or a TorchScript policy (its bytes)."""

    kind: str  # "expert" or "torchscript"
    expert: dict = field(default_factory=dict)  # ScriptedExpertConfig fields
    module: bytes = b""  # torch.jit.save of the policy
    version: str = ""  # cache key for ``module`` inside the workers

    @classmethod
    def of_module(cls, module: torch.nn.Module, version: str) -> PolicySpec:
        """A spec for a policy network (scripted here, so its bytes can cross processes)."""
        buf = io.BytesIO()
        torch.jit.save(torch.jit.script(module.eval()), buf)
        return cls("torchscript", module=buf.getvalue(), version=version)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode: the start (``seed``), the goal object, and what to record."""

    seed: int
    goal: int
    max_steps: int = 500
    record: bool = False
    noise_seed: int = 0  # the expert's noise
    crash_on_attempts: int = 0  # tests only: the worker dies while attempt < this


@dataclass
class EpisodeResult:
    """Outcome of one episode (and its trajectory when recorded)."""

    seed: int
    goal: int
    outcome: int  # Outcome.REACHED, FAILED or TIMED_OUT
    steps: int
    attempts: int = 1
    scenes: np.ndarray | None = None  # [T, 30] scene states before each action
    actions: np.ndarray | None = None  # [T, 7]
    final_scene: np.ndarray | None = None  # [30] the scene where the outcome was decided

    @property
    def success(self) -> bool:
        """Whether the goal object was lifted without a failure first."""
        return self.outcome == Outcome.REACHED


def run_episode(sim, act, task: EpisodeTask, env=None) -> EpisodeResult:
    """Run one episode in ``sim`` with ``act(state20 numpy) -> action``; pure given the task."""
    from salt_ros.envs.tabletop_spec import TabletopTask

    env = env or TabletopTask()
    goal = torch.tensor([[float(task.goal)]])
    scene = sim.reset(task.seed)
    scenes, actions = [], []
    outcome, steps = Outcome.TIMED_OUT, task.max_steps
    for k in range(task.max_steps):
        s = torch.as_tensor(scene, dtype=torch.float32).unsqueeze(0)
        code = int(step_outcome(env, s, goal)[0])
        if code != Outcome.RUNNING:
            outcome, steps = code, k
            break
        a = np.asarray(act(env.augment(s, goal)[0]), dtype=float)
        if task.record:
            scenes.append(scene.copy())
            actions.append(a.copy())
        scene = sim.step(a)
    else:
        s = torch.as_tensor(scene, dtype=torch.float32).unsqueeze(0)
        code = int(step_outcome(env, s, goal)[0])
        if code != Outcome.RUNNING:
            outcome = code
    res = EpisodeResult(task.seed, task.goal, outcome, steps)
    if task.record:
        res.scenes = np.array(scenes).reshape(-1, scene.shape[0])
        res.actions = np.array(actions).reshape(-1, 7)
        res.final_scene = np.array(scene)
    return res


def make_actor(spec: PolicySpec, cache: dict, noise_seed: int = 0):
    """The act(state20 tensor) -> action callable of a policy spec, ready for a new episode.

    TorchScript modules are cached by version; the expert starts a new episode's noise.
    """
    if spec.kind == "expert":
        from salt_ros.experts.tabletop_expert import ScriptedExpertConfig, TabletopExpert

        expert = TabletopExpert(ScriptedExpertConfig(**spec.expert))
        expert.reset(noise_seed)
        return lambda x: expert(x.double().numpy())
    if spec.kind == "torchscript":
        if spec.version not in cache:
            cache.clear()
            cache[spec.version] = torch.jit.load(io.BytesIO(spec.module), map_location="cpu")
        module = cache[spec.version]

        def act(x: torch.Tensor) -> np.ndarray:
            with torch.inference_mode():
                return module(x.unsqueeze(0))[0].numpy()

        return act
    raise ValueError(f"unknown policy kind {spec.kind!r}")


def _worker(conn: Connection, sim_config: dict) -> None:
    torch.set_num_threads(1)
    from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
    from salt_ros.envs.tabletop_spec import TabletopTask

    sim = TabletopSim(SimConfig(**sim_config))
    env = TabletopTask()
    cache: dict = {}
    conn.send("ready")
    while True:
        msg = conn.recv()
        if msg is None:
            break
        task, spec, attempt = msg
        if attempt < task.crash_on_attempts:
            os._exit(17)  # a real crash: the process is gone without a word
        try:
            conn.send(run_episode(sim, make_actor(spec, cache, task.noise_seed), task, env))
        except Exception:  # noqa: BLE001 - a bug, not a crash: report it with its traceback
            conn.send(traceback.format_exc())
    sim.close()


class RolloutPool:
    """``workers`` processes running episodes; use as a context manager."""

    def __init__(self, workers: int = 2, sim_config=None, max_attempts: int = 3):
        from salt_ros.envs.robosuite_tabletop import SimConfig

        if workers < 1 or max_attempts < 1:
            raise ValueError("need at least one worker and one attempt")
        self.sim_config = asdict(sim_config or SimConfig())
        self.max_attempts = max_attempts
        self.ctx = mp.get_context("spawn")  # robosuite and torch are not fork-safe together
        self.workers: list[tuple[mp.Process, Connection] | None] = [None] * workers
        self.restarts = 0
        for i in range(workers):
            self._start(i)

    def _start(self, i: int) -> None:
        parent, child = self.ctx.Pipe()
        p = self.ctx.Process(target=_worker, args=(child, self.sim_config), daemon=True)
        p.start()
        child.close()
        try:
            ready = parent.recv()
        except (EOFError, OSError) as exc:
            raise RolloutError(f"worker {i} died while starting (exit code {p.exitcode})") from exc
        if ready != "ready":
            raise RolloutError(f"worker {i} did not start: {ready}")
        self.workers[i] = (p, parent)

    def _restart(self, i: int) -> None:
        p, conn = self.workers[i]
        conn.close()
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
        self.restarts += 1
        self._start(i)

    def run(
        self, tasks: list[EpisodeTask], policy: PolicySpec, progress: bool = True, desc="episodes"
    ) -> list[EpisodeResult]:
        """Run every task; results in the tasks' order.

        If the run fails, every worker still busy is replaced, so that no late answer of this
        run can be read as an answer of the next.
        """
        busy: dict[int, int] = {}
        try:
            return self._run(tasks, policy, progress, desc, busy)
        except BaseException:
            for w in list(busy):
                self._restart(w)
            raise

    def _run(self, tasks, policy, progress, desc, busy) -> list[EpisodeResult]:
        results: list[EpisodeResult | None] = [None] * len(tasks)
        queue = list(range(len(tasks)))[::-1]
        attempts = [0] * len(tasks)
        bar = tqdm(total=len(tasks), desc=desc, disable=not progress)

        def dispatch(w: int) -> None:
            t = queue.pop()
            busy[w] = t
            try:
                self.workers[w][1].send((tasks[t], policy, attempts[t]))
            except (OSError, BrokenPipeError):  # it died between tasks: a fresh one takes it
                self._restart(w)
                self.workers[w][1].send((tasks[t], policy, attempts[t]))

        for w in range(len(self.workers)):
            if queue:
                dispatch(w)
        while busy:
            conns = {self.workers[w][1]: w for w in busy}
            sentinels = {self.workers[w][0].sentinel: w for w in busy}
            handled: set[int] = set()  # a dead worker shows up twice: pipe and sentinel
            for ready in wait(list(conns) + list(sentinels)):
                w = conns.get(ready, sentinels.get(ready))
                if w in handled or w not in busy:
                    continue
                handled.add(w)
                t = busy[w]
                try:
                    res = self.workers[w][1].recv()
                except (EOFError, OSError):
                    res = None
                if isinstance(res, str):  # the worker caught an exception: not worth retrying
                    del busy[w]
                    bar.close()
                    raise RolloutError(
                        f"episode seed={tasks[t].seed} goal={tasks[t].goal} raised:\n{res}"
                    )
                if res is not None and (res.seed, res.goal) != (tasks[t].seed, tasks[t].goal):
                    raise RolloutError(f"worker {w} answered for another episode ({res.seed})")
                if res is None:
                    attempts[t] += 1
                    code = self.workers[w][0].exitcode
                    if attempts[t] >= self.max_attempts:
                        bar.close()
                        raise RolloutError(
                            f"episode seed={tasks[t].seed} goal={tasks[t].goal} crashed its "
                            f"worker {attempts[t]} times (last exit code {code})"
                        )
                    bar.write(f"worker {w} died (exit code {code}); restarting, re-running")
                    del busy[w]
                    self._restart(w)
                    queue.append(t)
                else:
                    res.attempts = attempts[t] + 1
                    results[t] = res
                    del busy[w]
                    bar.update(1)
                if queue and w not in busy:
                    dispatch(w)
        bar.close()
        return results  # type: ignore[return-value]

    def close(self) -> None:
        """Stop the workers."""
        for slot in self.workers:
            if slot is None:
                continue
            p, conn = slot
            try:
                conn.send(None)
            except (OSError, BrokenPipeError):
                pass
            p.join(timeout=10)
            if p.is_alive():
                p.kill()
        self.workers = []

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["EpisodeResult", "EpisodeTask", "PolicySpec"]
