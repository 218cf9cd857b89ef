"""Take the screenshot of the labelling page in docs/img/label-page.png.

Renders Door Close frames, asks one batch that is answered over HTTP (so that the
page lists labels given so far) and then two K = 4 queries, opens the page in
headless Chromium, types the numbers of the first query's two best frames and
saves a palette PNG.  Needs Debian's chromium and chromium-driver and Selenium
(``bash scripts/setup.sh --dev``)::

    python3 scripts/screenshot_label_page.py [OUT.png]
"""

from __future__ import annotations

import io
import json
import shutil
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
from PIL import Image

from rankrl.buffer.frames import encode_jpeg
from rankrl.config import EnvConfig, TeacherConfig
from rankrl.envs.episodes import collect_frames
from rankrl.teachers import HumanTeacher, Query
from rankrl.cli.label import sample_groups

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "teachers" / "human"))
from human_helpers import start_chromium  # noqa: E402 - the tests' browser setup


def post(url: str, token: str, path: str, body: dict) -> None:
    request = urllib.request.Request(
        url + path, data=json.dumps(body).encode(), method="POST",
        headers={"X-Rankrl-Token": token, "Content-Type": "application/json"},
    )
    urllib.request.urlopen(request).read()


def main(out: Path) -> None:
    from selenium.webdriver.common.action_chains import ActionChains

    task = "door-close-v3"
    pool = collect_frames(task, 0, EnvConfig(task=task, image_size=160), episodes=2, stride=6, max_steps=150)
    groups = sample_groups(pool, 4, 4, np.random.default_rng(3), "spread")
    queries = [
        Query(f"it{4 + i // 2:05d}-q{i % 2:03d}", "rank", [encode_jpeg(pool.frames[j]) for j in g], [int(j) for j in g],
              [float(pool.progress[j]) for j in g], task)
        for i, g in enumerate(groups)
    ]
    teacher = HumanTeacher(TeacherConfig(kind="human", label_timeout_s=1200), task, 0, stream=sys.stderr)
    base, token = teacher.url.split("/?token=")
    try:
        earlier = threading.Thread(target=teacher.answer, args=(queries[:2],))
        earlier.start()
        time.sleep(0.3)
        # as long on screen as a person takes (the page would measure it), for a plausible rate
        post(base, token, "/api/answer", {"query_id": queries[0].query_id, "ranking": [2, 4, 1, 3], "seconds": 7.5})
        post(base, token, "/api/answer", {"query_id": queries[1].query_id, "skip": True, "seconds": 2.5})
        post(base, token, "/api/send", {})
        earlier.join()
        current = threading.Thread(target=teacher.answer, args=(queries[2:],), daemon=True)
        current.start()

        driver, profile = start_chromium("1180,1010", "--hide-scrollbars")
        try:
            driver.get(teacher.url)
            time.sleep(2.0)
            shown = teacher._asked(queries[2]).shown_order
            best_first = sorted(range(4), key=lambda pos: -queries[2].progress[pos])
            for pos in best_first[:2]:  # the two most closed doors, in the page's numbering
                ActionChains(driver).send_keys(str(shown.index(pos) + 1)).perform()
            time.sleep(0.5)
            png = driver.get_screenshot_as_png()
        finally:
            driver.quit()
            shutil.rmtree(profile, ignore_errors=True)
    finally:
        teacher.close()
    shot = Image.open(io.BytesIO(png)).convert("RGB")
    shot.quantize(colors=64, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img/label-page.png"))
