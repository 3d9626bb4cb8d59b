"""load_config and its section.key=value overrides.

Protects how a run's settings are read: YAML loading and overrides, so that a run is what its
command line says.
"""

from __future__ import annotations

import dataclasses

import pytest

from salt_ros.core.config import ConfigError, apply_overrides, load_config
from salt_ros.learning.bc import BCConfig

YAML = """\
a:
  b: 1
  name: first
bc:
  epochs: 500
  network: {hidden: 128}
top: 2
"""


@pytest.fixture
def cfg_file(tmp_path):
    p = tmp_path / "cfg.yaml"
    p.write_text(YAML)
    return p


def test_load_without_overrides(cfg_file):
    cfg = load_config(cfg_file)
    assert cfg == {
        "a": {"b": 1, "name": "first"},
        "bc": {"epochs": 500, "network": {"hidden": 128}},
        "top": 2,
    }


def test_overrides_are_parsed_as_yaml(cfg_file):
    cfg = load_config(
        str(cfg_file),
        [
            "a.b=1.0e-3",
            "a.name=second=2",  # only the first '=' splits
            "bc.network.hidden=64",
            "bc.epochs=[1, 2.5, x]",
            "top=hello",
        ],
    )
    assert cfg["a"]["b"] == pytest.approx(1e-3) and isinstance(cfg["a"]["b"], float)
    assert cfg["a"]["name"] == "second=2"
    assert cfg["bc"] == {"epochs": [1, 2.5, "x"], "network": {"hidden": 64}}
    assert cfg["top"] == "hello"
    assert load_config(cfg_file, ["a.b=true", "bc.epochs=null"])["a"]["b"] is True
    # and a stage config built from it sees the override
    assert BCConfig.from_dict(cfg["bc"]).network == {"hidden": 64}


def test_apply_overrides_copies():
    base = {"a": {"b": 1}}
    out = apply_overrides(base, ["a.b=2"])
    assert out == {"a": {"b": 2}} and base == {"a": {"b": 1}}


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize("text", ["a: [1, 2\n", "a: b: c\n", "key: 'unterminated\n", "\tx: 1\n"])
def test_malformed_yaml(tmp_path, text):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)


@pytest.mark.parametrize("text", ["- 1\n- 2\n", "just a string\n", ""])
def test_top_level_must_be_a_mapping(tmp_path, text):
    p = tmp_path / "list.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match="mapping"):
        load_config(p)


def test_bad_overrides(cfg_file):
    with pytest.raises(ConfigError, match="section.key=value"):
        load_config(cfg_file, ["a.b"])
    with pytest.raises(ConfigError, match="not a section"):
        load_config(cfg_file, ["a.b.c=1"])  # a.b is the scalar 1
    with pytest.raises(ConfigError, match="not a section"):
        load_config(cfg_file, ["top.x=1"])


@pytest.mark.parametrize(
    "item, near",
    [
        ("bcc.epochs=5", "did you mean 'bc'?"),  # an unknown section
        ("bc.epochz=5", "'bc.epochs'"),
        ("bc.network.hiden=5", "'bc.network.hidden'"),
        ("a.bogus=1", "did you mean"),
    ],
)
def test_unknown_sections_and_keys_are_errors_naming_the_nearest(cfg_file, item, near):
    with pytest.raises(ConfigError, match="unknown key") as err:
        load_config(cfg_file, [item])
    assert near in str(err.value)


def test_every_set_is_kept_repeated_or_several_at_once(cfg_file):
    from salt_ros.core.config import stage_parser

    ap = stage_parser("A stage.")
    args = ap.parse_args(["--set", "a.b=2", "--set", "top=3", "bc.epochs=4", "--set", "a.name=x"])
    assert args.set == ["a.b=2", "top=3", "bc.epochs=4", "a.name=x"]
    cfg = load_config(cfg_file, args.set)
    assert (cfg["a"]["b"], cfg["top"], cfg["bc"]["epochs"], cfg["a"]["name"]) == (2, 3, 4, "x")
    assert ap.parse_args([]).set == []


def test_the_shipped_configs_accept_their_documented_overrides():
    with pytest.raises(ConfigError, match="did you mean 'table1'"):
        load_config("params/manip_offline.yaml", ["tabel1.pairs=5"])
    with pytest.raises(ConfigError, match="did you mean 'table1.pairs'"):
        load_config("params/manip_offline.yaml", ["table1.pars=5"])
    for path, item in [
        ("params/nav_offline.yaml", "value.rarl.steps=100"),
        ("params/manip_offline.yaml", "table1.seeds=10"),
        ("params/manip_offline.yaml", "table1.first_seed=1"),
    ]:
        load_config(path, [item])


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_unparseable_override_value_raises_config_error(cfg_file):
    with pytest.raises(ConfigError):
        load_config(cfg_file, ["a.b=[1,"])


def test_the_task_registry_names_each_task_once():
    from salt_ros.tasks import TASKS, get_task

    assert sorted(TASKS) == ["manip", "nav"]
    for name, task in TASKS.items():
        assert get_task(name) is task and get_task(task.env_name) is task
        assert task.make_env().name == task.env_name
        assert (task.model_dir / "manifest.json").is_file()
        for path in (task.offline_config, task.graph_config):
            assert load_config(path), path
    assert get_task("nav").goals == "continuous" and get_task("manip").goals == "discrete"
    with pytest.raises(ValueError, match="unknown task 'moon'"):
        get_task("moon")
    # each task names its scripted session (the session module branches on no task name)
    from salt_ros.ros import session

    assert get_task("nav").session_script() is session.run_nav
    assert get_task("manip").session_script() is session.run_manip
    with pytest.raises(ValueError, match="no scripted session"):
        dataclasses.replace(get_task("nav"), session="").session_script()


def test_the_pipeline_refuses_a_stage_its_task_lacks(capsys):
    from salt_ros import pipeline

    with pytest.raises(SystemExit):
        pipeline.main(["--task", "manip", "--stages", "expert"])
    assert "task manip has no stage ['expert']" in capsys.readouterr().err


@pytest.mark.parametrize("path", ["params/nav_graph.yaml", "params/manip_graph.yaml"])
def test_shared_graph_parameters_have_one_home(path):
    import yaml

    cfg = yaml.safe_load(open(path))
    shared = cfg["/**"]["ros__parameters"]
    assert {"env", "state_timeout"} <= set(shared)  # threshold: only to override calibration
    for node, section in cfg.items():
        if node != "/**":
            assert node.startswith("/**/"), node  # matches the node in any namespace
            own = section["ros__parameters"]
            assert not {"env", "threshold", "state_timeout"} & set(own), node
            assert "threshold" not in own.get("search", {}), node


def test_the_deployment_section_overrides_key_by_key_and_leaves_the_rest():
    from salt_ros.core.config import deployment_config

    cfg = {
        "sim": {"position_noise": 0.03, "joint_noise": 0.02, "horizon": 500},
        "value": {"seed_base": 4, "steps": 10},
        "deployment": {"sim": {"joint_noise": 0.15}, "value_file": "v.pt"},
    }
    out = deployment_config(cfg)
    assert out["sim"] == {"position_noise": 0.03, "joint_noise": 0.15, "horizon": 500}
    assert out["value"] == cfg["value"] and out["value_file"] == "v.pt"
    assert cfg["sim"]["joint_noise"] == 0.02  # the original is not touched
    assert deployment_config({"sim": {"a": 1}}) == {"sim": {"a": 1}}
    with pytest.raises(ConfigError, match="deployment.paths"):
        deployment_config({"paths": "x", "deployment": {"paths": {"a": 1}}})
    # The shipped manipulation config deploys wider than its demonstrations.
    shipped = deployment_config(load_config("params/manip_offline.yaml"))
    base = load_config("params/manip_offline.yaml")
    assert shipped["sim"]["position_noise"] > base["sim"]["position_noise"]
    assert shipped["sim"]["joint_noise"] > base["sim"]["joint_noise"]
    assert shipped["value"]["seed_base"] != base["value"]["seed_base"]
