"""Opens an analysis report.html in headless Chromium (Debian's, driven by Playwright) as a
reader would, and prints as JSON what the test checks: console errors and failed or outside
requests, every figure's size and caption, every animation's frame count, whether the animation
clock runs. Saves a screenshot of the first screen.

    python check_report.py REPORT.html SCREENSHOT.png
"""

import json
import os
import pathlib
import sys

from playwright.sync_api import sync_playwright


def main():
    report = pathlib.Path(sys.argv[1]).resolve()
    screenshot = sys.argv[2]
    chromium = os.environ.get("MFEA_RL_CHROMIUM", "/usr/bin/chromium")
    errors, requests = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1440, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("requestfailed", lambda r: errors.append(f"failed request {r.url}"))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(report.as_uri(), wait_until="load")
        figures = page.eval_on_selector_all(
            "figure > svg",
            """els => els.map(e => {
                const r = e.getBoundingClientRect();
                return {width: r.width, height: r.height,
                        frames: e.getAttribute('data-frames'),
                        caption: e.parentElement.querySelector('figcaption').textContent};
            })""",
        )
        clock = "() => Array.from(document.querySelectorAll('svg[data-frames]')).map(s => s.getCurrentTime())"
        before = page.evaluate(clock)
        page.wait_for_timeout(400)
        after = page.evaluate(clock)
        headings = page.eval_on_selector_all("nav a", "els => els.map(e => e.textContent)")
        page.screenshot(path=screenshot)
        # On a 1,300-pixel-wide window: every table's box and caption within the window, and a
        # table too wide for the page scrolls in a box at most a screen tall (its bar in view).
        page.set_viewport_size({"width": 1300, "height": 800})
        tables = page.evaluate(
            """() => Array.from(document.querySelectorAll('table')).map(t => {
                const box = t.parentElement, caption = box.previousElementSibling;
                const b = box.getBoundingClientRect(), c = caption.getBoundingClientRect();
                return {box_right: b.right, caption_right: c.right, window: document.documentElement.clientWidth,
                        table_width: t.scrollWidth, box_width: box.clientWidth,
                        scrolls: getComputedStyle(box).overflowX === 'auto', box_height: b.height,
                        screen: window.innerHeight};
            })"""
        )
        browser.close()
    outside = [u for u in requests if not u.startswith("file:")]
    print(json.dumps({
        "errors": errors,
        "outside_requests": outside,
        "figures": figures,
        "clock_runs": bool(before) and all(b < a for b, a in zip(before, after)),
        "contents": headings,
        "tables": tables,
    }))


if __name__ == "__main__":
    main()
