"""Simulated tabletop episodes in parallel on Ray actors, with crash recovery.

Every evaluation script that needs robosuite rollouts (demonstrations, BC checkpoint
selection, value labels, Table I) goes through :class:`RolloutPool`. Each worker is a Ray actor
that owns one :class:`~salt_ros.envs.robosuite_tabletop.TabletopSim`; an episode is fully
determined by its task (seed, goal, policy), so results do not depend on which worker ran it.
A worker that dies surfaces as Ray's ``RayActorError``: the pool starts a new actor in its
place and submits the episode again with the next attempt number; an episode that kills
workers ``max_attempts`` times raises :class:`RolloutError`. Nothing is dropped silently.

Ray runs locally by default (started here, sized to the machine, no dashboard, quiet); an
existing cluster is used when ``address`` or ``RAY_ADDRESS`` names one (the offline commands'
``--ray-address``). A Ray already initialised in this process is reused as it is.

Ground truth per step is :func:`salt_ros.rollouts.batched.step_outcome` on the 20D state:
REACHED when the goal object is lifted with no failure before, FAILED when h > 0, TIMED_OUT at
``max_steps``.
"""

from __future__ import annotations

import io
import logging
import os
import sys
import traceback
from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from salt_ros.core.outcome import Outcome, step_outcome

RAY_TEMP_DIR = "/tmp/ray"  # Ray's sockets live below it: a long path breaks the 107-byte limit
# A local Ray's node address: loopback, so that Ray's processes talk over loopback only. Not
# 127.0.0.1, which Ray replaces with the machine's network address.
LOCAL_NODE_IP = "127.0.0.2"


class RolloutError(RuntimeError):
    """An episode could not be run (its worker crashed every time, or it raised)."""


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
    arm: tuple[float, ...] | None = None  # start the arm here (7 rad) instead of the seed's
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
    joints: np.ndarray | None = None  # [T, 14] the arm's joint angles (rad) and velocities
    final_joints: np.ndarray | None = None  # [14] with the final scene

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
    if task.arm is not None:
        scene = sim.set_arm(task.arm)
    scenes, actions, joints = [], [], []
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
            joints.append(sim.joints())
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
        res.joints = np.array(joints).reshape(-1, 14)
        res.final_joints = sim.joints()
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


class SimWorker:
    """One simulator; the body of a pool's Ray actor (``ray.remote`` is applied by the pool)."""

    def __init__(self, sim_config: dict):
        torch.set_num_threads(1)  # one core per simulator: the actor reserves one CPU
        from salt_ros.envs.robosuite_tabletop import SimConfig, TabletopSim
        from salt_ros.envs.tabletop_spec import TabletopTask

        self.sim = TabletopSim(SimConfig(**sim_config))
        self.env = TabletopTask()
        self.cache: dict = {}

    def ready(self) -> bool:
        """True once the simulator is built (the pool waits for it)."""
        return True

    def episode(self, task: EpisodeTask, spec: PolicySpec, attempt: int) -> EpisodeResult | str:
        """The episode's result, or the traceback of the exception it raised."""
        if attempt < task.crash_on_attempts:
            os._exit(17)  # a real crash: the process is gone without a word
        try:
            return run_episode(
                self.sim, make_actor(spec, self.cache, task.noise_seed), task, self.env
            )
        except Exception:  # noqa: BLE001 - a bug, not a crash: report it with its traceback
            return traceback.format_exc()


def connect_ray(workers: int, address: str | None = None) -> bool:
    """Make sure Ray is initialised; True when this call started it.

    An initialised Ray is kept as it is. Otherwise ``address`` (or ``RAY_ADDRESS``) names a
    cluster to join; without one a local Ray starts with ``max(workers, cores)`` CPUs, no
    dashboard, and workers' output kept out of this terminal.
    """
    import ray

    if ray.is_initialized():
        return False
    quiet = {"log_to_driver": False, "configure_logging": True, "logging_level": logging.WARNING}
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address, **quiet)
    else:
        # "local", not None: None would join a cluster left running by ``ray start``.
        local = {
            "include_dashboard": False,
            "num_cpus": max(workers, os.cpu_count() or 1),
            "_temp_dir": RAY_TEMP_DIR,
            # Ray runs workers at nice 15; simulators are the work here, not background jobs.
            "_system_config": {"worker_niceness": 0},
        }
        if sys.platform == "linux":  # elsewhere Ray keeps to 127.0.0.1 by itself
            local["_node_ip_address"] = LOCAL_NODE_IP
        ray.init(address="local", **local, **quiet)
    return True


class RolloutPool:
    """``workers`` Ray actors running episodes; use as a context manager.

    ``address``: a Ray cluster (``host:port``) to run on; default ``RAY_ADDRESS``, else a Ray
    started on this machine for the pool's lifetime.
    """

    # Building a simulator or running an episode takes seconds: this long without any answer
    # means the workers are stuck (or wait for CPUs that Ray does not have free).
    timeout_s = 600.0

    @classmethod
    def of_config(cls, cfg: dict, workers: int | None = None) -> RolloutPool:
        """The pool a stage's config asks for: ``workers`` (default 2) on its ``sim``."""
        from salt_ros.envs.robosuite_tabletop import SimConfig

        n = int(cfg.get("workers", 2)) if workers is None else int(workers)
        return cls(n, SimConfig(**cfg["sim"]))

    def __init__(
        self, workers: int = 2, sim_config=None, max_attempts: int = 3, address: str | None = None
    ):
        import ray

        from salt_ros.envs.robosuite_tabletop import SimConfig

        if workers < 1 or max_attempts < 1:
            raise ValueError("need at least one worker and one attempt")
        self.sim_config = asdict(sim_config or SimConfig())
        self.max_attempts = max_attempts
        self.restarts = 0
        self.actors: list = []
        self._starting: dict[int, object] = {}  # actor index -> its ready call, until answered
        self._owns_ray = connect_ray(workers, address)
        try:
            cpus = ray.cluster_resources().get("CPU", 0)
            if cpus < workers:  # the extra actors would wait forever for a CPU
                raise RolloutError(f"{workers} workers need {workers} CPUs; Ray has {cpus:g}")
            # No Ray restarts or task retries: the pool replaces a dead actor and re-submits the
            # episode itself, so that the attempt number reaches the worker. (Calls to a
            # restarting actor fail at once, each a retry used up; calls to a new actor wait.)
            self._actor = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(SimWorker)
            self.actors = [self._actor.remote(self.sim_config) for _ in range(workers)]
            refs = [a.ready.remote() for a in self.actors]
            _, late = ray.wait(refs, num_returns=len(refs), timeout=self.timeout_s)
            if late:
                raise RolloutError(
                    f"{len(late)} of {workers} workers did not start: {self._why()}"
                )
            for i, ref in enumerate(refs):
                try:
                    ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise RolloutError(f"worker {i} did not start: {exc}") from exc
        except BaseException:
            self.close()
            raise

    def _why(self) -> str:
        import ray

        free = ray.available_resources().get("CPU", 0)
        return f"no answer in {self.timeout_s:g} s ({free:g} CPUs free in Ray)"

    def _replace(self, w: int):
        """Put a new actor in place of dead actor ``w``; its ready call, answered once built."""
        import ray

        ray.kill(self.actors[w], no_restart=True)  # if only unreachable, free its CPU
        self.actors[w] = self._actor.remote(self.sim_config)
        self.restarts += 1
        self._starting[w] = self.actors[w].ready.remote()
        return self._starting[w]

    def run(
        self,
        tasks: list[EpisodeTask],
        policy: PolicySpec,
        progress: bool = True,
        desc="episodes",
        on_result=None,
    ) -> list[EpisodeResult]:
        """Run every task; results in the tasks' order.

        ``on_result(index, result)`` is called as each episode comes back (in any order), so
        that a caller can keep what is done before the whole run ends.

        If the run fails, episodes still running finish on their actors and are ignored: each
        answer belongs to its own call, so none can be read as an answer of the next run.
        """
        import ray
        from ray.exceptions import RayActorError, RayTaskError

        results: list[EpisodeResult | None] = [None] * len(tasks)
        attempts = [0] * len(tasks)
        queue = deque(range(len(tasks)))
        idle = deque(w for w in range(len(self.actors)) if w not in self._starting)
        # ObjectRef -> (task index, actor index); task None: a new actor's ready call
        running: dict = {ref: (None, w) for w, ref in self._starting.items()}
        spec = ray.put(policy)  # the policy's bytes go to the object store once per run
        bar = tqdm(total=len(tasks), desc=desc, disable=not progress)
        try:
            while queue or len(running) > len(self._starting):  # episodes still out
                while queue and idle:  # one episode per actor: the fast ones take more
                    t, w = queue.popleft(), idle.popleft()
                    ref = self.actors[w].episode.remote(tasks[t], spec, attempts[t])
                    running[ref] = (t, w)
                ready, _ = ray.wait(list(running), num_returns=1, timeout=self.timeout_s)
                if not ready:
                    raise RolloutError(f"the workers are stuck: {self._why()}")
                done = ready[0]
                t, w = running.pop(done)
                if t is None:
                    try:
                        ray.get(done)
                    except RayActorError as exc:
                        raise RolloutError(f"worker {w} could not be restarted: {exc}") from exc
                    del self._starting[w]
                    idle.append(w)
                    continue
                task = tasks[t]
                try:
                    res = ray.get(done)
                except RayActorError as exc:  # the actor's process died (or is unreachable)
                    attempts[t] += 1
                    running[self._replace(w)] = (None, w)
                    why = str(exc).strip().splitlines()[0][:160]
                    if attempts[t] >= self.max_attempts:
                        raise RolloutError(
                            f"episode seed={task.seed} goal={task.goal} crashed its worker "
                            f"{attempts[t]} times (last: {why})"
                        ) from exc
                    bar.write(f"worker {w} died ({why}); restarting, re-running")
                    queue.appendleft(t)
                    continue
                except RayTaskError as exc:  # e.g. the task's arguments did not deserialise
                    res = str(exc)
                if isinstance(res, str):  # the episode raised: a bug, not worth retrying
                    raise RolloutError(f"episode seed={task.seed} goal={task.goal} raised:\n{res}")
                idle.append(w)
                results[t] = _owned(res, attempts[t] + 1)
                bar.update(1)
                if on_result is not None:
                    on_result(t, results[t])
        finally:
            bar.close()
        return results  # type: ignore[return-value]

    def close(self) -> None:
        """Stop the actors, and Ray itself when this pool started it."""
        import ray

        if ray.is_initialized():  # else the actors went with it
            for a in self.actors:
                ray.kill(a, no_restart=True)
        self.actors = []
        self._starting = {}
        if self._owns_ray:
            ray.shutdown()
            self._owns_ray = False

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _owned(res: EpisodeResult, attempts: int) -> EpisodeResult:
    """``res`` with its attempt count and arrays of its own.

    Ray hands numpy arrays out as read-only views of its object store: copies keep them
    writable, as the episode's own arrays are, and let the store free the object.
    """
    res.attempts = attempts
    for name in ("scenes", "actions", "final_scene", "joints", "final_joints"):
        if getattr(res, name) is not None:
            setattr(res, name, np.array(getattr(res, name)))
    return res


__all__ = [
    "EpisodeResult",
    "EpisodeTask",
    "PolicySpec",
    "RolloutError",
    "RolloutPool",
    "make_actor",
    "run_episode",
]
