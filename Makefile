# salt_ros: every target creates or reuses the project's own virtual environment (.venv).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo demo-manip demo-offline graph test test-fast test-cli mutate venv lint models manip-models manip-table1 manip-episodes manip-study manip-sensitivity manip-calibrate manip-watch report similarity bench lock clean

# Main job on the shipped models (no training): the ROS 2 graph runs a scripted session and
# records it to artifacts/demo/nav_session.mcap (the shipped bags/ are re-recorded on purpose
# only: bags/README.md).
demo: $(STAMP)
	$(PY) -m salt_ros.ros.session --bag artifacts/demo/nav_session.mcap

# The same on the robosuite tabletop: object requests, an alternative object, the lift.
demo-manip: $(STAMP)
	$(PY) -m salt_ros.ros.session --task manip --bag artifacts/demo/manip_session.mcap

# The offline decisions and the Fig. 3 picture, without ROS.
demo-offline: $(STAMP)
	$(PY) -m salt_ros.demo --out docs/demo

# The graph for a person at the terminal (type `goal 2.0`, answer y / n).
graph: $(STAMP)
	$(PY) -m salt_ros.ros.graph --params params/nav_graph.yaml

# The test suite: everything (unit, simulator and graph tiers).
test: $(STAMP)
	$(PY) -m pytest -q test

# The unit tier only (no robosuite episodes, no ROS processes): about a minute.
test-fast: $(STAMP)
	$(PY) -m pytest -q test -m "not sim and not graph"

# The package through the real `ros2` command line (needs ../shared/ros2-cli; about 5 minutes).
test-cli: $(STAMP)
	$(PY) -m pytest -q test -m ros2cli

# Mutation testing of the safety-critical core: the score and every survivor in docs/mutation.md
# (about 10 minutes here; fails below 85 % killed).
mutate: $(STAMP)
	rm -rf mutants
	$(VENV)/bin/mutmut run --max-children 2
	$(PY) tools/mutation_report.py --out docs/mutation.md

venv: $(STAMP)

MSG_DEFS := $(wildcard msg_defs/*.txt msg_defs/*.xml msg_defs/msg/*.msg msg_defs/srv/*.srv msg_defs/action/*.action)

$(STAMP): requirements.txt setup.py tools/build_msgs.sh $(MSG_DEFS)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	tools/build_msgs.sh $(VENV)
	@touch $(STAMP)

lint: $(STAMP)
	$(PY) -m ruff check salt_ros test bench
	$(PY) -m ruff format --check salt_ros test bench

# Offline pipeline: expert -> demos -> BC -> both value solvers -> export -> Table I -> report.
models: $(STAMP)
	$(PY) -m salt_ros.pipeline --task nav

report: $(STAMP)
	$(PY) -m salt_ros.evaluation.report --config params/nav_offline.yaml

# Manipulation: expert demonstrations -> BC policy -> both value solvers -> Table I.
manip-models: $(STAMP)
	$(PY) -m salt_ros.pipeline --task manip

# The paper's full Table I run: 1,000 pairs x 10 seeds (hours on 2 cores).
manip-table1: $(STAMP)
	$(PY) -m salt_ros.evaluation.table1 --config params/manip_offline.yaml \
		--set table1.seeds=10

# The recorded deployment episodes (5,000; hours here, resumable) and the value study on them
# (docs/manip/value_study.md).
manip-episodes: $(STAMP)
	$(PY) -m salt_ros.rollouts.episode_store --config params/manip_offline.yaml

manip-study: $(STAMP)
	$(PY) -m salt_ros.evaluation.manip_study --config params/manip_offline.yaml

# How far any value can predict the outcome: the arm moved by millimetres, the policy run again
# (docs/manip/sensitivity.md; 420 episodes, about 10 minutes).
manip-sensitivity: $(STAMP)
	$(PY) -m salt_ros.evaluation.manip_sensitivity --config params/manip_offline.yaml

# Calibration of the deployment value on the deployment distribution: approvals from the
# store's calibration block, tested on its test block (docs/manip/calibration_deploy.md).
manip-calibrate: $(STAMP)
	$(PY) -m salt_ros.evaluation.calibrate --task manip --deployment

# Whether the watching value's stop prevents the failures it flags: Table II's test episodes
# replayed to the first flag, then the zero command (docs/manip/watch_stops.md; about 17 min).
manip-watch: $(STAMP)
	$(PY) -m salt_ros.evaluation.watch_stops --config params/manip_offline.yaml

# Similarity: the SIRL settings study, the shipped seeds, the Fig. 5 report.
similarity: $(STAMP)
	$(PY) tools/sirl_selection.py --config params/kitchen_similarity.yaml
	$(PY) -m salt_ros.learning.sirl --config params/kitchen_similarity.yaml
	$(PY) -m salt_ros.evaluation.similarity --config params/kitchen_similarity.yaml

bench: $(STAMP)
	$(PY) bench/nav_grid_eval.py
	$(PY) bench/nav_value_training.py
	$(PY) bench/graph_latency.py
	$(PY) bench/graph_latency.py --compose --out artifacts/graph_latency_composed.json
	$(PY) bench/decision_queue.py
	$(PY) bench/similarity.py
	$(PY) bench/manip_sim.py
	$(PY) bench/manip_episodes.py
	$(PY) bench/rollout_pool.py

lock: $(STAMP)
	$(PY) tools/freeze_requirements.py > requirements.lock && mv requirements.lock requirements.txt

clean:
	rm -rf $(VENV) build *.egg-info
