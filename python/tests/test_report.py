"""The tournament's report.html in a real headless browser (Debian's chromium): a short physics
tournament with --record --videos; the page loads from disk with no server, every image and
video resolves (the page's own check line, filled in once the media have loaded), and a
screenshot is not blank. Skipped without chromium unless CLEANARENA_REQUIRE_BROWSER is set
(scripts/dev test sets it: scripts/setup --test installs chromium)."""
import os
import pathlib
import re
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BINARY = pathlib.Path(os.path.abspath(os.environ.get("CLEANARENA_BIN", str(ROOT / "build" / "bin" / "cleanarena"))))
CHROMIUM = shutil.which("chromium")


def browser(*args):
    # --no-sandbox: CI runs as root, where chromium's sandbox refuses to start; a local file only
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--virtual-time-budget=8000", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    if not CHROMIUM:
        if os.environ.get("CLEANARENA_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed (scripts/setup --test installs it)")
        pytest.skip("no chromium")
    tmp = tmp_path_factory.mktemp("report")
    out = tmp / "out"
    r = subprocess.run([str(BINARY), "tournament", "--scenarios", "paper-env-1", "--agents", "transition-learner,oracle",
                        "--seeds", "1", "--max-actions", "3", "--out", str(out), "--record", str(tmp / "rec"), "--videos"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (out / "report.html").exists()
    return out


def test_the_page_stands_alone(report):
    html = (report / "report.html").read_text()
    assert "paper-env-1" in html and "oracle (privileged)" in html
    # nothing from elsewhere: images inline, videos beside the page
    assert not re.search(r"""(src|href)=["'](https?:)?//""", html)
    for src in re.findall(r"""<video[^>]* src="([^"]+)""", html):
        assert (report / src).exists(), src
    assert html.count("data:image/png;base64,") >= 1
    # the learned matrix beside the simulator's true one, measured from its labels (physics)
    assert "measured from the simulator's labels" in html
    assert "mean |learned &minus; true|" in html


def test_every_image_and_video_resolves_in_chromium(report):
    r = browser("--dump-dom", (report / "report.html").as_uri())
    m = re.search(r"media: images (\d+)/(\d+), videos (\d+)/(\d+)", r.stdout)
    assert m, r.stdout[-2000:] + r.stderr[-2000:]
    images_ok, images, videos_ok, videos = map(int, m.groups())
    assert images >= 1 and images_ok == images
    assert videos == 2 and videos_ok == videos, "each agent's first seed, decoded by the browser"


def test_a_screenshot_is_not_blank(report, tmp_path):
    shot = tmp_path / "report.png"
    r = browser("--window-size=1200,1400", f"--screenshot={shot}", (report / "report.html").as_uri())
    assert shot.exists(), r.stderr[-2000:]
    from PIL import Image, ImageStat  # Debian's python3-pil, which python3-matplotlib brings
    image = Image.open(shot).convert("L")
    assert image.size == (1200, 1400)
    assert ImageStat.Stat(image).stddev[0] > 10, "a blank page"
