"""The lab's screenshot for the README and the docs (docs/figures/lab.png): the default lab
(flat floor, driving ahead) in Debian's chromium (software WebGL), after a few seconds.

    python scripts/screenshot.py [--out docs/figures/lab.png] [--seconds 6]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from app import Lab
from app.testing.browser import CHROMIUM, CHROMIUM_FLAGS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/figures/lab.png")
    parser.add_argument("--seconds", type=float, default=6.0, help="wall time before the shot")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    lab = Lab(port=0).start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            page = browser.new_page(viewport={"width": 1280, "height": 760})
            page.goto(lab.url)
            page.wait_for_selector("#lab-status", timeout=30_000)
            page.wait_for_function("() => document.querySelector('canvas') !== null")
            time.sleep(args.seconds)
            # viser's note that WebGL runs in software is for the user, not the picture.
            for button in page.locator(".mantine-Notification-closeButton").all():
                button.click()
            time.sleep(0.5)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            browser.close()
    finally:
        lab.stop()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
