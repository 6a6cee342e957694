"""The HTML pages in a real browser (issue 19): a run's report and a compare page opened in
headless Chromium through Selenium (the Debian packages ``chromium`` and ``chromium-driver``;
``make test`` installs them where it can, otherwise this test skips naming what is missing).

Checked on each page: no console error, every image decoded (``naturalWidth > 0``), the tables
there with numbers in them, and every local link resolving to a file (the bag, config.yaml,
summary.json, the reports of the compare page's runs). The run and the campaign are synthetic
(test_report.make_run writes a real MCAP bag and metrics.json the way a run does), so the pages
are rendered by the project's own code from real files.
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

import pytest

CHROMIUM = Path('/usr/bin/chromium')
REPORT_TESTS = Path(__file__).parents[1] / 'ros_ws/src/wave_bringup/test/test_report.py'


def _make_run(*args: Any, **kwargs: Any) -> Path:
    """test_report.make_run: a run directory (config.yaml, a real MCAP bag, metrics.json)."""
    spec = importlib.util.spec_from_file_location('wavecomp_test_report', REPORT_TESTS)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.make_run(*args, **kwargs)


DRIVER = shutil.which('chromedriver') or '/usr/bin/chromedriver'


@pytest.fixture(scope='module')
def browser() -> Iterator[Any]:
    missing = [str(p) for p in (CHROMIUM, Path(DRIVER)) if not p.exists()]
    if missing:
        pytest.skip(
            f'no headless browser: {", ".join(missing)} missing (Debian packages chromium and '
            'chromium-driver; `make test` installs them as root with apt-get)'
        )
    webdriver = pytest.importorskip('selenium.webdriver', reason='selenium is not installed')
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for arg in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage'):
        opts.add_argument(arg)
    opts.add_argument('--allow-file-access-from-files')
    opts.set_capability('goog:loggingPrefs', {'browser': 'ALL'})
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


def _page_facts(driver: Any, page: Path) -> dict[str, Any]:
    driver.get(page.resolve().as_uri())
    facts = driver.execute_script(
        """
        const imgs = Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth]);
        const tables = Array.from(document.querySelectorAll('table')).map(t =>
            Array.from(t.querySelectorAll('td')).map(td => td.textContent.trim()));
        const links = Array.from(document.querySelectorAll('a[href]')).map(a => a.href);
        return {imgs: imgs, tables: tables, links: links, title: document.title};
        """
    )
    facts['console'] = [e for e in driver.get_log('browser') if e.get('level') == 'SEVERE']
    return facts


NUMBER = re.compile(r'[-+]?\d+(\.\d+)?')


def _check(facts: dict[str, Any], page: Path, *, min_images: int, min_tables: int) -> None:
    assert facts['console'] == [], f'{page}: console errors {facts["console"]}'
    assert len(facts['imgs']) >= min_images, f'{page}: {len(facts["imgs"])} images'
    broken = [src for src, done, width in facts['imgs'] if not done or width <= 0]
    assert broken == [], f'{page}: images not loaded: {broken}'
    tables = [t for t in facts['tables'] if t]
    assert len(tables) >= min_tables, f'{page}: {len(tables)} tables with cells'
    for cells in tables:
        assert any(NUMBER.fullmatch(c.split(' ')[0]) for c in cells), (
            f'{page}: a table without numbers: {cells[:8]}'
        )
    for href in facts['links']:
        url = urlparse(href)
        if url.scheme != 'file':
            continue
        target = Path(unquote(url.path))
        assert target.exists(), f'{page}: link {href} does not resolve'


@pytest.fixture(scope='module')
def campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Any]]:
    """Two synthetic runs (8 s each) through run_matrix with their reports, and the tables."""
    from wave_bringup.compare import run_matrix, summarise, write_tables
    from wave_bringup.config import build_config
    from wave_bringup.landing import LandingLimits
    from wave_bringup.matrix import matrix

    def make_cfg(spec: Any) -> Any:
        run = {'predictor': spec.predictor, 'seed': spec.seed, 'duration_s': 8.0, 'warmup_s': 2.0}
        return build_config({'run': run, 'sea': {'preset': spec.sea_state}})

    def runner(cfg: Any, runs_dir: Path, run_id: str, **_k: Any) -> dict[str, Any]:
        run_dir = _make_run(
            runs_dir / run_id,
            duration_s=cfg.run.duration_s,
            warmup_s=cfg.run.warmup_s,
            seed=cfg.run.seed,
            predictor=cfg.run.predictor,
            sea=cfg.sea.preset,
        )
        return json.loads((run_dir / 'metrics.json').read_text())

    out = tmp_path_factory.mktemp('browser') / 'cmp'
    preds, seas = ['oracle', 'persistence'], ['beaufort_4']
    records = run_matrix(
        matrix(preds, seas, [1]),
        make_cfg,
        out,
        jobs=2,
        limits=LandingLimits(),
        frames=False,
        progress=False,
        runner=runner,
    )
    assert all(r.status == 'ok' and r.report for r in records), records
    meta = {
        'created': 'test',
        'predictors': preds,
        'sea_states': seas,
        'seeds': [1],
        'duration_s': 8.0,
        'warmup_s': 2.0,
        'landing_limits': dict(LandingLimits().__dict__),
    }
    write_tables(summarise(records, preds, seas), records, out, meta)
    return out, records


def test_a_run_report_in_chromium(browser: Any, campaign: tuple[Path, list[Any]]) -> None:
    _out, records = campaign
    page = Path(records[0].report)
    facts = _page_facts(browser, page)
    _check(facts, page, min_images=5, min_tables=1)
    linked = {Path(unquote(urlparse(h).path)).name for h in facts['links'] if h.startswith('file:')}
    assert 'config.yaml' in linked and any(n.endswith('.mcap') for n in linked), linked


def test_a_compare_page_in_chromium(browser: Any, campaign: tuple[Path, list[Any]]) -> None:
    out, records = campaign
    page = out / 'compare.html'
    facts = _page_facts(browser, page)
    _check(facts, page, min_images=0, min_tables=2)
    reports = sorted(h for h in facts['links'] if h.endswith('report/index.html'))
    assert reports == sorted(Path(r.report).resolve().as_uri() for r in records), facts['links']
    # a run's report reached from the compare page opens cleanly too
    second = Path(unquote(urlparse(reports[1]).path))
    _check(_page_facts(browser, second), second, min_images=5, min_tables=1)
