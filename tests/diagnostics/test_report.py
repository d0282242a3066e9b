"""The HTML report renders in a real headless browser, with its images."""

import base64
import io
import os
import re
import shutil
import subprocess

import jax
import pytest

import cameo_mcmc as cm
from cameo_mcmc import diagnostics as dg
from cameo_mcmc import models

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
                    "moves while the curiosity network trains", "CVaR", "What the policies do",
                    "Distinct goal paths of the retained policies"):
        assert section in text, section
    assert text.count("data:image/png;base64,") >= 6
    assert "http://" not in text and "https://" not in text  # nothing to fetch
    # every section and figure of a healthy run is built: no fallback note
    assert "Not drawn:" not in text and "could not be built" not in text


def _images_decode_in_chromium(path, profile):
    url = "file://" + os.path.abspath(path)
    dom = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}",
                          "--virtual-time-budget=10000", "--dump-dom", url],
                         capture_output=True, text=True, timeout=120).stdout
    n = open(path, encoding="utf-8").read().count("<img ")
    assert f'data-images-loaded="{n}/{n}"' in dom, "every embedded image decoded in the browser"


@pytest.fixture(scope="module")
def cartpole_report(tmp_path_factory):
    model = models.get("cartpole")
    res = cm.sample(cm.mcwm(model, num_episodes=4), jax.random.key(0), num_chains=2, num_steps=24,
                    progress=False)
    idata = dg.to_inference_data(res, model, seed=0)
    return dg.report(idata, tmp_path_factory.mktemp("cp") / "report.html", num_episodes=8, max_policies=20)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")
def test_behaviour_section_trajectories_and_animation(cartpole_report, tmp_path):
    """Cartpole: the state-space trajectories of the distinct policies and an animated GIF of
    the most different pair, which decode in the browser; the GIF has many frames (guards an
    animation that silently degrades to a still image)."""
    from PIL import Image

    text = open(cartpole_report, encoding="utf-8").read()
    assert "What the policies do" in text and "State-space trajectories" in text
    gif = re.search(r'data:image/gif;base64,([^"]+)', text)
    assert gif, "the most different pair is animated"
    im = Image.open(io.BytesIO(base64.b64decode(gif.group(1))))
    assert im.format == "GIF" and im.n_frames > 1
    _images_decode_in_chromium(cartpole_report, tmp_path / "p")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium(report_path, tmp_path):
    _images_decode_in_chromium(report_path, tmp_path / "p1")
    url = "file://" + os.path.abspath(report_path)
    shot = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'p2'}", "--window-size=1100,2400",
                    f"--screenshot={shot}", url], capture_output=True, timeout=120)
    import matplotlib.image as mpimg

    pixels = mpimg.imread(shot)
    assert pixels.shape[0] > 1000 and pixels[..., :3].std() > 0.05  # not a blank page
