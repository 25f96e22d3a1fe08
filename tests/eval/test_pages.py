"""The leaderboard page and the report in a real headless browser (Debian's chromium and
chromium-driver with selenium; `.ci/run` installs them): no console errors, sorting a
column reorders the rows, every image loads, the 3D view is there; and a screenshot."""

from __future__ import annotations

import io
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from gem3d.tools.cli.main import cli

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver")
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("no chromium and chromedriver (apt-get install chromium chromium-driver)")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1300,900", "--enable-unsafe-swiftshader"):  # fmt: skip
        options.add_argument(arg)
    options.binary_location = CHROMIUM
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()


def errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def run(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def column(driver, index: int) -> list[str]:
    from selenium.webdriver.common.by import By

    rows = driver.find_elements(By.CSS_SELECTOR, "#leaderboard tbody tr")
    return [r.find_elements(By.TAG_NAME, "td")[index].get_attribute("data-value") for r in rows]


def test_the_leaderboard_page_loads_and_sorts(browser, loso_runs, direct_db, tmp_path):
    from selenium.webdriver.common.by import By

    page = tmp_path / "leaderboard.html"
    run("eval", "leaderboard", *loso_runs.values(), "--db", direct_db, "--html", page)
    browser.get(page.as_uri())
    assert errors(browser) == []
    headers = browser.find_elements(By.CSS_SELECTOR, "#leaderboard th")
    names = [h.text.replace("\n", " ") for h in headers]
    accuracy = names.index("frame acc.")
    ranked = column(browser, accuracy)
    assert ranked == sorted(ranked, key=float, reverse=True)  # as ranked: best first
    headers[accuracy].click()
    assert column(browser, accuracy) == sorted(ranked, key=float)  # ascending now
    headers[1].click()
    assert column(browser, 1) == sorted(column(browser, 1))  # by method name
    shot = np.asarray(Image.open(io.BytesIO(browser.get_screenshot_as_png())).convert("L"))
    assert shot.shape[0] > 500 and shot.std() > 10  # a page, not a blank screen
    assert browser.find_elements(By.TAG_NAME, "details")


def test_the_report_loads_with_its_images_and_3d_view(browser, loso_runs, direct_db, tmp_path):
    from selenium.webdriver.common.by import By

    out = tmp_path / "report"
    result = run("eval", "report", *loso_runs.values(), "--db", direct_db, "--examples", "1",
                 "-o", out)  # fmt: skip
    index = out / "index.html"
    assert result.stdout.strip() == str(index)
    browser.get(index.as_uri())
    assert errors(browser) == []
    images = browser.find_elements(By.TAG_NAME, "img")
    loaded = [browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth",
                                     img) for img in images]  # fmt: skip
    assert len(images) >= 4 and all(w and w > 0 for w in loaded)
    assert any(img.get_attribute("src").endswith(".gif") for img in images)
    assert browser.execute_script("return typeof Plotly") == "object"
    assert browser.find_elements(By.CSS_SELECTOR, ".js-plotly-plot")
