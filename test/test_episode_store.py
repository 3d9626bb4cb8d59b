"""The recorded-episode cache: what is kept is read back exactly, what is not whole is re-run.

Protects the store behind the manipulation study and the deployment value: chunks round-trip
(float32), a chunk whose data is corrupt, half written or from other settings is never read as
data (it is removed and its episodes simulated again, once), and a resumed run simulates only
what is missing, with the same episodes as a run that never stopped.
"""

import json

import numpy as np
import pytest

from salt_ros.rollouts.episode_store import EpisodeKey, EpisodeStore
from salt_ros.rollouts.pool import EpisodeResult

SIM = {"control_freq": 10.0, "horizon": 20, "position_noise": 0.04, "joint_noise": 0.25}


def key(**kw) -> EpisodeKey:
    return EpisodeKey.of({**SIM, "fast_control": True}, "ab" * 32, 20, kw.get("base", 5_000_000))


def fake_episode(seed: int, goal: int, steps: int) -> EpisodeResult:
    """An episode's arrays with values that show any mix-up (seed and step in each entry)."""
    r = EpisodeResult(seed, goal, outcome=seed % 3, steps=steps, attempts=1 + seed % 2)
    t = np.arange(steps, dtype=np.float64)[:, None]
    r.scenes = seed + t / 100 + np.arange(30) / 1e4
    r.actions = -(seed + t / 100 + np.arange(7) / 1e4)
    r.joints = seed / 2 + t + np.arange(14) / 1e3
    r.final_scene = np.full(30, seed + 0.5)
    r.final_joints = np.full(14, seed - 0.5)
    return r


def chunk_of(store: EpisodeStore, c: int, steps=(3, 5)) -> list[EpisodeResult]:
    seeds = store._seeds(c)
    return [fake_episode(s, i % 3, steps[i % len(steps)]) for i, s in enumerate(seeds)]


def test_a_chunk_round_trips_in_float32(tmp_path):
    store = EpisodeStore(tmp_path, key(), chunk=2)
    rows = chunk_of(store, 1)
    store.save_chunk(1, rows)
    back = store.load_chunk(1)
    assert [(r.seed, r.goal, r.outcome, r.steps, r.attempts) for r in back] == [
        (r.seed, r.goal, r.outcome, r.steps, r.attempts) for r in rows
    ]
    for a, b in zip(rows, back, strict=True):
        for name in ("scenes", "actions", "joints", "final_scene", "final_joints"):
            want = np.asarray(getattr(a, name), np.float32)
            assert getattr(b, name).dtype == np.float32
            assert np.array_equal(getattr(b, name), want), name
    info = json.loads(store._paths(1)[1].read_text())
    assert info["seeds"] == [5_000_002, 5_000_003] and info["rows"] == 8


def test_the_key_ignores_only_the_speed_switch():
    a = key()
    assert EpisodeKey.of({**SIM, "fast_control": False}, "ab" * 32, 20, 5_000_000) == a
    assert EpisodeKey.of({**SIM, "joint_noise": 0.2}, "ab" * 32, 20, 5_000_000).digest() != (
        a.digest()
    )
    assert EpisodeKey.of(SIM, "cd" * 32, 20, 5_000_000).digest() != a.digest()
    assert key(base=6_000_000).digest() != a.digest()
    assert a.task(4).seed == 5_000_004 and a.task(4).goal == 1 and a.task(4).record


@pytest.mark.parametrize(
    "damage, why",
    [
        ("flip a byte of the data", "does not match its sha256"),
        ("remove the record", "has no record"),
        ("record of another key", "other settings or seeds"),
        ("record of other seeds", "other settings or seeds"),
        ("unparsable record", "does not parse"),
        ("truncated data, record rewritten", "does not load"),
    ],
)
def test_a_damaged_chunk_is_never_read_and_is_removed(tmp_path, damage, why):
    store = EpisodeStore(tmp_path, key(), chunk=2, log=(said := []).append)
    store.save_chunk(0, chunk_of(store, 0))
    npz, meta = store._paths(0)
    info = json.loads(meta.read_text())
    if damage == "flip a byte of the data":
        data = bytearray(npz.read_bytes())
        data[len(data) // 2] ^= 0xFF
        npz.write_bytes(bytes(data))
    elif damage == "remove the record":
        meta.unlink()
    elif damage == "record of another key":
        info["key"]["sim"]["joint_noise"] = 0.3
        meta.write_text(json.dumps(info))
    elif damage == "record of other seeds":
        info["seeds"] = [1, 2]
        meta.write_text(json.dumps(info))
    elif damage == "unparsable record":
        meta.write_text("{not json")
    else:  # a data file cut short whose record was made to match it: it must fail to load
        from salt_ros.rollouts.episode_store import _sha256

        npz.write_bytes(npz.read_bytes()[:200])
        info["sha256"] = _sha256(npz)
        meta.write_text(json.dumps(info))
    assert store.load_chunk(0) is None
    assert len(said) == 1 and why in said[0] and "re-running" in said[0]
    assert not npz.exists() and not meta.exists()


def test_a_chunk_must_hold_its_own_seeds(tmp_path):
    store = EpisodeStore(tmp_path, key(), chunk=2)
    with pytest.raises(ValueError, match="must hold the seeds"):
        store.save_chunk(1, chunk_of(store, 0))


def test_missing_chunks_without_a_pool_are_an_error_not_a_shorter_list(tmp_path):
    store = EpisodeStore(tmp_path, key(), chunk=2)
    store.save_chunk(0, chunk_of(store, 0))
    assert [r.seed for r in store.episodes(2)] == [5_000_000, 5_000_001]
    with pytest.raises(ValueError, match="1 chunks are not recorded"):
        store.episodes(3)


def test_the_recorded_prefix_stops_at_the_first_missing_chunk(tmp_path):
    store = EpisodeStore(tmp_path, key(), chunk=2)
    assert store.recorded_prefix(6) == []
    store.save_chunk(0, chunk_of(store, 0))
    store.save_chunk(2, chunk_of(store, 2))  # chunk 1 missing: episodes 4, 5 are not a prefix
    assert [r.seed for r in store.recorded_prefix(6)] == [5_000_000, 5_000_001]
    store.save_chunk(1, chunk_of(store, 1))
    assert len(store.recorded_prefix(6)) == 6 and len(store.recorded_prefix(4)) == 4


@pytest.mark.sim
def test_a_stopped_recording_resumes_with_the_same_episodes(tmp_path):
    """Real episodes through a real pool: a damaged chunk is simulated again, and only it."""
    from salt_ros.core.model_store import load_model
    from salt_ros.envs.robosuite_tabletop import SimConfig
    from salt_ros.rollouts.pool import PolicySpec, RolloutPool
    from salt_ros.tasks import get_task

    policy, info = load_model(get_task("manip").model_dir, "policy.pt", kind="policy")
    spec = PolicySpec.of_module(policy, info["sha256"])
    sim = SimConfig(position_noise=0.04, joint_noise=0.25, horizon=20)
    simulated = []

    class Counted(RolloutPool):  # the real pool, counting the episodes it is given
        def run(self, tasks, *args, **kw):
            simulated.extend(t.seed for t in tasks)
            return super().run(tasks, *args, **kw)

    store = EpisodeStore(tmp_path, EpisodeKey.of(vars(sim), info["sha256"], 12, 5_000_000), 2)
    with Counted(1, sim) as pool:
        first = store.episodes(6, lambda: contextlib_null(pool), spec, progress=False)
        assert simulated == list(range(5_000_000, 5_000_006))
        npz = store._paths(1)[0]
        npz.write_bytes(npz.read_bytes()[:-10])  # chunk 1 damaged
        simulated.clear()
        again = store.episodes(6, lambda: contextlib_null(pool), spec, progress=False)
        assert simulated == [5_000_002, 5_000_003]  # only the damaged chunk, once
    for a, b in zip(first, again, strict=True):
        assert (a.seed, a.goal, a.outcome, a.steps) == (b.seed, b.goal, b.outcome, b.steps)
        for name in ("scenes", "joints", "actions"):  # as stored (float32), first run or not
            assert getattr(a, name).dtype == np.float32, name
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.joints.shape == (a.steps, 14) and a.scenes.shape == (a.steps, 30)


def contextlib_null(pool):
    """The open pool, as a context manager that leaves it open."""
    import contextlib

    return contextlib.nullcontext(pool)
