"""The operator web page end to end: the real graph, the web_interface node, headless Chromium.

Protects what an operator sees and does on the page: the scene drawn from the environment's own
geometry (walls where the failure margin says, the car where the state says), a goal requested by
a click on the scene, the filter's refusal with its suggestion and both values on the page as the
filter sent them, both value maps drawn, Accept answered on /salt/respond, and the outcome
(REACHED) shown; every node's diagnostics listed. Also, without a browser: a bad or busy port is
refused at start, a page from another site is refused, a bad command is answered with an error,
and SIGTERM stops the node cleanly (exit 0, no traceback) with a page connected.

The browser test is skipped, with the reason, where chromium or chromedriver is missing (CI
installs both: `.ci/run`). Set SALT_SCREENSHOT=docs/web_operator.png to keep its screenshot of
the page showing the suggestion (docs/web.md).
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import torch
from salt_msgs.msg import GoalSuggestion
from test_graph_e2e import OOD_START, running_graph

from salt_ros.envs import make_env

pytestmark = pytest.mark.graph

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
LOCKSTEP = ["real_time_factor:=4.0", "lockstep:=true"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url: str, alive, timeout: float = 90.0) -> None:
    """Wait until ``url`` answers 200 (the node imports torch and loads the value first)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert alive(), "web_interface exited"
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"{url} did not answer within {timeout} s")


def browser_missing() -> str | None:
    """Why the browser test cannot run here (None: it can)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed"
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.access(path, os.X_OK):
            return f"{path} not found: apt-get install chromium chromium-driver"
    return None


def make_driver(profile: Path):
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = CHROMIUM
    for arg in (
        "--headless=new",
        "--no-sandbox",  # root in a container
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1500,1500",
        "--force-device-scale-factor=1",
        f"--user-data-dir={profile}",
    ):
        opts.add_argument(arg)
    # The driver's path given explicitly: Selenium Manager never runs (nothing to download).
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def wait_for(driver, what, cond, timeout: float = 60.0):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout, poll_frequency=0.1).until(
        lambda d: cond(d), message=f"page: {what}"
    )


def send_until_answered(driver, send, timeout: float = 60.0) -> None:
    """``send()`` a goal from the page until a decision shows, again after each "not listening".

    Right after the page's node starts it may not have discovered the goal filter yet; it then
    refuses to publish (DDS would keep the goal for no one) and the page logs why.
    """
    from selenium.webdriver.common.by import By

    def refused(d) -> int:
        items = d.find_elements(By.CSS_SELECTOR, "#log li")
        return sum("not listening" in li.text for li in items)

    seen = refused(driver)
    send()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        card = driver.find_element(By.ID, "suggestion")
        # the page's own request (a decision replayed from before the page connected is not)
        if (card.get_attribute("data-request-id") or "").startswith("web-"):
            return
        if refused(driver) > seen:
            seen = refused(driver)
            time.sleep(0.5)
            send()
        time.sleep(0.1)
    raise AssertionError("page: no decision for the goal sent")


PIXEL_JS = """
const c = document.getElementById('scene');
const dpr = c.width / c.clientWidth;
const ctx = c.getContext('2d');
return arguments[0].map(([x, y]) => {
  const [px, py] = window.saltView.worldToCss(x, y);
  return Array.from(ctx.getImageData(Math.round(px * dpr), Math.round(py * dpr), 1, 1).data);
});
"""


def hex_rgb(h: str) -> list[int]:
    return [int(h[i : i + 2], 16) for i in (1, 3, 5)]


@pytest.fixture(scope="module")
def web_graph():
    port = free_port()
    # The page is under test, not the monitor's speed: a loaded machine may take over 1 s (the
    # default) to evaluate a search's candidates, which would answer UNAVAILABLE.
    overrides = {
        "sim_bridge": LOCKSTEP,
        "web_interface": [f"port:={port}"],
        "goal_filter": ["service_timeout:=10.0"],
    }
    with running_graph(65, overrides) as gc:
        g, c = gc
        g.start("web_interface")  # stopped (SIGINT) with the graph: its exit code is checked
        wait_http(f"http://127.0.0.1:{port}/healthz", lambda: g.alive()["web_interface"])
        yield g, c, f"http://127.0.0.1:{port}/"


@pytest.mark.skipif(browser_missing() is not None, reason=str(browser_missing()))
def test_operator_requests_a_refused_goal_accepts_the_suggestion_and_sees_it_reached(
    web_graph, tmp_path
):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    g, c, url = web_graph
    c.reset(OOD_START)
    env = make_env("dubins")
    wall, free = (0.0, 3.0), (-2.5, 1.5)
    h = env.failure_margin(torch.tensor([[*wall, 0.0], [*free, 0.0]]))
    assert h[0] > 0 and h[1] < 0  # the points the test samples are a wall and free space

    driver = make_driver(tmp_path / "chromium")
    try:
        driver.get(url)
        text = lambda i: driver.find_element(By.ID, i).text  # noqa: E731
        attr = lambda i, a: driver.find_element(By.ID, i).get_attribute(a)  # noqa: E731
        wait_for(driver, "connected", lambda d: attr("conn", "data-state") == "open")

        # The scene: six wall rectangles drawn, the car at the reset state.
        def car_at_start(d):
            car = attr("scene", "data-car")
            return car and all(
                abs(float(a) - b) < 1e-3 for a, b in zip(car.split(","), OOD_START, strict=True)
            )

        wait_for(driver, "car at the start state", car_at_start)
        assert attr("scene", "data-walls") == "6"
        colors = driver.execute_script("return window.saltView.colors")
        pix = driver.execute_script(PIXEL_JS, [list(wall), list(free), OOD_START[:2]])
        assert pix[0][:3] == hex_rgb(colors["wall"]), pix
        assert pix[1][:3] == hex_rgb(colors["free"]), pix
        assert pix[2][:3] == hex_rgb(colors["car"]), pix  # the car is drawn where it is

        # Click the goal (3, 2) on the scene: refused, (3, ~1.27) proposed.
        canvas = driver.find_element(By.ID, "scene")
        px, py, left, top, width, height = driver.execute_script(
            "const c = arguments[0], r = c.getBoundingClientRect();"
            "return [...window.saltView.worldToCss(3.0, 2.0), c.clientLeft, c.clientTop,"
            " r.width, r.height];",
            canvas,
        )
        dx, dy = round(left + px - width / 2), round(top + py - height / 2)
        send_until_answered(
            driver,
            lambda: (
                ActionChains(driver).move_to_element_with_offset(canvas, dx, dy).click().perform()
            ),
        )
        wait_for(
            driver, "a suggestion", lambda d: attr("suggestion", "data-status") == "ALTERNATIVE"
        )
        rid = attr("suggestion", "data-request-id")
        assert rid.startswith("web-")
        assert c.spin_until(lambda: c.suggestion(rid) is not None, 30), rid
        s = c.suggestion(rid)  # what the filter published, as the test's own node heard it
        assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
        assert s.requested.position.x == 3.0 and abs(s.requested.position.y - 2.0) < 0.05
        assert s.requested_value > 0 >= s.proposed_value
        assert abs(s.proposed.position.y - 2.0) > 0.3
        assert text("sg-requested-value") == f"{s.requested_value:+.4f}"
        assert text("sg-proposed-value") == f"{s.proposed_value:+.4f}"
        assert text("sg-requested-goal") == f"(3.00, {s.requested.position.y:.2f})"
        assert text("sg-proposed-goal") == f"(3.00, {s.proposed.position.y:.2f})"
        assert text("sg-reason") == s.reason.strip()

        # Both value maps, for the requested and the proposed goal; every node's diagnostics.
        for label, goal in (("requested", s.requested), ("proposed", s.proposed)):
            want = f"(3.00, {goal.position.y:.2f})"
            wait_for(
                driver,
                f"the {label} value map",
                lambda d, label=label, want=want: (
                    attr(f"map-{label}", "data-rendered") == "1"
                    and attr(f"map-{label}", "data-goal") == want
                ),
            )
        nodes = {"goal_filter", "reach_avoid_monitor", "policy_executor", "web_interface"}
        wait_for(
            driver,
            "diagnostics of every node",
            lambda d: (
                {f"/salt/{n}" for n in nodes}
                <= {
                    r.get_attribute("data-name")
                    for r in d.find_elements(By.CSS_SELECTOR, "#diagnostics tr")
                }
            ),
        )
        shot = Path(os.environ.get("SALT_SCREENSHOT") or tmp_path / "web_operator.png")
        shot.parent.mkdir(parents=True, exist_ok=True)
        assert driver.save_screenshot(str(shot)), shot

        # Accept: answered on /salt/respond, re-checked, executed and reached.
        wait_for(driver, "Accept enabled", lambda d: d.find_element(By.ID, "accept").is_enabled())
        driver.find_element(By.ID, "accept").click()
        wait_for(driver, "the filter's reply", lambda d: text("sg-response").startswith("accep"))
        assert "refused" not in text("sg-response"), text("sg-response")
        out = c.outcome(rid, timeout=120)
        assert out is not None and out.outcome == 0, out  # REACHED
        wait_for(
            driver,
            "the outcome REACHED",
            lambda d: any(
                li.get_attribute("data-request-id") == rid
                and li.get_attribute("data-outcome") == "REACHED"
                for li in d.find_elements(By.CSS_SELECTOR, "#outcomes li")
            ),
        )
        assert not driver.find_element(By.ID, "accept").is_enabled()  # answered once
    finally:
        driver.quit()


def start_alone(port, domain: int, *params):
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain + os.getpid() % 20)}
    args = [sys.executable, "-m", "salt_ros.ros.nodes.web_interface", "--ros-args"]
    args += ["-p", f"port:={port}", *params]
    return subprocess.Popen(
        args, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


@pytest.mark.parametrize("busy", [False, True], ids=["port-0", "port-in-use"])
def test_a_port_it_cannot_serve_on_is_refused_at_start(busy):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1] if busy else 0
        proc = start_alone(port, 30)
        out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 2, out
    assert "refusing to start" in out and "Traceback" not in out, out
    assert ("cannot serve on" if busy else "'port'") in out, out


def raw_handshake(port: int, host: str, path: str = "/ws", origin: str | None = None) -> str:
    """The status line a WebSocket handshake with these headers gets (a browser's request)."""
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: {host}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
        *([f"Origin: {origin}"] if origin else []),
    ]
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        return s.recv(4096).decode(errors="replace").split("\r\n", 1)[0]


def http_status(url: str, host: str | None = None) -> tuple[int, str]:
    req = urllib.request.Request(url, headers={"Host": host} if host else {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read().decode()


def test_a_rebinding_page_and_a_missing_token_are_refused(tmp_path):
    """A foreign Host (DNS rebinding) is refused on the page and the WebSocket; beyond
    loopback the page needs its token."""
    port = free_port()
    proc = start_alone(port, 30)
    try:
        wait_http(f"http://127.0.0.1:{port}/healthz", lambda: proc.poll() is None)
        evil = f"evil.example:{port}"
        code, body = http_status(f"http://127.0.0.1:{port}/", host=evil)
        assert code == 403 and "'evil.example' is not allowed" in body, (code, body)
        assert "101" not in raw_handshake(port, evil, origin=f"http://{evil}")
        assert " 101 " in raw_handshake(
            port, f"127.0.0.1:{port}", origin=f"http://127.0.0.1:{port}"
        )
        assert http_status(f"http://localhost:{port}/")[0] == 200
    finally:
        proc.terminate()
        proc.communicate(timeout=30)
    token = tmp_path / "web.token"
    token.write_text("0123456789abcdef0123456789abcdef\n")
    token.chmod(0o600)
    port = free_port()
    proc = start_alone(port, 30, "-p", "bind_address:=0.0.0.0", "-p", f"token_file:={token}")
    lines: list[str] = []  # read while it runs: what a terminated process left unread is lost
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        wait_http(f"http://127.0.0.1:{port}/healthz", lambda: proc.poll() is None)
        code, body = http_status(f"http://127.0.0.1:{port}/")
        assert code == 403 and "token is required" in body, (code, body)
        good = "?token=0123456789abcdef0123456789abcdef"
        assert http_status(f"http://127.0.0.1:{port}/{good}")[0] == 200
        local = f"127.0.0.1:{port}"
        assert "101" not in raw_handshake(port, local, "/ws", f"http://{local}")
        assert " 101 " in raw_handshake(port, local, f"/ws{good}", f"http://{local}")
        want = f"operator page: http://0.0.0.0:{port}/{good}"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not any(want in x for x in lines):
            time.sleep(0.1)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        reader.join(timeout=10)
    assert any(want in x for x in lines), "".join(lines)


def test_other_sites_and_bad_commands_are_refused_and_sigterm_stops_it_cleanly():
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    port = free_port()
    proc = start_alone(port, 30)
    try:
        wait_http(f"http://127.0.0.1:{port}/healthz", lambda: proc.poll() is None)
        ws_url = f"ws://127.0.0.1:{port}/ws"
        with pytest.raises(InvalidStatus):
            connect(ws_url, origin="http://elsewhere.example", open_timeout=10).close()
        with connect(ws_url, origin=f"http://127.0.0.1:{port}", open_timeout=10) as ws:
            hello = json.loads(ws.recv(timeout=10))
            assert hello["type"] == "hello" and hello["task"] == "nav"
            assert len(hello["scene"]["walls"]) == 6
            ws.send(json.dumps({"type": "goal", "x": "three", "y": 2.0}))
            ws.send("not json")
            errors = []
            while len(errors) < 2:
                m = json.loads(ws.recv(timeout=10))
                if m["type"] == "error":
                    errors.append(m["message"])
            assert "numbers x and y" in errors[0], errors
            proc.send_signal(signal.SIGTERM)  # with the page still connected
            out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert "Traceback" not in out and "Error" not in out, out
