"""The offline HTML writer: one self-contained HTML file from meshcat commands, without a meshcat server.

This is what ``meshcat.Visualizer.static_html()`` returns, built locally: the
meshcat viewer bundle (``meshcat/viewer/dist/main.min.js``, which contains
three.js) and every command (msgpack, base64) are inlined, so the file opens
offline, from disk, with no request to any network. Commands are replayed in
order and synchronously (meshcat's own export uses one ``fetch`` per command).

The page adds a legend overlay and a status element
``<pre id="powergrasp-status">`` holding JSON ``{ready, commands, frames,
errors}``, updated while the page runs (used by the browser test).

The file itself is written by :meth:`powergrasp.view.meshcat_scene.Scene.save_html`, through
:mod:`powergrasp.output` (checked first, written atomically, never replacing a file without ``overwrite``).
"""

from __future__ import annotations

import base64
import html
import json
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["static_html", "viewer_js"]


@lru_cache(maxsize=1)
def viewer_js() -> str:
    """Source of meshcat's viewer bundle (three.js included), found without importing meshcat (no zmq, no server)."""
    import importlib.util

    spec = importlib.util.find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the meshcat package is not installed: pip install 'powergrasp[viewer]'", name="meshcat")
    p = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    src = p.read_text(encoding="utf-8")
    if "</script" in src.lower():  # would end the inline script early
        src = src.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    return src


def _legend_html(legend: dict[str, Any]) -> str:
    e = html.escape
    parts = [f"<h1>{e(legend.get('title', 'powergrasp'))}</h1>"]
    rows = legend.get("contacts") or []
    if rows:
        has_sigma = any("sigma" in r for r in rows)
        has_model = any("model" in r for r in rows)
        has_torsion = any("torsion" in r for r in rows)
        head = "<tr><th></th><th>contact</th>" + ("<th>model</th>" if has_model else "")
        head += "<th>|p|</th><th>p&middot;n</th>" + ("<th>m<sub>n</sub></th>" if has_torsion else "")
        head += "<th>slip margin</th>" + ("<th>&sigma; (max, min, friction)</th>" if has_sigma else "")
        parts.append("<table>" + head + "</tr>")
        for r in rows:
            sm = "slipping" if r["slip_margin"] is None else f"{r['slip_margin']:.3f}"
            if "margin_of" in r:  # a frictionless contact: the margin to its normal-force bounds
                sm = ("outside its bounds" if r["slip_margin"] is None else sm) + " (f<sub>n</sub> bounds)"
            cells = f"<td><span class=sw style='background:{e(r['color'])}'></span></td><td>{e(r['contact'])}</td>"
            if has_model:
                cells += f"<td>{e(r.get('model', 'point'))}</td>"
            cells += f"<td>{r['magnitude']:.4g}</td><td>{r['normal_force']:.4g}</td>"
            if has_torsion:
                cells += "<td>" + (f"{r['torsion']:.4g}" if "torsion" in r else "") + "</td>"
            cells += f"<td>{sm}</td>"
            if has_sigma:
                sg = r.get("sigma")
                cells += "<td>" + (", ".join("&ndash;" if x is None else f"{x:.3g}" for x in sg) if sg else "") + "</td>"
            parts.append(f"<tr>{cells}</tr>")
        parts.append("</table>")
    cs = legend.get("color_scale")
    if cs:
        grad = ", ".join(cs["stops"])
        parts.append(
            "<div class=bar><span>slip margin 0</span><span class=grad style='background:linear-gradient(to right, "
            f"{e(grad)})'></span><span>1</span><span class=sw style='background:{e(cs['slip'])}'></span>"
            "<span>&lt; 0</span></div>"
        )
    for m in legend.get("modes") or []:
        parts.append(
            f"<div><span class=sw style='background:{e(m['color'])}'></span> uncontrollable mode {e(m['mode'])}: "
            f"{e(', '.join(m['contacts']))}</div>"
        )
    ob = legend.get("object")
    if ob:
        parts.append(f"<div><span class=sw style='background:{e(ob['color'])}'></span> object: {e(ob['text'])}</div>")
    ts = legend.get("timeseries")
    if ts:
        parts.append(_timeseries_svg(ts))
    if legend.get("scales"):
        parts.append("<div><b>scale:</b> " + e("; ".join(legend["scales"])) + "</div>")
    parts.append(
        "<details><summary>notes</summary><ul>"
        + "".join(f"<li>{e(n)}</li>" for n in legend.get("notes", []))
        + "</ul></details>"
    )
    return "\n".join(parts)


def _timeseries_svg(ts: dict[str, Any]) -> str:
    """Margin to slipping of each contact over the animation, with a cursor following the playing time."""
    e = html.escape
    Wd, Ht, pad = 300.0, 90.0, 4.0
    vals = [v for s in ts["series"] for v in s["values"] if v is not None]
    lo = min([-0.25] + vals)
    hi = 1.0

    def X(t: float) -> float:
        return pad + (Wd - 2 * pad) * (t / ts["seconds"] if ts["seconds"] > 0 else 0.0)

    def Y(v: float | None) -> float:
        v = lo if v is None else min(max(v, lo), hi)
        return pad + (Ht - 2 * pad) * (hi - v) / (hi - lo)

    lines = [
        f"<line x1='{X(0):.1f}' x2='{X(ts['seconds']):.1f}' y1='{Y(0):.1f}' y2='{Y(0):.1f}' stroke='#d00' "
        "stroke-dasharray='3,2'/>"
    ]
    for s in ts["series"]:
        pts = " ".join(f"{X(t):.1f},{Y(v):.1f}" for t, v in zip(ts["times"], s["values"]))
        lines.append(
            f"<polyline fill='none' stroke='{e(s['color'])}' stroke-width='1.5' points='{pts}'>"
            f"<title>{e(s['contact'])}</title></polyline>"
        )
    lines.append(f"<line id='pg-cursor' x1='{X(0):.1f}' x2='{X(0):.1f}' y1='0' y2='{Ht:.0f}' stroke='#000'/>")
    keys = " ".join(f"<span style='color:{e(s['color'])}'>&#9632; {e(s['contact'])}</span>" for s in ts["series"])
    return (
        f"<div>slip margin over time (t = {ts['t0']:.4g} .. {ts['t1']:.4g}; dashed: 0 = on the cone; top: 1)</div>"
        f"<svg id='pg-timeseries' width='{Wd:.0f}' height='{Ht:.0f}' data-seconds='{ts['seconds']:.6g}' "
        f"style='background:#fff;border:1px solid #999'>{''.join(lines)}</svg><div>{keys}</div>"
    )


_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font-family: sans-serif; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#powergrasp-legend {{ position: absolute; left: 8px; top: 8px; max-width: 30em; max-height: 60vh; overflow: auto;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; padding: 3px 8px; font-size: 11px; color: #111; }}
#powergrasp-legend h1 {{ font-size: 13px; margin: 4px 0; }}
#powergrasp-legend table {{ border-collapse: collapse; }}
#powergrasp-legend td, #powergrasp-legend th {{ padding: 1px 5px; text-align: right; }}
#powergrasp-legend ul {{ padding-left: 16px; margin: 4px 0; }}
#powergrasp-legend .sw {{ display: inline-block; width: 12px; height: 12px; border: 1px solid #333; vertical-align: middle; }}
#powergrasp-legend .bar {{ display: flex; align-items: center; gap: 4px; margin: 4px 0; }}
#powergrasp-legend .grad {{ display: inline-block; width: 120px; height: 12px; border: 1px solid #333; }}
#powergrasp-status {{ display: none; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<details id="powergrasp-legend" open><summary>legend</summary>
{legend}
</details>
<pre id="powergrasp-status">{{"ready": false}}</pre>
<script type="application/json" id="powergrasp-info">{info}</script>
<script>
window.__pg = {{ready: false, commands: 0, frames: 0, errors: []}};
window.addEventListener("error", function (ev) {{ window.__pg.errors.push("error: " + ev.message); }});
window.addEventListener("unhandledrejection", function (ev) {{ window.__pg.errors.push("rejection: " + ev.reason); }});
(function () {{
  var orig = console.error;
  console.error = function () {{
    window.__pg.errors.push("console.error: " + Array.prototype.map.call(arguments, String).join(" "));
    return orig.apply(console, arguments);
  }};
}})();
function __pgStatus() {{ document.getElementById("powergrasp-status").textContent = JSON.stringify(window.__pg); }}
</script>
<script>
{viewer_js}
</script>
<script>
(function () {{
  var commands = {commands};
  try {{
    var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
    window.viewer = viewer;
    for (var i = 0; i < commands.length; i++) {{
      var s = atob(commands[i]);
      var bytes = new Uint8Array(s.length);
      for (var j = 0; j < s.length; j++) bytes[j] = s.charCodeAt(j);
      viewer.handle_command_bytearray(bytes);
      window.__pg.commands += 1;
    }}
    window.__pg.ready = true;
  }} catch (e) {{
    window.__pg.errors.push("exception: " + (e && e.stack ? e.stack : e));
  }}
  var svg = document.getElementById("pg-timeseries"), cursor = document.getElementById("pg-cursor");
  function tick() {{
    window.__pg.frames += 1;
    if (svg && cursor && window.viewer && window.viewer.animator) {{
      var secs = parseFloat(svg.getAttribute("data-seconds")) || 1;
      var x = 4 + (svg.width.baseVal.value - 8) * Math.min(1, Math.max(0, window.viewer.animator.time / secs));
      cursor.setAttribute("x1", x); cursor.setAttribute("x2", x);
    }}
    __pgStatus();
    if (window.__pg.frames < 1000000) requestAnimationFrame(tick);
  }}
  requestAnimationFrame(tick);
  __pgStatus();
}})();
</script>
</body>
</html>
"""


def static_html(packed_commands: list[bytes], legend: dict[str, Any], info: dict[str, Any], title: str = "powergrasp") -> str:
    """The HTML document replaying ``packed_commands`` (msgpack bytes) in meshcat's viewer."""
    cmds = json.dumps([base64.b64encode(c).decode("ascii") for c in packed_commands])
    info_json = json.dumps(info, default=float).replace("</", "<\\/")
    return _TEMPLATE.format(
        title=html.escape(title),
        legend=_legend_html(legend),
        info=info_json,
        viewer_js=viewer_js(),
        commands=cmds,
    )
