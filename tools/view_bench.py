"""Measure `xsycon view` in headless chromium: frames per second drawn in the browser and
ticks per second of simulation at a few speeds, and take the README's screenshot.

    python tools/view_bench.py [CONFIG] [--shot docs/img/view.png]

Prints one line per speed; the numbers go into docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.test_view import CHROMIUM, DRIVER, free_port, start_view  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config", nargs="?")
    p.add_argument("--shot", help="save a screenshot of the page here")
    args = p.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    port = free_port()
    # No quota and a long run, so that the fast speeds measure ticks, not restarts.
    endless = ["--set", "de_quota=0", "--set", "max_ticks=100000000"]
    proc = start_view(port, *([args.config] if args.config else []), *endless)
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--window-size=1320,780"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        driver.get(f"http://127.0.0.1:{port}/")
        time.sleep(1.5)
        driver.find_element("id", "go").click()
        for slider in (0, 30, 60, 100):
            driver.execute_script(
                f"const s = document.getElementById('speed'); s.value = {slider}; s.dispatchEvent(new Event('input'));"
            )
            time.sleep(1.2)
            t0, k0 = time.time(), driver.execute_script("return window.xsycon.frame().head.tick")
            time.sleep(4)
            t1, k1 = time.time(), driver.execute_script("return window.xsycon.frame().head.tick")
            fps = driver.find_element("id", "fps").text
            tpf = driver.find_element("id", "speed-v").text
            print(f"speed {tpf:>5} ticks/frame: {fps:>7} in the browser, {(k1 - k0) / (t1 - t0):9.0f} ticks/s")
            if driver.execute_script("return window.xsycon.frame().head.done"):
                driver.find_element("id", "setup").click()
                time.sleep(0.5)
                driver.find_element("id", "go").click()
        if args.shot:
            driver.find_element("id", "setup").click()
            driver.execute_script(
                "const s = document.getElementById('speed'); s.value = 0; s.dispatchEvent(new Event('input'));"
            )
            time.sleep(0.5)
            driver.find_element("id", "go").click()
            time.sleep(6)
            driver.find_element("id", "go").click()
            Path(args.shot).parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(args.shot)
            print(f"wrote {args.shot}")
    finally:
        driver.quit()
        proc.kill()
        proc.communicate()


if __name__ == "__main__":
    main()
