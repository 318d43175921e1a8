"""A self-contained ``report.html``: figures (base64 PNG), metrics, targets, scenario.

The page has no external asset (no script, font, stylesheet or image URL): it reads the
same offline as online. It shows, in order: the run's identity (coopdiag version, seed,
scenario name, wall time of each run), the paper's targets with pass/fail, the metrics
(whole-run values and per robot), the figures with captions, and the scenario TOML.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Mapping, Sequence
from typing import Any

from coopdiag.io.metrics import DEMO_KEY_SOURCE, DEMO_RUNS
from coopdiag.report.targets import PAPER_TARGETS, Target, TargetCheck, evaluate_targets

__all__ = ["bound_text", "format_value", "render_report"]

_CSS = """
:root { color-scheme: light; }
* { box-sizing: border-box; }
body { margin: 0; background: #f4f5f7; color: #1d2330;
       font: 16px/1.5 "DejaVu Sans", "Liberation Sans", Arial, Helvetica, sans-serif; }
main { max-width: 1080px; margin: 0 auto; padding: 24px 32px 48px; background: #fff;
       min-height: 100vh; box-shadow: 0 0 0 1px #e1e4ea; }
h1 { font-size: 28px; margin: 8px 0 4px; }
h2 { font-size: 21px; margin: 36px 0 10px; padding-bottom: 4px; border-bottom: 2px solid #d6dae3; }
h3 { font-size: 17px; margin: 20px 0 8px; }
p.meta { color: #4a5366; margin: 0 0 4px; }
code, pre { font-family: "DejaVu Sans Mono", "Liberation Mono", Consolas, monospace; }
table { border-collapse: collapse; width: 100%; margin: 8px 0 16px; font-size: 15px; }
th, td { border: 1px solid #d6dae3; padding: 6px 10px; text-align: left; vertical-align: top; }
th { background: #eef0f4; font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.run { white-space: nowrap; }
tr:nth-child(even) td { background: #fafbfc; }
.pass { color: #0b6b2f; font-weight: 700; }
.fail { color: #b3141b; font-weight: 700; }
.na { color: #6b7385; }
.summary { display: inline-block; padding: 6px 14px; border-radius: 6px; font-weight: 600;
           margin: 4px 0 8px; }
.summary.ok { background: #e3f5e9; color: #0b6b2f; }
.summary.bad { background: #fde8e8; color: #b3141b; }
figure { margin: 18px 0 30px; }
figure img { display: block; width: 100%; max-width: 920px; height: auto;
             border: 1px solid #e1e4ea; }
figcaption { color: #343c4d; margin-top: 6px; max-width: 920px; }
figcaption b { color: #1d2330; }
pre.toml { background: #f6f7f9; border: 1px solid #d6dae3; padding: 12px 14px; overflow-x: auto;
           font-size: 13.5px; line-height: 1.45; white-space: pre; }
nav { margin: 12px 0 0; padding: 10px 14px; background: #f6f7f9; border: 1px solid #e1e4ea;
      border-radius: 6px; }
nav a { color: #1f4fb5; }
.figtoc { margin-top: 4px; font-size: 15px; color: #4a5366; }
details summary { cursor: pointer; font-weight: 600; margin: 6px 0; }
.note { color: #4a5366; font-size: 14.5px; }
"""


def format_value(v: Any) -> str:
    """Format a metric value for the report.

    Parameters
    ----------
    v : Any
        ``None`` (JSON null), bool, int, float or str.

    Returns
    -------
    str
        ``"null"`` for None, ``"true"``/``"false"``, integers as is, floats with 4
        significant digits.
    """
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _e(s: object) -> str:
    return html.escape(str(s), quote=True)


def bound_text(t: Target) -> str:
    if t.op == "is":
        return "true" if t.bound else "false"
    if t.op == "==":
        return f"= {format_value(t.bound)}"
    if t.op == "info":
        return t.bound if isinstance(t.bound, str) else f"≈ {format_value(t.bound)}"
    return f"≤ {format_value(t.bound)}"


def _targets_html(checks: Sequence[TargetCheck], demo: bool) -> str:
    rows = []
    for c in checks:
        if c.passed is None:
            verdict = '<span class="na">info</span>' if c.target.op == "info" else (
                '<span class="na">n/a</span>')
        elif c.passed:
            verdict = '<span class="pass">PASS</span>'
        else:
            verdict = '<span class="fail">FAIL</span>'
        src = c.target.source if demo else "this run"
        rows.append(
            f"<tr><td>{_e(c.target.description)}</td><td><code>{_e(c.target.key)}</code></td>"
            f"<td class=\"run\">{_e(src)}</td><td class=\"num\">{_e(format_value(c.value))}</td>"
            f"<td class=\"num\">{_e(bound_text(c.target))}</td><td>{_e(c.target.unit)}</td>"
            f"<td>{verdict}</td></tr>"
        )
    gated = [c for c in checks if c.target.op != "info"]
    n_pass = sum(1 for c in gated if c.passed)
    n_na = sum(1 for c in gated if c.passed is None)
    cls = "ok" if gated and n_pass == len(gated) else "bad"
    na = f"; {n_na} not checkable (metric null)" if n_na else ""
    head = f'<div class="summary {cls}">{n_pass} of {len(gated)} targets met{na}</div>'
    return (
        head
        + "<table><thead><tr><th>target (paper)</th><th>metric</th><th>run</th>"
        "<th>measured</th><th>target</th><th>unit</th><th>result</th></tr></thead><tbody>"
        + "".join(rows)
        + "</tbody></table>"
    )


_FAULT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("robot", "robot"), ("actuator", "actuator"), ("kind", "kind"), ("start", "onset (s)"),
    ("detected", "detected"), ("detection_delay_s", "delay (s)"),
    ("isolated_actuators", "isolated"), ("isolated_correctly", "correct"),
    ("size_estimate", "size estimate"), ("settle_5pct_s", "5 % settling (s)"),
)


def _cell(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return ", ".join(f"{k} {format_value(x)}" for k, x in v.items())
    return format_value(v)


def _ungraded(targets: Sequence[Target]) -> dict[int, str]:
    """Faults the targets do not grade (an ``info`` row on ``faults[i].start``): why."""
    out: dict[int, str] = {}
    for t in targets:
        m = re.fullmatch(r"faults\[(\d+)\]\.start", t.key)
        if m is not None and t.op == "info":
            out[int(m.group(1))] = t.description.split(": ", 1)[-1]
    return out


def _faults_html(faults: Sequence[Mapping[str, Any]], targets: Sequence[Target] = ()) -> str:
    if not faults:
        return ""
    why = _ungraded(targets)
    head = "".join(f"<th>{_e(t)}</th>" for _, t in _FAULT_COLUMNS)
    if why:
        head += "<th>note</th>"
    rows = "".join(
        "<tr>" + "".join(f'<td class="num">{_e(_cell(f.get(k)))}</td>' for k, _ in _FAULT_COLUMNS)
        + (f"<td>{_e(why.get(i, ''))}</td>" if why else "")
        + "</tr>"
        for i, f in enumerate(faults)
    )
    return (
        "<h3>Faults</h3><table><thead><tr>" + head + "</tr></thead><tbody>" + rows
        + '</tbody></table><p class="note">One row per fault of the scenario: a detection '
        "is an alarm rising after the onset; the isolated actuators are those whose own "
        "alarm rose (a ramp's size is its slope and final value). A fault the run cannot "
        "grade (never injected, or too close to the end for an alarm) says so in "
        '"note".</p>'
    )


def _metrics_html(
    metrics: Mapping[str, Any], runs: Sequence[str], targets: Sequence[Target] = ()
) -> str:
    keys = [k for k in metrics if k not in ("per_robot", "faults", "warnings")
            and k not in DEMO_RUNS]
    parts = []
    if runs:
        head = "".join(f"<th>{_e(r)}</th>" for r in runs)
        parts.append(
            "<table><thead><tr><th>metric</th><th>reported</th><th>from</th>"
            f"{head}</tr></thead><tbody>"
        )
        for k in keys:
            src = DEMO_KEY_SOURCE.get(k, "faulty")
            cells = "".join(
                f'<td class="num">{_e(format_value(metrics[r].get(k)))}</td>' for r in runs
            )
            parts.append(
                f"<tr><td><code>{_e(k)}</code></td>"
                f'<td class="num"><b>{_e(format_value(metrics.get(k)))}</b></td>'
                f"<td>{_e(src)}</td>{cells}</tr>"
            )
        parts.append("</tbody></table>")
        parts.append(
            '<p class="note">"reported" is the top-level value of <code>metrics.json</code>, '
            'taken from the run in "from" (docs/outputs.md); the other columns are each run\'s own '
            "value (errors are maxima over robots; fault keys refer to the faulty robot).</p>"
        )
    else:
        parts.append("<table><thead><tr><th>metric</th><th>value</th></tr></thead><tbody>")
        for k in keys:
            parts.append(
                f"<tr><td><code>{_e(k)}</code></td>"
                f'<td class="num">{_e(format_value(metrics.get(k)))}</td></tr>'
            )
        parts.append("</tbody></table>")
    parts.append(_faults_html(metrics.get("faults") or [], targets))
    sets = [(r, metrics[r]) for r in runs] if runs else [("", metrics)]
    for label, m in sets:
        pr = m.get("per_robot") or {}
        if not pr:
            continue
        n = max((len(v) for v in pr.values()), default=0)
        head = "".join(f"<th>r{i}</th>" for i in range(n))
        title = f"Per robot, {label} run" if label else "Per robot"
        rows = "".join(
            f"<tr><td><code>{_e(k)}</code></td>"
            + "".join(f'<td class="num">{_e(format_value(x))}</td>' for x in v)
            + "</tr>"
            for k, v in pr.items()
        )
        parts.append(
            f"<details><summary>{_e(title)}</summary><table><thead><tr><th>metric</th>"
            f"{head}</tr></thead><tbody>{rows}</tbody></table></details>"
        )
    return "".join(parts)


def render_report(
    *,
    title: str,
    metrics: Mapping[str, Any],
    figures: Sequence[tuple[str, str, str, bytes]],
    scenario_toml: str,
    seed: int | None,
    version: str,
    wall_times: Mapping[str, float] | None = None,
    targets: tuple[Target, ...] = PAPER_TARGETS,
    notes: Sequence[str] = (),
    config_title: str = "Scenario",
    config_note: str | None = None,
) -> str:
    """Return the HTML text of a self-contained report.

    Parameters
    ----------
    title : str
        Page title (e.g. "coopdiag demo: paper scenario").
    metrics : mapping
        The ``metrics.json`` object (validated JSON data; demo sets under ``nominal``,
        ``faulty``, ``faulty_ftc`` are shown side by side).
    figures : sequence of (name, title, caption, png_bytes)
        Figures in display order; embedded as base64 ``data:`` URIs.
    scenario_toml : str
        The scenario the run used, as TOML text (a team file for a log).
    seed : int or None
        The run's seed (None: not shown, e.g. for a recorded log).
    version : str
        coopdiag version.
    wall_times : mapping of str to float, optional
        Wall time of each run (s).
    targets : tuple of Target
        The targets to check (default the paper's).
    notes : sequence of str
        Extra paragraphs (plain text) shown under the targets.
    config_title : str
        Heading of the configuration section ("Scenario"; "Team file" for a log).
    config_note : str, optional
        The sentence under that heading (default: the scenario's, with the seed).

    Returns
    -------
    str
        The HTML document (UTF-8, no external references).
    """
    runs = [r for r in DEMO_RUNS if isinstance(metrics.get(r), Mapping)]
    demo = bool(runs)
    checks = evaluate_targets(metrics, targets)
    toc = " · ".join(
        f'<a href="#fig-{_e(name)}">{_e(ftitle)}</a>' for name, ftitle, _, _ in figures
    )
    figs = []
    for i, (name, ftitle, caption, png) in enumerate(figures, start=1):
        b64 = base64.b64encode(png).decode("ascii")
        figs.append(
            f'<figure id="fig-{_e(name)}"><img alt="{_e(ftitle)}" '
            f'src="data:image/png;base64,{b64}">'
            f"<figcaption><b>Figure {i}. {_e(ftitle)}.</b> {_e(caption)} "
            f"(file <code>{_e(name)}.png</code>)</figcaption></figure>"
        )
    wt = ""
    if wall_times:
        wt = (
            '<p class="meta">Wall time: '
            + ", ".join(f"{_e(k or 'run')} {v:.2f} s" for k, v in wall_times.items())
            + "</p>"
        )
    note_html = "".join(f'<p class="note">{_e(n)}</p>' for n in notes)
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>"
        f"<h1>{_e(title)}</h1>"
        f'<p class="meta">coopdiag {_e(version)}'
        + (f" · seed {_e(seed)}" if seed is not None else "")
        + (" · runs: " + ", ".join(_e(r) for r in runs) if demo else "")
        + "</p>"
        + wt
        + '<nav><a href="#targets">Targets</a> · <a href="#metrics">Metrics</a> · '
        '<a href="#figures">Figures</a> · '
        f'<a href="#scenario">{_e(config_title)}</a>'
        + (f'<div class="figtoc">Figures: {toc}</div>' if figures else "")
        + "</nav>"
        '<h2 id="targets">Targets</h2>'
        + (_targets_html(checks, demo) if targets else
           '<p class="meta">No targets: nothing to compare against.</p>')
        + note_html
        + '<h2 id="metrics">Metrics</h2>'
        + _metrics_html(metrics, runs, targets)
        + '<h2 id="figures">Figures</h2>'
        + "".join(figs)
        + f'<h2 id="scenario">{_e(config_title)}</h2>'
        + (f'<p class="meta">{_e(config_note)}</p>' if config_note is not None else
           f'<p class="meta">The scenario file of this run (seed {_e(seed)}); '
           "<code>coopdiag run</code> accepts it as is.</p>")
        + f'<pre class="toml">{_e(scenario_toml)}</pre>'
        "</main></body></html>\n"
    )
