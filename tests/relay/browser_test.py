#!/usr/bin/env python3
"""The relay in a real browser: tw-demo --serve on 4 ranks with a 2x1 tile
wall, headless Chromium (Debian's, driven by Selenium and chromedriver) on
the page. Asserts that frames arrive and paint (a non-blank canvas, the
frame counter rising), that both displays of the wall show, that a drag on
the canvas steers the rendered view, that a stalled viewer beside the
browser changes none of that, and that a wrong token is refused. Saves a
screenshot as the test's artifact.

usage: browser_test.py TW_RUN TW_DEMO ARTIFACT_DIR
"""
import base64
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By


def wait_for(what, predicate, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {seconds} s waiting for {what}")


def stalled_viewer(host, port, token):
    """A WebSocket viewer that completes the handshake and never reads."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connecting: a small window
    s.settimeout(10)
    s.connect((host, port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET /ws?token={token} HTTP/1.1\r\nHost: {host}:{port}\r\n"
               "Upgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    reply = s.recv(256)
    assert reply.startswith(b"HTTP/1.1 101"), reply
    return s


def main():
    tw_run, tw_demo, artifacts = sys.argv[1:4]
    os.makedirs(artifacts, exist_ok=True)
    log_path = os.path.join(artifacts, "relay-browser-demo.log")
    log = open(log_path, "w")
    demo = subprocess.Popen([tw_run, "-n", "4", "--timeout", "300", tw_demo, "--size", "256x256",
                             "--displays", "2x1", "--voxels", "64", "--serve", "127.0.0.1:0",
                             "--frames", "0"], stdout=log, stderr=subprocess.STDOUT)
    driver = None
    try:
        def url():
            m = re.search(r"watch and steer at (http://\S+)", open(log_path).read())
            return m.group(1) if m else None
        page = wait_for("the demo's relay address", url, 60)
        m = re.match(r"http://([\d.]+):(\d+)/\?token=(\w+)", page)
        host, port, token = m.group(1), int(m.group(2)), m.group(3)

        try:
            urllib.request.urlopen(f"http://{host}:{port}/?token=not-{token}", timeout=10)
            raise AssertionError("a wrong token was served")
        except urllib.error.HTTPError as e:
            assert e.code == 403, e.code

        stalled = stalled_viewer(host, port, token)

        options = webdriver.ChromeOptions()
        options.binary_location = "/usr/bin/chromium"
        for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                  "--window-size=900,700"):
            options.add_argument(a)
        driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
        driver.set_page_load_timeout(30)
        driver.get(page)

        state = lambda: driver.execute_script(
            "return {frames: window.twState.frames, displays: Array.from(window.twState.displays),"
            " steering: window.twState.steering};")
        first = wait_for("five frames painted", lambda: state()["frames"] >= 5 and state(), 90)
        painted = driver.execute_script("""
            const c = document.getElementById('view');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let lit = 0;
            for (let i = 0; i < d.length; i += 4) if (d[i] + d[i + 1] + d[i + 2] > 30) lit++;
            return [c.width, c.height, lit];""")
        assert painted[0] == 256 and painted[1] == 256, painted
        assert painted[2] > 1000, f"the canvas is blank: {painted[2]} lit pixels"
        wait_for("both displays of the wall", lambda: sorted(state()["displays"]) == [0, 1], 60)
        assert driver.find_element(By.ID, "displays").text == "2"

        def azimuth():
            m = re.search(r"azimuth (-?[\d.]+)", driver.find_element(By.ID, "view-angles").text)
            return float(m.group(1)) if m else None
        wait_for("the view's angles", lambda: azimuth() is not None, 30)
        canvas = driver.find_element(By.ID, "view")
        # Drag left by 120 px: the page asks for an azimuth 60 degrees on.
        chain = ActionChains(driver).move_to_element(canvas).click_and_hold()
        for _ in range(12):
            chain = chain.move_by_offset(-10, 0).pause(0.05)
        chain.release().perform()
        assert state()["steering"] > 0, "the drag sent no steering request"
        asked = driver.execute_script("return view.azimuth;")
        wait_for(f"a frame rendered at the steered azimuth {asked:.1f}",
                 lambda: abs(azimuth() - asked) < 0.01, 60)

        before = state()["frames"]
        wait_for("frames after steering", lambda: state()["frames"] >= before + 5, 60)
        driver.save_screenshot(os.path.join(artifacts, "relay-browser.png"))
        shown = {k: driver.find_element(By.ID, k).text
                 for k in ("fps", "latency", "t-render", "t-composite", "t-encode", "bytes", "rate")}
        stalled.close()
        print(f"browser: {state()['frames']} frames painted, displays {state()['displays']}, "
              f"steered to azimuth {asked:.1f}; first check at {first['frames']} frames")
        print("page shows: " + ", ".join(f"{k} {v}" for k, v in shown.items()))
    finally:
        if driver is not None:
            driver.quit()
        demo.send_signal(signal.SIGINT)
        try:
            demo.wait(60)
        except subprocess.TimeoutExpired:
            demo.kill()
            raise
        log.close()
    out = open(log_path).read()
    m = re.search(r"relay: (\d+) frames published, (\d+) sent to viewers, (\d+) dropped for slow "
                  r"viewers, (\d+) steering requests", out)
    assert m, "the demo did not stop cleanly:\n" + out[-3000:]
    assert int(m.group(4)) > 0, m.group(0)
    assert int(m.group(3)) > 0, "the stalled viewer was never dropped a frame: " + m.group(0)
    print("demo:", m.group(0))


if __name__ == "__main__":
    main()
