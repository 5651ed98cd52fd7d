"""`xsycon view` in a real headless browser (Debian's chromium through selenium): the page
loads without console errors, go animates, setup applies the sliders, the policy picker
runs a learned model, a click places a beacon, saving works, and the server stops on
Ctrl-C and refuses a port in use."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser
ROOT = Path(__file__).resolve().parents[1]
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
if not (CHROMIUM and DRIVER):
    if os.environ.get("CI"):
        pytest.fail("CI: chromium and chromedriver must be installed (.ci/run installs them)", pytrace=False)
    pytest.skip("needs chromium and chromedriver (apt-get install chromium chromium-driver)", allow_module_level=True)
webdriver = pytest.importorskip("selenium.webdriver")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_view(port: int, *args: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "xsycon_env.cli", "view", *args, "--no-browser", "--port", str(port)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 30
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return proc
        if proc.poll() is not None:
            raise AssertionError(proc.communicate()[1])
        time.sleep(0.1)
    proc.kill()
    proc.communicate()
    raise AssertionError("the view did not start within 30 s")


@pytest.fixture(scope="module")
def server():
    port = free_port()
    proc = start_view(port)
    yield port, proc
    if proc.poll() is None:
        proc.kill()
    proc.communicate()  # closes the pipes


@pytest.fixture(scope="module")
def browser(server, tmp_path_factory):
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900"):
        opts.add_argument(a)
    downloads = tmp_path_factory.mktemp("downloads")
    opts.add_experimental_option("prefs", {"download.default_directory": str(downloads)})
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    # Chromium leaves its singleton-socket folder in TMPDIR when it exits; give it one that
    # pytest cleans up, so test runs do not pile folders up in /tmp.
    browser_tmp = tmp_path_factory.mktemp("chromium-tmp")
    service = Service(DRIVER, env={**os.environ, "TMPDIR": str(browser_tmp)})
    driver = webdriver.Chrome(service=service, options=opts)
    driver.set_page_load_timeout(30)
    # Headless chromium saves downloads only where told to.
    driver.execute_cdp_cmd("Browser.setDownloadBehavior", {"behavior": "allow", "downloadPath": str(downloads)})
    driver.get(f"http://127.0.0.1:{server[0]}/")
    driver.downloads = downloads
    wait_for(driver, "return window.xsycon && window.xsycon.frame() !== null")
    yield driver
    driver.quit()


def wait_for(driver, script: str, timeout: float = 20):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = driver.execute_script(script)
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for: {script}")


def head(driver) -> dict:
    return driver.execute_script("return window.xsycon.frame().head")


def click(driver, element_id: str) -> None:
    driver.find_element("id", element_id).click()


def test_page_loads_without_console_errors(browser):
    assert browser.title == "xsycon view"
    assert head(browser)["tick"] == 0 and head(browser)["carriers"] == 25
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    options = [o.text for o in browser.find_elements("css selector", "#policy option")]
    assert options[:2] == ["greedy", "random"] and "ppo_baseline_40M" in options


def test_go_animates_the_world(browser):
    canvas = browser.find_element("id", "world")
    before = canvas.screenshot_as_png
    click(browser, "go")
    wait_for(browser, "return window.xsycon.frame().head.tick >= 30")
    after = canvas.screenshot_as_png
    click(browser, "go")  # stop
    assert before != after
    tick = int(browser.find_element("id", "tick").text)
    assert tick >= 30
    assert len(browser.execute_script("return window.xsycon.history()")) > 10  # the live plots' data


def test_a_slider_and_setup_change_the_world(browser):
    browser.execute_script(
        "const s = document.getElementById('slider-num_carriers'); s.value = 80; s.dispatchEvent(new Event('input'));"
    )
    assert browser.find_element("id", "v-num_carriers").text == "80"
    click(browser, "setup")
    wait_for(browser, "return window.xsycon.frame().head.carriers === 80")
    assert head(browser)["tick"] == 0


def test_the_policy_picker_runs_the_learned_model(browser):
    from selenium.webdriver.support.ui import Select

    Select(browser.find_element("id", "policy")).select_by_visible_text("ppo_baseline_40M")
    wait_for(browser, "return window.xsycon.frame().head.policy === 'ppo_baseline_40M'")
    click(browser, "step")
    wait_for(browser, "return window.xsycon.frame().head.tick === 1")
    assert browser.find_element("id", "policy-now").text.startswith("ppo_baseline_40M")
    Select(browser.find_element("id", "policy")).select_by_visible_text("greedy")
    wait_for(browser, "return window.xsycon.frame().head.policy === 'greedy'")


def test_a_click_places_and_removes_a_beacon(browser):
    from selenium.webdriver.common.action_chains import ActionChains

    canvas = browser.find_element("id", "world")
    centre = (
        "const f = window.xsycon.frame();"
        "const c = f.flags[Math.floor(f.head.h / 2) * f.head.w + Math.floor(f.head.w / 2)];"
    )
    assert not browser.execute_script(centre + "return c & 8;")
    # The canvas centre is patch (0, 0): offsets are from the element's centre.
    ActionChains(browser).move_to_element_with_offset(canvas, 1, 1).click().perform()
    wait_for(browser, centre + "return (c & 8) !== 0;")
    ActionChains(browser).move_to_element_with_offset(canvas, 1, 1).click().perform()
    wait_for(browser, centre + "return (c & 8) === 0;")


def test_saving_the_frame_and_the_metrics(browser):
    click(browser, "step")
    click(browser, "save-csv")
    click(browser, "save-png")

    def saved() -> list[str]:
        # Chromium writes a download as NAME.crdownload and renames it when it is whole.
        return sorted(p.name for p in browser.downloads.glob("*") if p.suffix != ".crdownload")

    deadline = time.time() + 10
    while time.time() < deadline and not ("xsycon_metrics.csv" in saved() and any(n.endswith(".png") for n in saved())):
        time.sleep(0.1)
    names = saved()
    assert "xsycon_metrics.csv" in names and any(n.endswith(".png") for n in names), names
    lines = (browser.downloads / "xsycon_metrics.csv").read_text().splitlines()
    assert lines[0] == "tick,miss_rate,mean_latency,service_throughput,coverage_entropy" and len(lines) >= 2


@pytest.mark.parametrize(
    "bad, words",
    [
        ("not json", 'expected a JSON object with a "cmd"'),
        ("[1, 2]", 'expected a JSON object with a "cmd"'),
        ('{"cmd": "fly"}', "unknown command 'fly'"),
        ('{"cmd": "setup", "params": "x"}', "params: expected an object"),
        ('{"cmd": "setup", "params": {"kappa": "nan"}}', "params.kappa: expected a number, got 'nan'"),
        ('{"cmd": "setup", "params": {"kappa": -5}}', "kappa"),
        ('{"cmd": "setup", "params": {"num_carriers": 2.5}}', "params.num_carriers: expected a whole number"),
        ('{"cmd": "beacon", "x": 1e30, "y": 0}', "beacon: x: expected a whole number"),
        ('{"cmd": "beacon", "x": 100, "y": 0}', "outside the map"),
        ('{"cmd": "speed", "ticks_per_frame": "fast"}', "speed: ticks_per_frame: expected a number"),
    ],
)
def test_a_bad_message_is_answered_and_the_session_goes_on(server, bad, words):
    import json

    from websockets.sync.client import connect

    port, _ = server
    with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=30) as ws:
        assert json.loads(ws.recv(timeout=30))["type"] == "hello"
        assert isinstance(ws.recv(timeout=30), bytes)  # the first frame
        ws.send(bad)
        reply = json.loads(ws.recv(timeout=30))
        assert reply["type"] == "error" and words in reply["message"], reply
        if '"setup"' in bad:  # a refused setup also sends the controls as they are
            assert json.loads(ws.recv(timeout=30))["type"] == "hello"
        ws.send('{"cmd": "step"}')
        assert isinstance(ws.recv(timeout=30), bytes)  # still served


def test_a_refused_setup_keeps_the_values_the_session_had(server):
    """A slider value the config refuses is answered and dropped: it used to be kept, so
    every later setup failed on it until the slider itself was moved back."""
    import json

    from websockets.sync.client import connect

    port, _ = server
    with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=30) as ws:
        assert json.loads(ws.recv(timeout=30))["type"] == "hello"
        assert isinstance(ws.recv(timeout=30), bytes)
        ws.send('{"cmd": "setup", "params": {"num_carriers": 100000}}')
        reply = json.loads(ws.recv(timeout=30))
        assert reply["type"] == "error" and "num_carriers" in reply["message"], reply
        # Then the controls as the world has them, for the page to show.
        controls = json.loads(ws.recv(timeout=30))
        assert controls["type"] == "hello" and controls["sliders"]["num_carriers"]["value"] == 25, controls
        ws.send('{"cmd": "setup", "params": {"kappa": 1.0}}')
        frame = ws.recv(timeout=30)
        assert isinstance(frame, bytes), frame  # the new world's frame, not the same error


def test_a_port_in_use_is_refused_with_a_clear_message(server):
    port, _ = server
    r = subprocess.run(
        [sys.executable, "-m", "xsycon_env.cli", "view", "--no-browser", "--port", str(port)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert r.returncode == 2
    assert f"port {port} on 127.0.0.1 is in use" in r.stderr and "Traceback" not in r.stderr


def test_ctrl_c_stops_the_server_promptly():
    port = free_port()
    proc = start_view(port)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "stopped" in out
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0
