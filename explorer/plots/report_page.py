"""Self-contained HTML pages: the study report (``report.html``) and the maps alone (``maps.html``).

Each page works offline: plotly.js is embedded once, packed, and every figure is a ``<div>``
drawn by it (no CDN, no other file; :mod:`explorer.plots.page`). Pages are written atomically (a temporary file in
the same directory, then a rename), so a reader sees the old page or the complete new one.
"""

from __future__ import annotations

import html
import logging
from pathlib import Path

import plotly.graph_objects as go
import plotly.io as pio

from explorer.analysis.survey.diagnosis import no_feasible_diagnosis
from explorer.core.columns import DESIGN_CORE_COLUMNS
from explorer.core.errors import ExplorerError
from explorer.core.io import write_bytes_atomic, write_text_atomic
from explorer.plots.maps import feasibility_map, paper_maps
from explorer.plots.page import figure_block, page_html
from explorer.plots.pareto import pareto_figure

__all__ = [
    "write_report",
    "write_maps",
    "map_figures",
    "render_page",
    "figure_div",
    "write_pngs",
    "RANKED_COLUMNS",
    "ranked_view",
    "key_columns",
    "KaleidoUnavailable",
]

#: columns of the ranked table in the report (those present)
RANKED_COLUMNS = [
    "robust_order",
    "rank",
    "full_model",
    "yield",
    "pareto_rank",
    *DESIGN_CORE_COLUMNS,
    "p_l_bar",
    "p_r_bar",
]

#: a wide table shows at most this many columns; the others are in a collapsible part (and the CSV)
MAX_KEY_COLUMNS = 15

#: the columns a wide table shows first, those present, in this order (then its own first ones)
KEY_COLUMNS = [
    "recommended",
    "robust_order",
    "rank",
    "source",
    "name",
    "bender",
    "A_r0_mm2",
    "d_mm",
    "x0_mm",
    "confirmed_status",
    "full_model",
    "yield",
    "n_met",
    "n_requirements",
    "failed_requirements",
    "tuning",
    "robust_status",
    "qvr_max_lpm",
    "stroke_margin_um",
    "q_null_lpm",
]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1250px;
       padding: 0 20px 40px; color: #1a1a1a; }
h1 { font-size: 1.6em; margin-top: 0.8em; } h2 { border-bottom: 1px solid #ddd; padding-bottom: 4px; }
nav a { margin-right: 14px; } .meta { color: #555; }
table.data { border-collapse: collapse; font-size: 0.85em; margin: 8px 0 18px; }
table.data th, table.data td { border: 1px solid #ddd; padding: 3px 7px; text-align: right; }
table.data th { background: #f3f3f3; } table.data td:first-child, table.data th:first-child { text-align: left; }
/* one line a row: a long text cell is cut (the CSV has it whole), never a row taller than its content */
table.data td, table.data th { white-space: nowrap; max-width: 24em; overflow: hidden; text-overflow: ellipsis; }
.scroll { overflow-x: auto; } .figure { margin: 10px 0 28px; } .note { color: #555; font-size: 0.9em; }
.answer { border: 1px solid #ccc; border-radius: 6px; padding: 4px 14px; margin: 8px 0; background: #fafafa; }
.answer .status { font-size: 1.25em; margin: 6px 0; } .status-ok { color: #1a7f37; } .status-no { color: #b42318; }
.answer .checks { margin: 4px 0; padding-left: 20px; } .answer .checks li { display: inline-block; margin-right: 18px; }
.answer .warn { border-left: 4px solid #d62728; padding-left: 8px; } details > summary { cursor: pointer; color: #333; }
"""


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in str(text).lower()).strip("-") or "section"


def figure_div(fig: go.Figure, div_id: str) -> str:
    """A figure as an HTML ``<div>`` and its packed JSON, drawn by the page's loader (without
    plotly.js; :func:`explorer.plots.page.figure_block`)."""
    return figure_block(fig, div_id)


def _html_table(frame) -> str:
    table = frame.to_html(
        index=False, classes="data", border=0, na_rep="–", escape=True, float_format=lambda v: f"{v:.4g}"
    )
    return f'<div class="scroll">{table}</div>'


def key_columns(columns, limit: int = MAX_KEY_COLUMNS) -> list:
    """At most ``limit`` columns of a table to show: those of :data:`KEY_COLUMNS` it has, then its
    own first ones."""
    cols = list(columns)
    key = [c for c in KEY_COLUMNS if c in cols][:limit]
    key += [c for c in cols if c not in key][: limit - len(key)]
    return [c for c in cols if c in key]


def _table_html(frame, *, max_rows: int | None = None) -> str:
    """A pandas table as an HTML table (numbers to 4 significant digits): at most
    :data:`MAX_KEY_COLUMNS` columns, the others in a collapsible part (all are in the CSV)."""
    if max_rows is not None:
        frame = frame.head(max_rows)
    if len(frame.columns) <= MAX_KEY_COLUMNS:
        return _html_table(frame)
    key = key_columns(frame.columns)
    ids = [c for c in ("rank", "name", "bender") if c in frame.columns]
    rest = ids + [c for c in frame.columns if c not in key]
    return (
        _html_table(frame[key])
        + f"<details><summary>the other {len(frame.columns) - len(key)} columns</summary>"
        + _html_table(frame[rest])
        + "</details>"
    )


def ranked_view(result, confirmed=None):
    """The ranked table as the report shows it: the robust ranking's order when the run made
    one (``robust_order`` 1 is its first; then the other rows in sweep order), with each
    design's full-model status (``full_model``: pass / fail / ... / not confirmed)."""
    ranked = result.ranked
    # the robust stage's rank of each design (the yield ranking), when the run made one
    robust = ranked["robust_rank"] if "robust_rank" in ranked.columns else None
    if robust is not None and robust.notna().any():
        view = ranked.copy()
        view.insert(0, "robust_order", robust.to_numpy())
        view = view.sort_values("robust_order", kind="stable", na_position="last")
        view["robust_order"] = view["robust_order"].astype("Int64")
    else:
        view = ranked
    if confirmed is not None and len(confirmed) and "confirmed_status" in confirmed.columns:
        sweep = confirmed[confirmed["source"] == "sweep"] if "source" in confirmed.columns else confirmed
        status = dict(zip(sweep["rank"], sweep["confirmed_status"]))
        view = view.copy()
        view["full_model"] = [status.get(r, "not confirmed") for r in view["rank"]]
    return view[[c for c in RANKED_COLUMNS if c in view.columns]]


def render_page(title: str, blocks: list, *, subtitle: str = "") -> str:
    """A whole HTML page: ``blocks``, then plotly.js once (packed) and the loader that draws them.

    ``blocks`` is a list of ``(heading, html)`` pairs, or of ``(heading, plotly Figure)`` pairs;
    each heading becomes a section with an anchor in the page's navigation bar.
    """
    nav, body = [], []
    n_fig = 0
    seen = set()
    for heading, content in blocks:
        anchor = _slug(heading)
        while anchor in seen:
            anchor += "-x"
        seen.add(anchor)
        nav.append(f'<a href="#{anchor}">{html.escape(heading)}</a>')
        if isinstance(content, go.Figure):
            n_fig += 1
            inner = f'<div class="figure">{figure_div(content, f"fig-{anchor}")}</div>'
        else:
            inner = content
        body.append(f'<section id="{anchor}">\n<h2>{html.escape(heading)}</h2>\n{inner}\n</section>')
    head = f"<h1>{html.escape(title)}</h1>\n" + (f'<p class="meta">{subtitle}</p>\n' if subtitle else "")
    # plotly.js once for every figure of the page, packed, and the loader that draws the figures in
    # order (explorer.plots.page: works offline, the first plot shows while the others draw)
    # the contents folded: the first screen is the first section (the report's answer), not a list
    toc = f"<nav><details><summary>Contents ({len(nav)} sections)</summary>{' '.join(nav)}</details></nav>\n"
    return page_html(title, head + toc + "\n".join(body), css=_CSS)


def _write(path: Path, text: str) -> Path:
    write_text_atomic(path, text)
    return path


def _summary_html(result) -> str:
    """Study summary: source, hash, design space, counts of points and of each violation."""
    study = result.study
    s = result.summary()
    ds = study.design_space
    rows = [
        ("study", study.name),
        ("description", study.info.description),
        ("source", study.source),
        ("content hash", study.content_hash()[:12]),
        (
            "A_r0 range",
            f"{ds.A_r0.min * 1e6:.4g}–{ds.A_r0.max * 1e6:.4g} mm², {len(ds.A_r0.values())} values",
        ),
        ("d range", f"{ds.d.min * 1e3:.4g}–{ds.d.max * 1e3:.4g} mm, {len(ds.d.values())} values"),
        ("x0", ds.x0 if isinstance(ds.x0, str) else f"{len(ds.x0.values())} values"),
        ("fail-safe constraint (34)", "yes" if study.fail_safe else "no"),
        ("benders", ", ".join(study.benders.names)),
        ("design points", f"{s['points']}"),
        ("feasible", f"{s['feasible']}"),
        ("Pareto front (ranked rows)", f"{s['pareto_front']}"),
    ]
    rows += [(f"violating {k}", f"{v}") for k, v in s["violations"].items()]
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
    return f'<table class="data">{cells}</table>'


def _figure_items(figures) -> list:
    """(title, Figure) pairs from a mapping, a sequence of figures or of (title, figure) pairs."""
    if isinstance(figures, dict):
        items = list(figures.items())
    else:
        items = []
        for i, f in enumerate(figures or ()):
            if isinstance(f, tuple):
                items.append((str(f[0]), f[1]))
            else:
                t = f.layout.title.text if f.layout.title and f.layout.title.text else f"transient {i + 1}"
                items.append((t, f))
    for title, f in items:
        if not isinstance(f, go.Figure):
            raise TypeError(f"transient figure {title!r} is a {type(f).__name__}, not a plotly Figure")
    return items


_MAP_TITLES = {
    "x_max": "x_max vs A_r0",
    "meter_ratio": "Area ratio vs d",
    "flow_force": "Flow force vs d",
    "qvr_max": "(q_v,r)max vs A_r0",
    "pressures": "p_l, p_r vs A_r0",
}


def map_figures(study, result=None, *, pareto=None, recommended=None) -> dict:
    """Every figure of the report that needs no simulation, by section heading: the paper's five
    maps, the feasibility map and (with a result, or an optimiser's ``pareto`` table) the Pareto
    plot. ``explorer maps`` writes these (and ``--png`` each as a PNG); ``recommended``: a run's
    recommended design, the feasibility map's star."""
    figs = {f"Map: {_MAP_TITLES.get(k, k)}": f for k, f in paper_maps(study).items()}
    figs["Feasibility map"] = feasibility_map(study, result, recommended=recommended)
    if result is not None or pareto is not None:
        figs["Pareto plot"] = pareto_figure(result, pareto=pareto)
    return figs


def _map_blocks(study, result=None, recommended=None) -> list:
    return list(map_figures(study, result, recommended=recommended).items())


def write_report(
    out_dir,
    result,
    *,
    confirmed=None,
    transient_figures=(),
    pareto=None,
    extra_tables=None,
    extra_blocks=(),
    first_blocks=(),
    recommended=None,
    references=None,
) -> Path:
    """Write ``out_dir/report.html``: summary, ranked and confirmed tables, maps, transients.

    Parameters
    ----------
    out_dir : directory (created if needed)
    result : explorer.api.StudyResult
    confirmed : pandas.DataFrame, optional — the designs confirmed with the full model
    transient_figures : plotly Figures (a sequence, ``(title, fig)`` pairs or a title -> fig dict)
    pareto : pandas.DataFrame, optional — an optimiser's front (columns of
        :data:`explorer.plots.pareto.PARETO_COLUMNS`); else the sweep's front is plotted
    extra_tables : mapping title -> pandas.DataFrame, optional
        (after the confirmed designs)
    extra_blocks : sequence of ``(heading, html text or plotly Figure)``, optional
        further sections, after the transients (a feature's own section of the report)
    first_blocks : sequence of ``(heading, html text or plotly Figure)``, optional
        sections before the summary (the recommendation)
    recommended, references : optional
        the run's recommended design (a mapping with ``A_r0_mm2, d_mm, bender``) and its reference
        designs (rows with ``name``): the feasibility map marks them

    Returns
    -------
    Path of the report. The page is self-contained (plotly.js embedded once) and works offline.
    """
    study = result.study
    top_k = study.ranking.top_k
    ranked = ranked_view(result, confirmed)
    blocks = [*((str(h), c) for h, c in first_blocks)]
    if len(ranked):
        robust = "robust_order" in ranked.columns
        blocks.append(
            (
                f"Ranked designs ({'the robust ranking, ' if robust else ''}top {min(top_k, len(ranked))} "
                f"of {len(ranked)})",
                _table_html(ranked, max_rows=top_k)
                + (
                    '<p class="note">The robust ranking: the designs whose yield under [tolerances] meets '
                    "min_yield, by Pareto layer on nominal pilot flow and 5th-percentile stroke margin; rank "
                    "is the sweep's nominal rank; full_model: the confirmation's verdict.</p>"
                    if robust
                    else ""
                ),
            )
        )
    else:
        # no ranking is claimed: why the design space holds no feasible design
        blocks.append(("No feasible design", f"<p>{html.escape(no_feasible_diagnosis(result))}.</p>"))
    blocks.append(("Summary", _summary_html(result)))
    if confirmed is not None:
        blocks.append(("Confirmed designs (full model)", _table_html(confirmed)))
    for title, table in (extra_tables or {}).items():
        blocks.append((str(title), _table_html(table)))
    blocks += [(f"Map: {_MAP_TITLES.get(k, k)}", f) for k, f in paper_maps(study).items()]
    blocks.append(
        ("Feasibility map", feasibility_map(study, result, recommended=recommended, references=references))
    )
    blocks.append(("Pareto plot", pareto_figure(result, pareto=pareto)))
    for title, fig in _figure_items(transient_figures):
        blocks.append((f"Transient: {title}", fig))
    blocks += [(str(heading), content) for heading, content in extra_blocks]
    subtitle = html.escape(
        f"Piezo pilot-stage design explorer — study {study.name!r} ({study.source}); "
        "simplified model and constraints of Tamburrano et al., Energies 2020, 13, 2267"
    )
    page = render_page(f"Study report: {study.name}", blocks, subtitle=subtitle)
    return _write(Path(out_dir) / "report.html", page)


def write_maps(study, out_dir, result=None, recommended=None) -> list:
    """Write ``out_dir/maps.html``: the paper maps and the feasibility map of ``study`` (with a
    result: its top-k designs marked, its best design highlighted, and the Pareto plot).

    Returns the list of paths written (``[out_dir/maps.html]``).
    """
    subtitle = html.escape(
        f"Design maps of study {study.name!r} ({study.source}), simplified model of "
        "Tamburrano et al., Energies 2020, 13, 2267, Section 4"
    )
    blocks = _map_blocks(study, result, recommended)
    page = render_page(f"Design maps: {study.name}", blocks, subtitle=subtitle)
    return [_write(Path(out_dir) / "maps.html", page)]


class KaleidoUnavailable(ExplorerError, RuntimeError):
    """Static image export needs the optional ``kaleido`` package and a Chrome/Chromium (the
    command line reports it as one line)."""


def write_pngs(figures: dict, out_dir, *, width: int = 1100, height: int = 520, scale: float = 1.0) -> list:
    """Static PNGs of ``figures`` (name -> Figure) through kaleido, written atomically with the
    usual file mode (0644 under the common umask 022, not mkstemp's 0600).

    kaleido is optional (``pip install kaleido``; it drives a local Chrome/Chromium). Raises
    :class:`KaleidoUnavailable` with how to install it when it is missing or cannot start.
    """
    try:
        import kaleido  # noqa: F401  (deferred: optional, and it starts a browser driver)
    except ImportError:
        raise KaleidoUnavailable(
            "static PNG export needs kaleido: pip install kaleido (and Chromium: apt-get install -y chromium)"
        ) from None
    # choreographer (kaleido's browser driver) logs a traceback for a harmless garbled message
    # when Chromium shuts down; the images are complete, so keep it off the user's terminal
    logging.getLogger("choreographer").setLevel(logging.CRITICAL)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures.items():
        path = out / f"{_slug(name)}.png"
        try:
            data = pio.to_image(fig, format="png", width=width, height=height, scale=scale)
        except Exception as exc:  # kaleido reports a missing browser with its own error types
            raise KaleidoUnavailable(f"kaleido could not export {name!r}: {exc}") from exc
        write_bytes_atomic(path, data)
        paths.append(path)
    return paths
