"""The HTML report renders in a real headless browser, with its images."""

import os
import shutil
import subprocess

import pytest

from cameo_mcmc import diagnostics as dg

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def report_path(grid_run, tmp_path_factory):
    model, result = grid_run
    idata = dg.to_inference_data(result, model, seed=0)
    return dg.report(idata, tmp_path_factory.mktemp("rep") / "report.html", num_episodes=8,
                     max_policies=40)


def test_report_is_self_contained(report_path):
    text = open(report_path, encoding="utf-8").read()
    for section in ("Convergence (ArviZ)", "Chains", "Retained policies", "Greedy paths",
                    "moves while the curiosity network trains", "CVaR"):
        assert section in text, section
    assert text.count("data:image/png;base64,") >= 6
    assert "http://" not in text and "https://" not in text  # nothing to fetch


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium(report_path, tmp_path):
    url = "file://" + os.path.abspath(report_path)
    dom = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'p1'}",
                          "--virtual-time-budget=10000", "--dump-dom", url],
                         capture_output=True, text=True, timeout=120).stdout
    n = open(report_path, encoding="utf-8").read().count("<img ")
    assert f'data-images-loaded="{n}/{n}"' in dom, "every embedded image decoded in the browser"
    shot = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'p2'}", "--window-size=1100,2400",
                    f"--screenshot={shot}", url], capture_output=True, timeout=120)
    import matplotlib.image as mpimg

    pixels = mpimg.imread(shot)
    assert pixels.shape[0] > 1000 and pixels[..., :3].std() > 0.05  # not a blank page
