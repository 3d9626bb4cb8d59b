"""web_interface: the operator's web page for the running graph.

Serves a page (``salt_ros/ros/web/``: plain HTML, JS and canvas, nothing fetched from the
internet) and a WebSocket at ``/ws``, with uvicorn in a thread of this process while the rclpy
executor spins in the main thread. The page shows the live scene (navigation: walls, car, trail
and goals; tabletop: the vessels and which one is the goal), every decision of the goal filter
with the requested and the proposed value and the reason, the execution outcomes, every node's
``/diagnostics`` and, where the environment defines one (navigation: V(x, y; phi, g) at the
car's heading), the value map for the requested and for the proposed goal. The operator
requests a goal by clicking the scene (or by picking an object, with an intent) and answers a
suggestion with Accept / Reject, which this node sends on /salt/respond exactly as
``human_interface`` does.

The geometry comes from the environment (``Environment.scene`` and ``value_map``); the page
draws what the scene declares and never branches on the task. The values of the maps come from
the reach_avoid_monitor itself (/salt/evaluate_states), and the operating point from its
diagnostics, so the page shows the value the graph decides with, not a copy of its own. The
WebSocket protocol is in ``docs/web.md``. Ctrl-C or SIGTERM stops the server and the node
cleanly.
"""

from __future__ import annotations

import asyncio
import base64
import json
import math
import socket
import threading
import time
import uuid
from collections import deque
from importlib.resources import files
from pathlib import Path

import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from salt_msgs.msg import (
    ExecutionOutcome,
    GoalRequest,
    GoalSuggestion,
    MonitorStatus,
    StateStamped,
)
from salt_msgs.srv import EvaluateStates, RespondToSuggestion

from salt_ros.core.errors import InvalidInputError
from salt_ros.core.outcome import outcome_name
from salt_ros.ros import interfaces as names
from salt_ros.ros import web_access
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import (
    Needs,
    ParameterError,
    declare,
    declare_env,
    declare_state_timeout,
    describing,
    diagnostics,
    publisher_of,
    run,
    server_of,
)
from salt_ros.ros.conversions import request_from_msg
from salt_ros.ros.web_hub import Hub, Page, dumps, num
from salt_ros.safety.goal_filter import goal_tensor, status_name
from salt_ros.safety.handover import (
    HandoverSecretError,
    default_secret_path,
    ensure_default_secret,
    load_secret,
)
from salt_ros.tasks import get_task

#: The page's static files (installed with the package: package_data in setup.py).
WEB_DIR = Path(str(files("salt_ros.ros") / "web"))
#: Positions kept for the drawn trail.
TRAIL = 4000
#: m between two states that starts a new trail (a reset; the car moves 0.1 m a step).
JUMP = 0.5
PROTOCOL = 1
#: s the page's value map waits for the monitor's answer before trying again.
MAP_TIMEOUT_S = 5.0
#: The monitor's diagnostics status, where its operating point is read.


def _level(st: DiagnosticStatus) -> int:
    """A diagnostic level as an int (rclpy gives a ``byte`` field as bytes)."""
    lv = st.level
    return lv[0] if isinstance(lv, bytes | bytearray) else int(lv)


def goal_json(m: GoalRequest) -> dict:
    """A GoalRequest for the page."""
    p = m.position
    return {
        "request_id": m.request_id,
        "kind": "discrete" if m.kind == GoalRequest.DISCRETE else "continuous",
        "x": num(p.x),
        "y": num(p.y),
        "z": num(p.z),
        "object_id": m.object_id,
        "intent": m.intent,
    }


def suggestion_json(m: GoalSuggestion) -> dict:
    """A GoalSuggestion for the page: both goals, both values, the reason."""
    return {
        "request_id": m.request_id,
        "status": status_name(m.status),
        "requested": goal_json(m.requested),
        "proposed": (
            goal_json(m.proposed)
            if m.status in (GoalSuggestion.APPROVED, GoalSuggestion.ALTERNATIVE)
            else None
        ),
        "requested_value": num(m.requested_value),
        "proposed_value": num(m.proposed_value),
        "distance": num(m.distance),
        "candidates_evaluated": int(m.candidates_evaluated),
        "reason": m.reason,
    }


class WebInterface(SaltNode):
    """The web interface node: ROS on one side, the page's WebSocket on the other."""

    def __init__(self):
        super().__init__("web_interface", namespace=names.NAMESPACE)
        self.port = declare(self, "port", 8080, "TCP port of the page", bounds=(1, 65535))
        self.bind_address = declare(
            self,
            "bind_address",
            "127.0.0.1",
            "address the page is served on; 0.0.0.0 serves every interface (the page can "
            "command the robot: anyone who reaches it can)",
            lambda v: None if v.strip() else "must not be empty",
        )
        hosts = declare(
            self,
            "allowed_hosts",
            list(web_access.LOOPBACK_NAMES),
            "names the page may be opened by (the Host header; loopback names and the bound "
            "address are always allowed): a DNS-rebinding page's own name is refused",
        )
        self.allowed = web_access.allowed_hosts(list(hosts), self.bind_address)
        token_file = declare(
            self,
            "token_file",
            "",
            "secret the page needs (?token=) when served beyond loopback (mode 0600); empty: "
            "$ROS_HOME/salt_ros/web.token, made on first use",
        )
        self.token = None  # loopback only: the Host and Origin checks suffice
        if not web_access.is_loopback(self.bind_address) and not describing():
            try:
                path = token_file or ensure_default_secret(
                    default_secret_path().with_name("web.token")
                )
                self.token = load_secret(path).decode()
            except HandoverSecretError as exc:
                raise ParameterError(f"parameter 'token_file': {exc}") from exc
        self.grid = declare(
            self,
            "value_map_size",
            81,
            "value map points per side (one monitor call of 2 n^2 states for both goals)",
            bounds=(11, 201),
        )
        self.map_period = declare(
            self,
            "value_map_period",
            1.0,
            "s: at most one value map per period, when the heading or the goals change",
            bounds=(0.05, 60.0),
        )
        self.state_timeout = declare_state_timeout(self)
        self.env = declare_env(self)
        self.task = get_task(self.env.name)
        try:
            self.scene = self.env.scene()  # what the page draws, from the environment
        except NotImplementedError as exc:
            raise ParameterError(str(exc)) from exc
        # Whether the environment defines a value map (navigation does, the tabletop not).
        self.maps = self.env.value_map(self.env.sample_states(1)[0], 2) is not None
        # The monitor's operating point, from its diagnostics (none heard yet: say so).
        self.op = {
            "approve": None,
            "suggest": None,
            "text": "not heard from reach_avoid_monitor yet",
            "calibrated": False,
        }
        self.hub = Hub()
        self.lock = threading.Lock()
        self.state: StateStamped | None = None
        self.state_wall = math.nan  # time.monotonic() of the newest state
        self.trail: deque[list[float]] = deque(maxlen=TRAIL)
        self.last_step = -1
        self.episode = 0  # counts new trails; a page clears its trail when it changes
        # "requested" / "proposed" -> (goal json, goal tensor) of the maps
        self.map_goals: dict[str, tuple[dict, torch.Tensor | None]] = {}
        self.map_ms = math.nan
        self.requests_sent = self.answers_sent = 0
        self.stop = threading.Event()
        self.map_wake = threading.Event()
        self.server = None
        self.server_thread: threading.Thread | None = None

        self.pub = self.create_publisher(GoalRequest, names.GOAL_REQUEST, names.REQUESTS)
        self.respond_cli = self.create_client(RespondToSuggestion, names.RESPOND)
        self.map_cli = self.create_client(EvaluateStates, names.EVALUATE_STATES)
        self.diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        state_sub = self.create_subscription(StateStamped, names.STATE, self.on_state, 10)
        suggestion_sub = self.create_subscription(
            GoalSuggestion, names.SUGGESTION, self.on_suggestion, names.SUGGESTIONS
        )
        self.create_subscription(ExecutionOutcome, names.OUTCOME, self.on_outcome, 10)
        self.create_subscription(MonitorStatus, names.MONITOR, self.on_monitor, 10)
        self.create_subscription(GoalRequest, names.ACTIVE_GOAL, self.on_active, names.LATCHED)
        self.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self.on_diagnostics, 10)
        self.create_timer(1.0, self.publish_diagnostics)
        Needs(
            self,
            dict(
                [
                    publisher_of(state_sub, "sim_bridge or robot_adapter"),
                    publisher_of(suggestion_sub, "goal_filter"),
                    *([server_of(self.map_cli, "reach_avoid_monitor")] if self.maps else []),
                ]
            ),
            "the page shows no robot, its requests go unanswered or it draws no value map",
        )
        self.mapper = threading.Thread(target=self.map_loop, name="value_map", daemon=True)
        if self.maps:
            self.mapper.start()

    # ------------------------------------------------------------------ ROS side
    def on_state(self, m: StateStamped) -> None:
        """Keep the newest state and the trail; send it to the pages."""
        state = [float(v) for v in m.state]
        trail = self.scene.get("trail")
        with self.lock:
            self.state, self.state_wall = m, time.monotonic()
            if trail:
                pos = [state[trail["x"]], state[trail["y"]]]
                # A new episode (the step went back, or the car jumped): a new trail.
                last = self.trail[-1] if self.trail else pos
                if m.step < self.last_step or math.dist(last, pos) > JUMP:
                    self.trail.clear()
                    self.episode += 1
                if not self.trail or self.trail[-1] != pos:
                    self.trail.append(pos)
            self.last_step = int(m.step)
            episode = self.episode
        payload = {
            "step": int(m.step),
            "done": bool(m.done),
            "episode": episode,
            "state": [num(v) for v in state],
        }
        self.hub.post("state", payload, key="state")
        self.map_wake.set()

    def on_suggestion(self, m: GoalSuggestion) -> None:
        """A decision of the filter: to the pages, and its goals to the value map."""
        s = suggestion_json(m)
        self.hub.post("suggestion", s)
        if self.maps:
            goals = {"requested": (s["requested"], self.goal_of(m.requested))}
            if s["proposed"] is not None and m.status == GoalSuggestion.ALTERNATIVE:
                goals["proposed"] = (s["proposed"], self.goal_of(m.proposed))
            with self.lock:
                held = self.map_goals.get("requested", ({}, None))[0].get("request_id")
                if m.status == GoalSuggestion.ALTERNATIVE or held != m.request_id:
                    self.map_goals = goals
            self.map_wake.set()

    def goal_of(self, m: GoalRequest) -> torch.Tensor | None:
        """The goal of a request in the environment's layout; None if it is not one."""
        try:
            return goal_tensor(self.env, request_from_msg(m)).reshape(1, -1)
        except InvalidInputError:
            return None

    def on_outcome(self, m: ExecutionOutcome) -> None:
        """How an execution ended."""
        self.hub.post(
            "outcome",
            {
                "request_id": m.request_id,
                "outcome": outcome_name(m.outcome),
                "reason": m.reason,
                "steps": int(m.steps),
                "goal": goal_json(m.goal),
                "final_state": [num(v) for v in m.final_state],
            },
        )

    def on_monitor(self, m: MonitorStatus) -> None:
        """V of the running goal, as the monitor computes it."""
        self.hub.post(
            "monitor",
            {
                "request_id": m.goal.request_id,
                "value": num(m.value),
                "safe": bool(m.safe),
                "threshold": num(m.threshold),
            },
            key="monitor",
        )

    def on_active(self, m: GoalRequest) -> None:
        """The goal being executed (an empty id: none)."""
        self.hub.post("active_goal", {"goal": goal_json(m) if m.request_id else None}, "active")

    def on_diagnostics(self, m: DiagnosticArray) -> None:
        """Each node's newest diagnostic status; the monitor's operating point from its own."""
        for st in m.status:
            lv = _level(st)
            if st.name == names.status_name("reach_avoid_monitor", self.get_namespace()):
                self.monitor_operating_point({kv.key: kv.value for kv in st.values})
            self.hub.post(
                "diagnostics",
                {
                    "name": st.name,
                    "level": lv,
                    "level_name": {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(lv, str(lv)),
                    "message": st.message,
                    "values": {kv.key: kv.value for kv in st.values},
                },
                key=f"diagnostics/{st.name}",
            )

    def monitor_operating_point(self, values: dict) -> None:
        """Take the operating point the monitor states; tell the pages when it changes."""

        def number(key: str):
            try:
                return num(float(values[key]))
            except (KeyError, ValueError):
                return None

        op = {
            "approve": number("approve_threshold"),
            "suggest": number("suggest_threshold"),
            "text": values.get("operating_point", "the monitor states no operating point"),
            "calibrated": values.get("calibrated") == "True",
        }
        with self.lock:
            changed, self.op = op != self.op, op
        if changed:
            self.hub.post("operating_point", op, key="operating_point")

    def publish_diagnostics(self) -> None:
        """Pages connected, requests and answers sent, value map time; once a second."""
        with self.lock:
            age = time.monotonic() - self.state_wall if self.state is not None else math.inf
        stale = not age <= self.state_timeout
        self.diag.publish(
            diagnostics(
                self,
                DiagnosticStatus.WARN[0] if stale else DiagnosticStatus.OK[0],
                "no fresh state" if stale else "ok",
                {
                    "url": self.url,
                    "pages": self.hub.count(),
                    "requests_sent": self.requests_sent,
                    "answers_sent": self.answers_sent,
                    "state_age_s": f"{age:.3f}",
                    "value_map_ms": f"{self.map_ms:.1f}",
                    "operating_point": self.op["text"],
                },
            )
        )

    # ------------------------------------------------------------------ value map
    def map_loop(self) -> None:
        """Ask for the value maps when the state's map key or the goals change, once a period."""
        last_key = None
        while not self.stop.is_set():
            self.map_wake.wait(timeout=1.0)
            self.map_wake.clear()
            if self.stop.is_set():
                return
            with self.lock:
                state, goals = self.state, dict(self.map_goals)
            if state is None or not goals or not self.hub.count():
                continue
            grid = self.env.value_map(torch.tensor(list(state.state), dtype=torch.float32), 2)
            goal_key = tuple(
                (k, g["request_id"], None if t is None else tuple(t.reshape(-1).tolist()))
                for k, (g, t) in goals.items()
            )
            key = (grid["key"], goal_key)
            if key == last_key:
                continue
            t0 = time.monotonic()
            try:
                payload = self.value_maps(state, goals)
            except (InvalidInputError, RuntimeError) as exc:
                self.get_logger().warn(f"value map: {exc}", throttle_duration_sec=10.0)
                payload = None
            if payload is not None:
                self.hub.post("value_map", payload, key="value_map")
                last_key = key
            self.stop.wait(max(0.0, self.map_period - (time.monotonic() - t0)))

    def evaluate_states(self, states: torch.Tensor, goals: torch.Tensor):
        """The monitor's V at ``states`` for ``goals`` (one per state): its answer, or raises."""
        if not self.map_cli.service_is_ready():
            raise RuntimeError("reach_avoid_monitor (evaluate_states) is not available")
        req = EvaluateStates.Request(
            states=states.reshape(-1).tolist(),
            state_dim=int(states.shape[1]),
            goals=goals.reshape(-1).tolist(),
            goal_dim=int(goals.shape[1]),
        )
        done = threading.Event()
        future = self.map_cli.call_async(req)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(MAP_TIMEOUT_S):
            self.map_cli.remove_pending_request(future)
            raise RuntimeError(f"reach_avoid_monitor did not answer within {MAP_TIMEOUT_S} s")
        resp = future.result()
        if resp is None or not resp.ok:
            raise RuntimeError(f"reach_avoid_monitor: {resp.message if resp else 'no answer'}")
        return resp

    def value_maps(self, state: StateStamped, goals: dict[str, tuple]) -> dict:
        """The environment's value map at ``state`` for each goal, from one monitor call."""
        t0 = time.perf_counter()
        n = self.grid
        grid = self.env.value_map(torch.tensor(list(state.state), dtype=torch.float32), n)
        usable = {k: (g, t) for k, (g, t) in goals.items() if t is not None}
        maps, resp = [], None
        if usable:
            states = grid["states"].repeat(len(usable), 1)
            gvals = torch.cat([t.expand(n * n, -1) for _, t in usable.values()], dim=0)
            resp = self.evaluate_states(states, gvals)
            v = torch.tensor(resp.values, dtype=torch.float64).reshape(len(usable), n * n)
            for (label, (g, _)), row in zip(usable.items(), v, strict=True):
                arr = row.to(torch.float32).contiguous().numpy().astype("<f4")
                maps.append(
                    {
                        "label": label,
                        "goal": g,
                        "min": float(row.min()),
                        "max": float(row.max()),
                        "values": base64.b64encode(arr.tobytes()).decode("ascii"),
                    }
                )
        for label, (g, t) in goals.items():
            if t is None:
                maps.append({"label": label, "goal": g, "values": None, "why": "not a goal"})
        self.map_ms = 1e3 * (time.perf_counter() - t0)
        return {
            "n": n,
            "x": grid["x"],
            "y": grid["y"],
            "at": grid["at"],
            "caption": grid["caption"],
            # the thresholds the monitor answered with (the map's contour is at approve)
            "approve": num(resp.approve_threshold) if resp is not None else None,
            "suggest": num(resp.suggest_threshold) if resp is not None else None,
            "monitor": resp.monitor if resp is not None else "",
            "maps": maps,
            "ms": self.map_ms,
        }

    # ------------------------------------------------------------------ page side
    def hello(self) -> dict:
        """What a page needs first: the scene, the goals it may ask for, the trail so far."""
        with self.lock:
            trail, episode, op = list(self.trail), self.episode, self.op
        return {
            "protocol": PROTOCOL,
            "node": self.get_fully_qualified_name(),
            "env": self.env.name,
            "task": self.task.name,
            "goals": self.task.goals,
            "scene": self.scene,
            "objects": [o["id"] for o in self.scene.get("objects", [])],
            "trail": trail,
            "episode": episode,
            "operating_point": dict(op),
            "value_map": {"n": self.grid} if self.maps else None,
        }

    def command(self, page: Page, text: str) -> None:
        """A command from a page: request a goal, or answer a suggestion (never blocks)."""
        try:
            cmd = json.loads(text)
            if not isinstance(cmd, dict):
                raise ValueError("a command is a JSON object")
            kind = cmd.get("type")
            if kind == "goal":
                self.request(page, cmd)
            elif kind == "respond":
                self.respond(page, cmd)
            else:
                raise ValueError(f"unknown command type {kind!r}: goal or respond")
        except (ValueError, TypeError) as exc:  # json.JSONDecodeError is a ValueError
            self.hub.tell(page, "error", {"message": str(exc)})

    def request(self, page: Page, cmd: dict) -> None:
        """Publish a GoalRequest as human_interface does; the filter judges it."""
        intent = cmd.get("intent", "")
        if not isinstance(intent, str):
            raise ValueError("intent must be a string")
        msg = GoalRequest(request_id=f"web-{uuid.uuid4().hex[:8]}", intent=intent)
        # What the page sends says the goal's kind; the filter checks it against the task.
        obj = cmd.get("object_id")
        if obj is not None:
            if not isinstance(obj, str):
                raise ValueError("an object goal needs an object_id string")
            msg.kind, msg.object_id = GoalRequest.DISCRETE, obj
        else:
            x, y, z = cmd.get("x"), cmd.get("y"), cmd.get("z", 0.0)
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (x, y, z)):
                raise ValueError("a goal needs an object_id, or numbers x and y (and z)")
            msg.kind = GoalRequest.CONTINUOUS
            msg.position.x, msg.position.y, msg.position.z = float(x), float(y), float(z)
        if self.pub.get_subscription_count() == 0:
            # Nobody would hear it (DDS keeps no request for a filter that joins later): say so
            # instead of leaving the operator waiting for an answer that cannot come.
            raise ValueError("goal_filter is not listening (yet): the goal was not sent")
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)
        self.requests_sent += 1
        self.hub.post("requested", {"goal": goal_json(msg)})

    def respond(self, page: Page, cmd: dict) -> None:
        """Answer a suggestion on /salt/respond, as human_interface does; the reply follows."""
        rid, accept = cmd.get("request_id"), cmd.get("accept")
        if not isinstance(rid, str) or not isinstance(accept, bool):
            raise ValueError("respond needs a request_id string and accept true or false")

        def answer(ok: bool, message: str) -> None:
            self.hub.post(
                "response", {"request_id": rid, "accept": accept, "ok": ok, "message": message}
            )

        if not self.respond_cli.service_is_ready():
            answer(False, "goal_filter is not available: answer not sent")
            return
        future = self.respond_cli.call_async(
            RespondToSuggestion.Request(request_id=rid, accept=accept)
        )
        self.answers_sent += 1

        def done(f) -> None:
            resp = f.result() if not f.cancelled() and f.exception() is None else None
            if resp is None:
                answer(False, "no reply from goal_filter")
            else:
                answer(bool(resp.ok), resp.message)

        future.add_done_callback(done)

    # ------------------------------------------------------------------ server
    @property
    def url(self) -> str:
        """Where the page is."""
        host = f"[{self.bind_address}]" if ":" in self.bind_address else self.bind_address
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    def start_server(self, timeout: float = 30.0) -> None:
        """Bind the port (ParameterError if it cannot) and run uvicorn in its own thread."""
        try:
            import starlette  # noqa: F401
            import uvicorn
        except ImportError as exc:
            raise ParameterError(
                f"the page needs starlette, uvicorn and websockets (requirements.txt): {exc}"
            ) from exc

        family = socket.AF_INET6 if ":" in self.bind_address else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.bind_address, self.port))
        except OSError as exc:
            sock.close()
            raise ParameterError(
                f"cannot serve on {self.bind_address}:{self.port}: {exc.strerror or exc}"
            ) from exc
        sock.listen(64)
        config = uvicorn.Config(
            make_app(self),
            log_config=None,
            log_level="warning",
            lifespan="off",
            ws_max_size=1 << 16,
            timeout_graceful_shutdown=2,
        )
        self.server = uvicorn.Server(config)
        self.server_thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [sock]}, name="uvicorn", daemon=True
        )
        self.server_thread.start()
        deadline = time.monotonic() + timeout
        while not self.server.started and self.server_thread.is_alive():
            if time.monotonic() > deadline:
                break
            time.sleep(0.02)
        if not self.server.started:
            raise ParameterError(f"the web server did not start on {self.url}")
        self.get_logger().info(f"operator page: {self.url}")

    def destroy_node(self) -> None:
        """Stop the web server and the value map thread, then the node."""
        self.close()
        super().destroy_node()

    def close(self) -> None:
        """Stop the web server and the value map thread (idempotent)."""
        self.stop.set()
        self.map_wake.set()
        if self.server is not None:
            self.server.should_exit = True
        if self.server_thread is not None:
            self.server_thread.join(timeout=5.0)
        if self.mapper.is_alive():
            self.mapper.join(timeout=5.0)


def make_app(node: WebInterface):
    """The Starlette app: the page, its static files and the WebSocket."""
    from starlette.applications import Starlette
    from starlette.responses import FileResponse, JSONResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket

    def refused(scope, token: str | None) -> str | None:
        from starlette.datastructures import Headers, QueryParams

        return web_access.refusal(
            Headers(scope=scope), QueryParams(scope["query_string"]), node.allowed, token
        )

    async def index(request):
        return FileResponse(WEB_DIR / "index.html", headers={"Cache-Control": "no-store"})

    async def health(request):
        return JSONResponse({"node": node.get_fully_qualified_name(), "pages": node.hub.count()})

    async def sender(ws: WebSocket, page: Page) -> None:
        while True:
            await page.wake.wait()
            page.wake.clear()
            batch = node.hub.take(page)
            if batch is None:
                await ws.close(code=1013, reason="too far behind; reconnect")
                return
            for text in batch:
                await ws.send_text(text)

    async def socket_endpoint(ws: WebSocket) -> None:
        why = refused(ws.scope, node.token)
        if why is not None:
            node.get_logger().warn(f"page refused: {why}", throttle_duration_sec=5.0)
            await ws.close(code=1008)
            return
        await ws.accept()
        await ws.send_text(dumps({"type": "hello", **node.hello()}))
        page = node.hub.join(asyncio.get_running_loop())
        task = asyncio.create_task(sender(ws, page))
        try:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    break
                if msg.get("text") is not None:
                    node.command(page, msg["text"])
        except (RuntimeError, OSError):  # the connection went away under us
            pass
        finally:
            node.hub.leave(page)
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)

    from starlette.responses import PlainTextResponse

    class Checked:
        """Every HTTP request checked too (Host everywhere; the token on the page itself)."""

        def __init__(self, app):
            self.app = app

        async def __call__(self, scope, receive, send):
            if scope["type"] == "http":
                # the page's scripts and the health check need no token; the page does
                public = scope["path"].startswith("/static/") or scope["path"] == "/healthz"
                why = refused(scope, None if public else node.token)
                if why is not None:
                    response = PlainTextResponse(why + "\n", status_code=403)
                    await response(scope, receive, send)
                    return
            await self.app(scope, receive, send)

    return Checked(
        Starlette(
            routes=[
                Route("/", index),
                Route("/healthz", health),
                WebSocketRoute("/ws", socket_endpoint),
                Mount("/static", StaticFiles(directory=WEB_DIR), name="static"),
            ]
        )
    )


def _started() -> WebInterface:
    """The node with its web server running (``run``'s factory); nothing left over if not."""
    node = WebInterface()
    if describing():  # --help: the parameters only, no port bound
        return node
    try:
        node.start_server()
    except BaseException:
        node.destroy_node()
        raise
    return node


def main() -> None:
    """Entry point: ``ros2 run salt_ros web_interface``."""
    run(_started, threads=1, name="web_interface")


if __name__ == "__main__":
    main()
