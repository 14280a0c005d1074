"""The explorers where students use them: JupyterLab in a real (headless) Chromium.

nbval runs the notebooks headless and cannot see the browser side of a widget. This test serves
a copy of the notebooks with JupyterLab (quick profile), opens each explorer's notebook in
Chromium, runs all its cells from JupyterLab's Run menu, moves one control of the explorer as a
student would, checks that the view is redrawn (its image and its summary line change), and saves
a screenshot to ``figures/browser/``. ``make explorers-check`` installs what it needs (Debian's
chromium and chromium-driver, and selenium from requirements-browser.txt) and runs it; without
them the test is skipped, saying why.
"""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

webdriver = pytest.importorskip("selenium.webdriver", reason="needs requirements-browser.txt")
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    not (CHROMIUM and DRIVER), reason="needs Debian's chromium and chromium-driver"
)

RUN_SECONDS = 900
"""How long a notebook's cells may take to run in the browser (the quick profile)."""

EXPLORERS = {
    "00_mazes_and_data.ipynb": "slider",
    "03_clustering_figures.ipynb": "slider",
    "04_forward_model_and_low_level_planner.ipynb": "slider",
    "05_hierarchical_planning.ipynb": "dropdown",
    "07_exogenous_noise.ipynb": "dropdown",
    "09_ablations.ipynb": "dropdown",
}
"""Each explorer's notebook and the kind of control the test moves."""

TOKEN = "pclast-browser-check"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab serving a copy of the notebooks (running them must not rewrite ours)."""
    folder = tmp_path_factory.mktemp("lab") / "notebooks"
    shutil.copytree(ROOT / "notebooks", folder)
    (folder.parent / "pyproject.toml").write_text("")  # outputs go beside the copy, not here
    # The committed records that notebooks read (09's ablation records, 07's full-profile run).
    shutil.copytree(ROOT / "results", folder.parent / "results")
    port = _free_port()
    env = {**os.environ, "PCLAST_PROFILE": "quick", "PCLAST_QUIET": "1"}
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jupyterlab",
            "--no-browser",
            f"--port={port}",
            f"--IdentityProvider.token={TOKEN}",
            f"--ServerApp.root_dir={folder}",
            f"--LabApp.workspaces_dir={folder.parent / 'workspaces'}",  # no restored tabs
            *(["--allow-root"] if os.geteuid() == 0 else []),  # CI containers run as root
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(120):
        try:
            urllib.request.urlopen(f"{url}/api/status?token={TOKEN}", timeout=2)
            break
        except OSError:
            time.sleep(0.5)
    else:
        server.kill()
        pytest.fail("JupyterLab did not start within a minute")
    yield url
    server.terminate()
    server.wait(timeout=30)


@pytest.fixture
def browser():
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1400,1000",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=webdriver.ChromeService(DRIVER), options=options)
    yield driver
    driver.quit()


def _close_sessions(url: str) -> None:
    """Shut down the kernels earlier tests started: a restored tab of a notebook whose kernel
    still runs shows that notebook's live explorer next to the one under test."""
    with urllib.request.urlopen(f"{url}/api/sessions?token={TOKEN}", timeout=10) as answer:
        sessions = json.loads(answer.read())
    for session in sessions:
        request = urllib.request.Request(
            f"{url}/api/sessions/{session['id']}?token={TOKEN}", method="DELETE"
        )
        urllib.request.urlopen(request, timeout=30).close()


def _run_all(driver, url: str, notebook: str) -> None:
    _close_sessions(url)
    # A workspace of its own per notebook: JupyterLab restores no tab of an earlier test.
    driver.get(f"{url}/lab/workspaces/{notebook[:2]}/tree/{notebook}?token={TOKEN}")
    wait = WebDriverWait(driver, 180)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, ".jp-Notebook .jp-Cell"))
    # The status bar reads "Python 3 (ipykernel) | Idle" once the kernel has started.
    wait.until(lambda d: d.find_elements(By.XPATH, "//*[contains(text(), '| Idle')]"))
    for accept in driver.find_elements(By.CSS_SELECTOR, ".jp-Dialog .jp-mod-accept"):
        accept.click()  # a kernel chooser, where JupyterLab asks
    for button in driver.find_elements(By.CSS_SELECTOR, ".jp-toast-button"):
        if button.text == "No":  # the news prompt, which would cover the screenshots
            button.click()
    menu = [e for e in driver.find_elements(By.CSS_SELECTOR, ".lm-MenuBar-item") if e.text == "Run"]
    menu[0].click()
    labels = wait.until(
        lambda d: [
            e
            for e in d.find_elements(By.CSS_SELECTOR, ".lm-Menu-itemLabel")
            if e.text == "Run All Cells"
        ]
    )
    labels[0].click()


def _explorer(driver):
    """The explorer's widget, once its view is drawn (None before)."""
    found = driver.find_elements(By.CSS_SELECTOR, ".pclast-explorer")
    return found[0] if found and found[0].find_elements(By.CSS_SELECTOR, ".pclast-view") else None


def _all_run(driver) -> bool:
    """No cell is running or waiting to run (no ``[*]`` prompt)."""
    prompts = driver.find_elements(By.CSS_SELECTOR, ".jp-InputPrompt")
    return bool(prompts) and not any("*" in prompt.text for prompt in prompts)


def _move(driver, explorer, kind: str) -> None:
    if kind == "slider":
        handle = explorer.find_element(By.CSS_SELECTOR, ".noUi-handle")
        handle.click()
        handle.send_keys(Keys.ARROW_RIGHT * 5)
    else:
        Select(explorer.find_element(By.CSS_SELECTOR, "select")).select_by_index(1)


@pytest.mark.parametrize("notebook", list(EXPLORERS))
def test_explorer_redraws_when_a_student_moves_it(lab, browser, notebook, request, tmp_path):
    folder = ROOT / "figures" / "browser"
    folder.mkdir(parents=True, exist_ok=True)
    # The whole page as the test left it, for a failure's report (pytest keeps tmp_path).
    request.addfinalizer(lambda: browser.save_screenshot(str(tmp_path / "page.png")))
    _run_all(browser, lab, notebook)
    explorer = WebDriverWait(browser, RUN_SECONDS, poll_frequency=2).until(_explorer)
    # The kernel answers a control only between cells: wait until Run All has finished.
    WebDriverWait(browser, RUN_SECONDS, poll_frequency=2).until(_all_run)
    browser.execute_script("arguments[0].scrollIntoView();", explorer)
    image = explorer.find_element(By.CSS_SELECTOR, ".pclast-view").get_attribute("src")
    summary = explorer.find_element(By.CSS_SELECTOR, ".pclast-summary").text
    _move(browser, explorer, EXPLORERS[notebook])
    WebDriverWait(browser, 120).until(
        lambda d: (
            explorer.find_element(By.CSS_SELECTOR, ".pclast-view").get_attribute("src") != image
        )
    )
    assert explorer.find_element(By.CSS_SELECTOR, ".pclast-summary").text != summary
    explorer.screenshot(str(folder / f"{notebook[:2]}_explorer.png"))
