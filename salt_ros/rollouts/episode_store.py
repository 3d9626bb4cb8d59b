"""Recorded tabletop episodes on disk, keyed by what decides them: a run that stops resumes.

An episode is a pure function of its settings (the simulation's config, the policy's bytes, the
horizon) and its seed, so episodes are cached by those: the folder ``<root>/<digest of the
key>/`` holds chunks of consecutive episodes (``chunk_<i>.npz``, the arrays, and
``chunk_<i>.json``, the key, the seeds, the counts and the npz's sha256). The json is written
last and atomically: a chunk counts as done only when its json is there, names the same key and
seeds, and the npz has that sha256 and loads with the announced shapes. Anything else (a half
written chunk, another config's, a corrupt file) is reported, removed and run again; it is never
read as data. Episode ``i`` of a store has seed ``seed_base + i`` and goal object ``i % 3``.

Chunks are written as their episodes come back from the pool (``RolloutPool.run``'s
``on_result``), so a run stopped at any point keeps every finished chunk, and the next run
simulates only the episodes it lacks, each once.

    python -m salt_ros.rollouts.episode_store --config params/manip_offline.yaml [--episodes N]
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from salt_ros.rollouts.pool import EpisodeResult, EpisodeTask

#: Per-step arrays of a chunk (all episodes' steps one after the other) and their widths.
STEP_ARRAYS = {"scenes": 30, "actions": 7, "joints": 14}
#: Per-episode arrays.
FINAL_ARRAYS = {"final_scene": 30, "final_joints": 14}
FORMAT = 1


@dataclass(frozen=True)
class EpisodeKey:
    """What decides a store's episodes, besides each one's seed."""

    sim: dict  # SimConfig fields, without the speed switch (it does not change a result)
    policy_sha256: str  # of the policy's file (its manifest records it)
    max_steps: int
    seed_base: int
    format: int = FORMAT

    @classmethod
    def of(cls, sim_config: dict, policy_sha256: str, max_steps: int, seed_base: int):
        """The key of episodes run with these settings."""
        sim = {k: v for k, v in sim_config.items() if k != "fast_control"}
        return cls(sim, str(policy_sha256), int(max_steps), int(seed_base))

    def digest(self) -> str:
        """A short, stable name for the key (its folder)."""
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def task(self, i: int) -> EpisodeTask:
        """Episode ``i``: seed ``seed_base + i``, goal ``i % 3``, recorded."""
        return EpisodeTask(self.seed_base + i, i % 3, self.max_steps, record=True)


class EpisodeStore:
    """The episodes of one key under ``root``, in chunks of ``chunk``."""

    def __init__(self, root: str | Path, key: EpisodeKey, chunk: int = 25, log=None):
        if chunk < 1:
            raise ValueError("chunk must be >= 1")
        self.key, self.chunk = key, int(chunk)
        self.folder = Path(root) / key.digest()
        self.log = log or (lambda msg: print(msg, file=sys.stderr))

    # ------------------------------------------------------------------ files
    def _paths(self, c: int) -> tuple[Path, Path]:
        return self.folder / f"chunk_{c:05d}.npz", self.folder / f"chunk_{c:05d}.json"

    def _seeds(self, c: int) -> list[int]:
        first = c * self.chunk
        return [self.key.seed_base + i for i in range(first, first + self.chunk)]

    def load_chunk(self, c: int) -> list[EpisodeResult] | None:
        """Chunk ``c``'s episodes, or None when it is not complete and valid (then removed)."""
        npz, meta = self._paths(c)
        if not meta.exists():
            if npz.exists():
                self._drop(c, "its data has no record (a write that did not finish)")
            return None
        try:
            info = json.loads(meta.read_text())
        except (OSError, ValueError) as exc:
            self._drop(c, f"its record does not parse ({exc})")
            return None
        if info.get("key") != asdict(self.key) or info.get("seeds") != self._seeds(c):
            self._drop(c, "it was recorded with other settings or seeds")
            return None
        try:
            if _sha256(npz) != info.get("sha256"):
                self._drop(c, "its data does not match its sha256 (corrupt or replaced)")
                return None
            with np.load(npz) as z:
                return self._decode(z, info)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            self._drop(c, f"its data does not load ({exc})")
            return None

    def _decode(self, z, info: dict) -> list[EpisodeResult]:
        n, steps = len(info["seeds"]), np.asarray(z["steps"], dtype=np.int64)
        if steps.shape != (n,) or int(steps.sum()) != int(info["rows"]):
            raise ValueError("step counts disagree with the record")
        for name, width in STEP_ARRAYS.items():
            if z[name].shape != (int(info["rows"]), width):
                raise ValueError(f"{name} has shape {z[name].shape}")
        for name, width in FINAL_ARRAYS.items():
            if z[name].shape != (n, width):
                raise ValueError(f"{name} has shape {z[name].shape}")
        ends = np.cumsum(steps)
        out = []
        for i in range(n):
            a, b = int(ends[i] - steps[i]), int(ends[i])
            r = EpisodeResult(
                int(z["seed"][i]), int(z["goal"][i]), int(z["outcome"][i]), int(steps[i])
            )
            r.attempts = int(z["attempts"][i])
            r.scenes, r.actions, r.joints = (np.array(z[k][a:b]) for k in STEP_ARRAYS)
            r.final_scene, r.final_joints = (np.array(z[k][i]) for k in FINAL_ARRAYS)
            out.append(r)
        return out

    def save_chunk(self, c: int, results: list[EpisodeResult]) -> None:
        """Write chunk ``c`` (float32 arrays), its json last; both atomically."""
        if [r.seed for r in results] != self._seeds(c):
            raise ValueError(f"chunk {c} must hold the seeds {self._seeds(c)[0]}...")
        self.folder.mkdir(parents=True, exist_ok=True)
        npz, meta = self._paths(c)
        arrays = {
            "seed": np.array([r.seed for r in results], dtype=np.int64),
            "goal": np.array([r.goal for r in results], dtype=np.int64),
            "outcome": np.array([r.outcome for r in results], dtype=np.int64),
            "steps": np.array([r.steps for r in results], dtype=np.int64),
            "attempts": np.array([r.attempts for r in results], dtype=np.int64),
        }
        for name, width in STEP_ARRAYS.items():
            arrays[name] = np.concatenate(
                [np.asarray(getattr(r, name), np.float32).reshape(-1, width) for r in results]
            )
        for name, width in FINAL_ARRAYS.items():
            arrays[name] = np.stack(
                [np.asarray(getattr(r, name), np.float32).reshape(width) for r in results]
            )
        if int(arrays["steps"].sum()) != arrays["scenes"].shape[0]:
            raise ValueError("an episode's recorded steps differ from its step count")
        tmp = npz.with_name(npz.name + f".{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, npz)
        info = {
            "key": asdict(self.key),
            "seeds": self._seeds(c),
            "rows": int(arrays["scenes"].shape[0]),
            "sha256": _sha256(npz),
            "outcomes": {str(k): int((arrays["outcome"] == k).sum()) for k in (0, 1, 2)},
        }
        tmp = meta.with_name(meta.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(info, indent=1))
        os.replace(tmp, meta)

    def _drop(self, c: int, why: str) -> None:
        self.log(f"episode store: chunk {c} of {self.folder} is not used: {why}; re-running it")
        for p in self._paths(c):
            p.unlink(missing_ok=True)

    # ------------------------------------------------------------------ episodes
    def cached(self, n: int) -> dict[int, list[EpisodeResult]]:
        """The complete, valid chunks among the first ``n`` episodes' chunks."""
        chunks = -(-n // self.chunk)
        return {c: r for c in range(chunks) if (r := self.load_chunk(c)) is not None}

    def recorded_prefix(self, n: int) -> list[EpisodeResult]:
        """Episodes 0 .. k-1 of the first ``n``'s chunks, up to the first chunk not recorded."""
        have = self.cached(n)
        chunks = 0
        while chunks in have:
            chunks += 1
        return [r for c in range(chunks) for r in have[c]]

    def episodes(self, n: int, open_pool=None, policy_spec=None, progress: bool = True):
        """Episodes ``0 .. n-1`` (``n`` rounded up to whole chunks are kept on disk).

        Cached chunks are read; the others are simulated in the pool ``open_pool()`` returns
        (a context manager: opened only if something is missing) and saved chunk by chunk.
        """
        chunks = -(-n // self.chunk)
        have = self.cached(n)
        missing = [c for c in range(chunks) if c not in have]
        if missing:
            if open_pool is None or policy_spec is None:
                raise ValueError(f"{len(missing)} chunks are not recorded and no pool was given")
            tasks = [self.key.task(i) for c in missing for i in self._indices(c)]
            pending: dict[int, dict[int, EpisodeResult]] = {c: {} for c in missing}

            def keep(t: int, result: EpisodeResult) -> None:
                c = missing[t // self.chunk]
                pending[c][result.seed] = result
                if len(pending[c]) == self.chunk:
                    done = [pending[c][s] for s in self._seeds(c)]
                    self.save_chunk(c, done)
                    # What a later run reads (float32), so a first run returns the same arrays.
                    have[c] = self.load_chunk(c)
                    if have[c] is None:
                        raise OSError(f"chunk {c} of {self.folder} did not read back")
                    del pending[c]

            self.log(
                f"episode store {self.folder}: {len(have)} of {chunks} chunks recorded; "
                f"simulating {len(tasks)} episodes"
            )
            with open_pool() as pool:
                pool.run(tasks, policy_spec, progress, desc="deployment episodes", on_result=keep)
        return [r for c in range(chunks) for r in have[c]][:n]

    def _indices(self, c: int) -> range:
        return range(c * self.chunk, (c + 1) * self.chunk)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def store_of(cfg: dict, policy_sha256: str) -> EpisodeStore:
    """The episode store a config names (its ``episodes`` section and its ``sim``)."""
    e = cfg["episodes"]
    key = EpisodeKey.of(cfg["sim"], policy_sha256, int(cfg["sim"]["horizon"]), e["seed_base"])
    return EpisodeStore(e["folder"], key, int(e["chunk"]))


def main(argv: list[str] | None = None) -> None:
    """Command line: record (or complete) the config's deployment episodes."""
    from salt_ros.core.config import deployment_config, load_stage_config, stage_parser
    from salt_ros.core.model_store import load_model
    from salt_ros.rollouts.kinds import POOL
    from salt_ros.rollouts.pool import PolicySpec

    ap = stage_parser(__doc__)
    ap.add_argument("--episodes", type=int, default=None, help="default: episodes.count")
    args = ap.parse_args(argv)
    cfg = deployment_config(load_stage_config(args))
    policy, info = load_model(cfg["paths"]["models"], "policy.pt", kind="policy")
    spec = PolicySpec.of_module(policy, info["sha256"])
    store = store_of(cfg, info["sha256"])
    n = int(args.episodes or cfg["episodes"]["count"])
    workers = int(cfg.get("workers", 2))
    results = store.episodes(n, lambda: POOL.open(cfg, workers), spec, progress=True)
    counts = np.bincount([r.outcome for r in results], minlength=3)
    steps = sum(r.steps for r in results)
    print(
        f"{len(results)} episodes in {store.folder}: {counts[0]} lifted, {counts[1]} failed, "
        f"{counts[2]} timed out; {steps} steps"
    )


if __name__ == "__main__":
    main()
