"""Issue 13 in a real headless Chromium: the paper study (with a coarse [datasheet] table) run by
`explorer run`'s pipeline writes the datasheet of its recommended design; the page opens offline
with no JavaScript error and draws its four plots (Bode, steps, flow curve, leakage).

Browser set-up: tests/helpers/browser.py; the skip/fail rule: the ``chromium`` fixture of
tests/conftest.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers.browser import assert_all_drawn, probe_page

from explorer.pipeline import run_pipeline


@pytest.fixture(scope="module")
def page(tmp_path_factory, coarse_datasheet_study):
    out = tmp_path_factory.mktemp("run")
    res = run_pipeline(coarse_datasheet_study(top_k=1), out, backend="serial", report=False)
    pages = [Path(p) for k, p in res.files.items() if k.startswith("datasheet")]
    assert len(pages) == 1
    return out, pages[0]


@pytest.mark.slow
@pytest.mark.browser  # headless Chromium
def test_recommended_designs_datasheet_opens_offline_and_draws_every_plot(chromium, page, shots):  # noqa: F811
    out, html = page
    rep = probe_page(chromium, html, out)
    assert_all_drawn(rep, 4)
    summary = json.loads((html.parent / "datasheet.json").read_text())
    assert [a["amplitude_pct"] for a in summary["amplitudes"]] == [5.0, 90.0]
    assert summary["reference"]["pilot_leakage_lpm"] == 0.6
