"""Check the built documentation in a real browser: nothing cut, math rendered, images shown.

Opens every page of a built HTML tree in headless Chromium at 1280 × 900 px and checks:

- **no clipping**: no block element whose content is wider than its box (scrollWidth >
  clientWidth) unless that element scrolls (``overflow-x: auto`` or ``scroll``); the page
  itself is no wider than the window;
- **math**: on a page with math, MathJax has typeset every ``.math`` element
  (``mjx-container``), reports no error (``mjx-merror``), and no raw ``\\(``, ``\\[`` or
  ``$$`` is left in the text;
- **images**: every ``<img>`` has loaded (``naturalWidth > 0``);
- **offline**: the page asks for nothing on the network (requests to http/https are refused
  and reported) and every local file it asks for exists.

Not part of the test suite (CI has no browser).  Needs Playwright (``pip install
".[pagecheck]"``; no ``playwright install``: it drives the system Chromium, e.g. Debian's
``apt-get install chromium``)::

    sphinx-build -q -E -W --keep-going -b html docs docs/_build/html
    python docs/check_pages.py docs/_build/html --screenshots /tmp/pages

Exit code 0 when every page passes, 1 otherwise; one line per page.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WIDTH, HEIGHT = 1280, 900

# Runs in the page: every problem as a short string.
_PAGE_CHECK = r"""
() => {
  const problems = [];
  const describe = (el) => {
    let s = el.tagName.toLowerCase();
    if (el.id) s += '#' + el.id;
    if (el.classList.length) s += '.' + [...el.classList].slice(0, 2).join('.');
    const text = (el.innerText || '').trim().split('\n')[0].slice(0, 50);
    return s + (text ? ` "${text}"` : '');
  };
  const root = document.querySelector('main') || document.body;
  // Block-level boxes only (an inline glyph's overhang is no clipping), outside MathJax's
  // own layout; report the innermost box whose content is wider, with its widest child.
  const BLOCK = ['block', 'flex', 'grid', 'table', 'list-item', 'flow-root', 'table-cell'];
  const over = [];
  for (const el of root.querySelectorAll('*')) {
    const style = getComputedStyle(el);
    if (!BLOCK.includes(style.display) || el.clientWidth === 0) continue;
    if (el.closest('mjx-container')) continue;
    const wider = el.scrollWidth - el.clientWidth;
    if (wider > 1 && !['auto', 'scroll'].includes(style.overflowX)) over.push([el, wider, style]);
  }
  const reported = new Set(over.map(([el]) => el));
  for (const [el, wider, style] of over) {
    if ([...reported].some((other) => other !== el && el.contains(other))) continue;
    let widest = null;
    for (const child of el.children) {
      if (!widest || child.scrollWidth > widest.scrollWidth) widest = child;
    }
    problems.push(`${describe(el)} is cut or spills by ${wider}px (overflow-x ` +
                  `${style.overflowX})` + (widest ? `; widest child ${describe(widest)}` : ''));
  }
  const page = document.documentElement.scrollWidth - window.innerWidth;
  if (page > 1) problems.push(`the page is ${page}px wider than the window`);
  const maths = document.querySelectorAll('.math');
  const typeset = document.querySelectorAll('mjx-container');
  if (maths.length && typeset.length < maths.length) {
    problems.push(`${maths.length - typeset.length} of ${maths.length} equations not typeset`);
  }
  for (const err of document.querySelectorAll('mjx-merror')) {
    problems.push(`MathJax error: ${err.getAttribute('data-mjx-error') || err.textContent}`);
  }
  const clone = root.cloneNode(true);
  clone.querySelectorAll('pre, code, mjx-container, script').forEach((n) => n.remove());
  const text = clone.textContent;
  for (const raw of ['\\(', '\\[', '$$']) {
    if (text.includes(raw)) problems.push(`raw ${raw} left in the text`);
  }
  for (const img of document.images) {
    if (!(img.complete && img.naturalWidth > 0)) {
      problems.push(`image not loaded: ${img.getAttribute('src')}`);
    }
  }
  return {problems, equations: typeset.length, images: document.images.length};
}
"""


def check_pages(html_dir: Path, *, screenshots: Path | None = None,
                shots: tuple[str, ...] = ()) -> int:  # fmt: skip
    """Check every page under ``html_dir``; print one line per page; return the failures.

    Parameters
    ----------
    html_dir : Path
        A built Sphinx HTML tree.
    screenshots : Path, optional
        Folder for full-width PNG screenshots of the pages named in ``shots``.
    shots : tuple of str, optional
        Pages (paths relative to ``html_dir``) to photograph.
    """
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    from playwright.sync_api import sync_playwright

    html_dir = html_dir.resolve()
    pages = sorted(
        p for p in html_dir.rglob("*.html")
        if not any(part.startswith(("_", ".")) for part in p.relative_to(html_dir).parts)
        and p.name not in ("genindex.html", "search.html", "py-modindex.html")
    )  # fmt: skip
    failures = 0
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        context = browser.new_context(viewport={"width": WIDTH, "height": HEIGHT})
        for path in pages:
            rel = path.relative_to(html_dir).as_posix()
            page = context.new_page()
            external, missing = [], []

            def refuse(route, external=external):
                external.append(route.request.url)
                route.abort()

            page.route("http://**", refuse)
            page.route("https://**", refuse)
            page.on(
                "requestfailed",
                lambda req, missing=missing: (
                    missing.append(req.url) if req.url.startswith("file:") else None
                ),
            )
            page.goto(path.as_uri(), wait_until="load")
            loaded = []
            if page.evaluate("() => document.querySelector('.math') !== null"):
                try:
                    page.wait_for_function(
                        "() => window.MathJax && MathJax.startup && MathJax.startup.promise",
                        timeout=30_000,
                    )
                    page.evaluate("() => MathJax.startup.promise")
                    page.evaluate("() => document.fonts.ready")
                except PlaywrightTimeout:
                    loaded.append("MathJax did not start within 30 s")
            page.evaluate("() => window.scrollTo(0, document.body.scrollHeight)")
            page.wait_for_timeout(100)
            res = page.evaluate(_PAGE_CHECK)
            problems = loaded + list(res["problems"])
            problems += [f"network request refused: {u}" for u in external]
            problems += [f"missing file: {u}" for u in missing]
            status = "ok  " if not problems else "FAIL"
            more = f"\n       ... {len(problems) - 15} more" if len(problems) > 15 else ""
            print(f"{status} {rel}: {res['equations']} equations, {res['images']} images"
                  + "".join(f"\n       - {p}" for p in problems[:15]) + more)  # fmt: skip
            failures += bool(problems)
            if screenshots is not None and rel in shots:
                screenshots.mkdir(parents=True, exist_ok=True)
                page.evaluate("() => window.scrollTo(0, 0)")
                out = screenshots / (rel.replace("/", "_").removesuffix(".html") + ".png")
                page.screenshot(path=str(out), full_page=False)
                print(f"       screenshot {out}")
            page.close()
        browser.close()
    print(f"{len(pages)} pages, {failures} with problems")
    return failures


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python docs/check_pages.py HTML_DIR [--screenshots DIR]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("html_dir", type=Path, nargs="?", default=Path("docs/_build/html"))
    parser.add_argument("--screenshots", type=Path, default=None, help="folder for PNGs")
    parser.add_argument(
        "--shot",
        action="append",
        default=None,
        help="page to photograph (repeatable; default the model page and notebook 01)",
    )
    args = parser.parse_args(argv)
    if not (args.html_dir / "index.html").is_file():
        parser.error(f"{args.html_dir} holds no built docs (no index.html); run sphinx-build")
    shots = tuple(args.shot or ("model.html", "notebooks/01_closed_loop.html"))
    return 1 if check_pages(args.html_dir, screenshots=args.screenshots, shots=shots) else 0


if __name__ == "__main__":
    sys.exit(main())
