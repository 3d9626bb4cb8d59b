"""The start-sensitivity probe: its perturbations, its counts and its ceiling, and its cache."""

import numpy as np
import pytest

from salt_ros.core.outcome import Outcome
from salt_ros.evaluation.manip_sensitivity import ceiling_f1, directions, summarise

OK, FAIL = int(Outcome.REACHED), int(Outcome.FAILED)


def test_each_perturbation_has_its_scales_norm_and_the_draws_are_the_seeds():
    d = directions(7, [0.003, 0.03], 3)
    assert [e for e, _ in d] == [0.003] * 3 + [0.03] * 3
    for eps, dq in d:
        assert dq.shape == (7,) and np.linalg.norm(dq) == pytest.approx(eps)
    again = directions(7, [0.003, 0.03], 3)
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(d, again, strict=True))
    assert not np.array_equal(d[0][1], directions(8, [0.003], 1)[0][1])


def test_the_ceiling_is_the_expected_f1_of_approving_where_success_is_likely():
    # certain starts: a perfect monitor
    assert ceiling_f1(np.array([1.0, 1.0, 0.0])) == pytest.approx(1.0)
    # p = 0.75 approved, p = 0.25 flagged: TP 0.75, FP 0.25, FN 0.25
    assert ceiling_f1(np.array([0.75, 0.25])) == pytest.approx(2 * 0.75 / (1.5 + 0.5))
    assert np.isnan(ceiling_f1(np.array([0.0, 0.0])))


def test_flips_are_counted_per_scale_against_the_nominal_episode():
    pert = [(0.003, None), (0.01, None), (0.03, None)]
    starts = [
        {"outcomes": [OK, OK, OK, FAIL], "perturbed": pert, "gaps": [0.001, 0.005, 0.02]},
        {"outcomes": [FAIL, FAIL, OK, OK], "perturbed": pert, "gaps": [0.001, 0.004, 0.01]},
        # a time-out is a failure: no flip against a failed nominal episode
        {"outcomes": [FAIL, 2, FAIL, FAIL], "perturbed": pert, "gaps": [0.002, 0.006, 0.01]},
    ]
    r = summarise(starts, [0.003, 0.01, 0.03], ceiling_scale=0.01)
    by = {row["eps"]: row for row in r["per_scale"]}
    assert [by[e]["flipped"] for e in (0.003, 0.01, 0.03)] == [0, 1, 2]
    assert by[0.03]["share"] == pytest.approx(2 / 3)
    assert by[0.003]["state_gap_median"] == pytest.approx(0.001)
    assert r["replicas_per_start"] == 3 and r["mixed_starts"] == 1
    # p = 1, 1/3, 0: approve the first only
    assert r["ceiling_f1"] == pytest.approx(2 * 1 / (2 * 1 + 0 + 1 / 3))
    assert r["nominal_success"] == pytest.approx(1 / 3)


@pytest.mark.sim
def test_the_probe_moves_the_arm_by_millimetres_and_resumes(tmp_path, monkeypatch):
    from salt_ros.core.config import deployment_config, load_config
    from salt_ros.evaluation import manip_sensitivity
    from salt_ros.rollouts import pool

    cfg = deployment_config(load_config("params/manip_offline.yaml"))
    cfg["paths"]["artifacts"] = str(tmp_path)
    cfg["sim"]["horizon"] = 6
    cfg["sensitivity"].update(starts=3, chunk=2, draws=1, scales=[0.003, 0.03], workers=0)
    ran = []
    real = pool.run_episode

    def counted(sim, act, task, env=None):
        ran.append((task.seed, task.arm))
        return real(sim, act, task, env)

    monkeypatch.setattr(pool, "run_episode", counted)
    first = manip_sensitivity.run(cfg, progress=False)
    assert first["episodes"] == len(ran) == 3 * 3
    by = {r["eps"]: r for r in first["per_scale"]}
    # 0.003 rad moves the state by about a millimetre, 0.03 rad by about a centimetre
    assert 1e-4 < by[0.003]["state_gap_max"] < 3e-3 < by[0.03]["state_gap_median"] < 3e-2
    arms = [np.array(a) for s, a in ran if s == ran[0][0]]
    assert np.linalg.norm(arms[1] - arms[0]) == pytest.approx(0.003, rel=1e-6)
    (folder,) = tmp_path.glob("sensitivity_*")
    (folder / "chunk_001.json").unlink()
    ran.clear()
    again = manip_sensitivity.run(cfg, progress=False)
    assert {s for s, _ in ran} == {cfg["sensitivity"]["seed_base"] + 2}  # the lost chunk only
    assert again["per_start"] == first["per_start"]
    manip_sensitivity.write_report(cfg, again, tmp_path / "report")
    assert (tmp_path / "report" / "sensitivity.png").stat().st_size > 0
    assert "success differs" in (tmp_path / "report" / "sensitivity.md").read_text()
