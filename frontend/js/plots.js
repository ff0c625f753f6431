// Plotly figure builders: the convergence chart and the Tune tab's Figs. 4-7 layout. Every
// chart sizes itself to its card (observeChart) and takes its colours from the theme.
import { chartColors } from "./theme.js";

export const PLOT_CONFIG = { responsive: true, displaylogo: false, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

const FONT_FAMILY = "system-ui, -apple-system, Segoe UI, Roboto, sans-serif";

/** Font and background of the current theme, for every layout. */
export function themed() {
  const c = chartColors();
  return { font: { family: FONT_FAMILY, size: 12, color: c.ink }, paper_bgcolor: c.paper, plot_bgcolor: c.paper };
}

/** Axis colours of the current theme. */
export function axisColors() {
  const c = chartColors();
  return { gridcolor: c.grid, zerolinecolor: c.zero, linecolor: c.grid };
}

const observed = new WeakSet();
/** Resize a chart whenever its container changes size (Plotly's own `responsive` follows the
 * window only): a card that grows or shrinks takes its chart with it. */
export function observeChart(el) {
  if (observed.has(el) || !window.ResizeObserver) return;
  observed.add(el);
  let pending = false;
  new ResizeObserver(() => {
    if (pending || !el.data || el.offsetParent === null) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; window.Plotly.Plots.resize(el); });
  }).observe(el);
}

/** The dtick of an iteration axis: whole iterations, never fractional ticks. */
export function iterationTick(maxIteration) {
  if (!(maxIteration > 0)) return {};
  const raw = maxIteration / 8;
  const pow = 10 ** Math.floor(Math.log10(Math.max(raw, 1)));
  const step = [1, 2, 5, 10].map((m) => m * pow).find((s) => s >= raw) || 10 * pow;
  return { dtick: Math.max(1, step), tick0: 0 };
}

export function convergenceLayout(extra = {}, empty = false, maxIteration = 0) {
  const axes = axisColors();
  const layout = {
    ...themed(),
    margin: { l: 64, r: 16, t: 10, b: 44 },
    xaxis: { title: { text: "iteration" }, zeroline: false, rangemode: "tozero", tickformat: "d", ...iterationTick(maxIteration), ...axes },
    yaxis: { title: { text: "best RMSE [rad]" }, type: "log", exponentformat: "power", ...axes },
    // inside the plot area, top right (the curves fall from the top left): never below the card
    legend: { x: 1, xanchor: "right", y: 1, yanchor: "top", bgcolor: "rgba(128,128,128,0.12)", font: { size: 11 } },
    showlegend: true,
    uirevision: "conv",
    ...extra,
  };
  if (empty) { // no axes without data: the page says what to do instead
    layout.xaxis = { ...layout.xaxis, visible: false };
    layout.yaxis = { ...layout.yaxis, visible: false };
  }
  return layout;
}

// Columns: the three axes; rows: outputs vs references, tracking errors, control signals.
const AXES = [
  { key: "eps", title: "Roll ε", control: "v1", controlLabel: "v1 [N]" },
  { key: "psi", title: "Yaw ψ", control: "v2", controlLabel: "v2 [N]" },
  { key: "theta", title: "Pitch θ", control: "u2", controlLabel: "u2 [N]" },
];
const ROWS = 3;

// Source styles: differ in dash and width, not only colour.
export const SOURCE_STYLES = {
  a: { color: "#0072B2", dash: "solid", width: 2, label: "Fuzzy (current)" },
  pid: { color: "#D55E00", dash: "dash", width: 1.8, label: "PID baseline" },
  b: { color: "#009E73", dash: "dashdot", width: 1.8, label: "Comparison B" },
  ref: { color: "#444", dash: "dot", width: 1.5, label: "Reference" },
};

/** The reference line: dark grey on the light theme, light grey on the dark one. */
function refColor() {
  return document.documentElement.dataset.theme === "dark" ? "#b8c0cc" : SOURCE_STYLES.ref.color;
}

function axisName(row, col) {
  const n = row * 3 + col + 1;
  return n === 1 ? "" : String(n);
}

/**
 * @param {Array<{key: string, result: object, label?: string}>} sources  key in SOURCE_STYLES
 */
export function tuneFigure(sources) {
  const traces = [];
  const main = sources[0]?.result;
  const addSeries = (src, row, col, seriesName, showLegend) => {
    const style = SOURCE_STYLES[src.key];
    const r = src.result;
    const n = axisName(row, col);
    traces.push({
      type: "scatter", mode: "lines", x: r.time, y: r.series[seriesName] || [],
      xaxis: `x${n}`, yaxis: `y${n}`,
      name: src.label || style.label, legendgroup: src.key, showlegend: showLegend,
      line: { color: style.color, dash: style.dash, width: style.width },
      hovertemplate: `${seriesName} %{y:.4g} at t=%{x:.2f} s<extra>${src.label || style.label}</extra>`,
    });
  };
  if (main) {
    AXES.forEach((ax, col) => {
      const n = axisName(0, col);
      traces.push({
        type: "scatter", mode: "lines", x: main.time, y: main.series[`${ax.key}_d`] || [],
        xaxis: `x${n}`, yaxis: `y${n}`, name: SOURCE_STYLES.ref.label, legendgroup: "ref",
        showlegend: col === 0,
        line: { color: refColor(), dash: SOURCE_STYLES.ref.dash, width: SOURCE_STYLES.ref.width },
        hovertemplate: `${ax.key}_d %{y:.4g} at t=%{x:.2f} s<extra>reference</extra>`,
      });
    });
  }
  sources.forEach((src) => {
    AXES.forEach((ax, col) => {
      addSeries(src, 0, col, ax.key, col === 0);
      addSeries(src, 1, col, `e_${ax.key}`, false);
      addSeries(src, 2, col, ax.control, false);
    });
  });

  const axes = axisColors();
  const layout = {
    ...themed(),
    grid: { rows: ROWS, columns: 3, pattern: "independent", xgap: 0.2, ygap: 0.16 },
    margin: { l: 58, r: 12, t: 26, b: 40 },
    // The legend is HTML (the metrics table), which keeps Plotly.react fast.
    showlegend: false,
    uirevision: "tune",
    annotations: [],
    hovermode: "closest",
  };
  const rowTitles = (ax) => [`${ax.key === "eps" ? "ε" : ax.key === "theta" ? "θ" : "ψ"} [rad]`,
    `e_${ax.key === "eps" ? "ε" : ax.key === "theta" ? "θ" : "ψ"} [rad]`, ax.controlLabel];
  AXES.forEach((ax, col) => {
    const titles = rowTitles(ax);
    for (let row = 0; row < ROWS; row++) {
      const n = axisName(row, col);
      layout[`xaxis${n}`] = {
        // Time ticks on the bottom row only (shared time axis): fewer labels to lay out.
        matches: n === "" ? undefined : "x", showticklabels: row === ROWS - 1,
        title: row === ROWS - 1 ? { text: "t [s]" } : undefined, zeroline: false, tickangle: 0, ...axes,
      };
      // A fixed tick angle: less text measuring on every redraw.
      layout[`yaxis${n}`] = { title: { text: titles[row], standoff: 2, font: { size: 11 } }, zeroline: true, tickangle: 0, ...axes };
    }
    layout.annotations.push({
      text: `<b>${ax.title}</b>`, showarrow: false, xref: `x${axisName(0, col)} domain`, yref: "paper",
      x: 0.5, y: 1.0, yanchor: "bottom", font: { size: 13 },
    });
  });
  return { traces, layout };
}

// Rotor thrusts: one panel per rotor, the demanded thrust (dotted) and the applied one (solid),
// and the profile's limits as horizontal lines when its rotor limits are on.
const ROTORS = [
  { key: "F_f", title: "Front rotor F_f [N]" },
  { key: "F_b", title: "Back rotor F_b [N]" },
];
const LIMIT_COLOR = "#B2182B";

/** @param {object} result a POST /api/simulate response (series F_f, F_b, F_*_demand; actuators) */
export function rotorFigure(result) {
  const limits = result?.actuators?.limits || null;
  const traces = [];
  const layout = {
    ...themed(), margin: { l: 58, r: 12, t: 40, b: 36 }, showlegend: false,
    grid: { rows: 1, columns: 2, pattern: "independent", xgap: 0.12 },
    uirevision: "rotors", hovermode: "closest",
    shapes: [], annotations: [],
  };
  ROTORS.forEach((rotor, col) => {
    const n = col === 0 ? "" : String(col + 1);
    const style = SOURCE_STYLES.a;
    traces.push({
      type: "scatter", mode: "lines", x: result?.time || [], y: result?.series?.[`${rotor.key}_demand`] || [],
      xaxis: `x${n}`, yaxis: `y${n}`, name: "demanded",
      line: { color: style.color, dash: "dot", width: 1.5 },
      hovertemplate: `${rotor.key} demanded %{y:.4g} N at t=%{x:.2f} s<extra></extra>`,
    }, {
      type: "scatter", mode: "lines", x: result?.time || [], y: result?.series?.[rotor.key] || [],
      xaxis: `x${n}`, yaxis: `y${n}`, name: "applied",
      line: { color: style.color, dash: "solid", width: 2 },
      hovertemplate: `${rotor.key} applied %{y:.4g} N at t=%{x:.2f} s<extra></extra>`,
    });
    layout[`xaxis${n}`] = { title: { text: "t [s]" }, zeroline: false, tickangle: 0, ...axisColors() };
    layout[`yaxis${n}`] = { title: { text: "[N]", standoff: 2 }, zeroline: true, tickangle: 0, ...axisColors() };
    layout.annotations.push({
      text: `<b>${rotor.title}</b>`, showarrow: false, xref: `x${n} domain`, yref: "paper",
      x: 0.5, y: 1.0, yanchor: "bottom", font: { size: 12 },
    });
    for (const [k, value] of (limits || []).entries()) {
      layout.shapes.push({
        type: "line", xref: `x${n} domain`, x0: 0, x1: 1, yref: `y${n}`, y0: value, y1: value,
        line: { color: LIMIT_COLOR, width: 1.5, dash: "dash" }, name: k === 0 ? "F_min" : "F_max",
      });
    }
  });
  const key = "dotted: demanded · solid: applied" +
    (limits ? ` · <span style="color:${LIMIT_COLOR}">dashed: the limits ${limits[0]} .. ${limits[1]} N</span>` : " · no rotor limits");
  layout.annotations.push({
    text: key, showarrow: false, xref: "paper", yref: "paper", x: 0, y: 1.0, yshift: 22,
    xanchor: "left", yanchor: "bottom", font: { size: 11 },
  });
  return { traces, layout };
}

/** The robustness sweep (POST /api/robustness): each draw's RMSE against its motor lag, the
 * bounded ones as dots (filled: encoders on), the diverged ones as crosses along the top. */
export function robustnessFigure(sweep) {
  const draws = sweep?.draws || [];
  const bounded = draws.filter((d) => d.bounded);
  const diverged = draws.filter((d) => !d.bounded);
  const top = bounded.length ? 1.15 * Math.max(...bounded.map((d) => d.rmse)) : 1;
  const lag = (d) => 1e3 * d.motor_time_constant;
  const parts = (d) => `mass x${d.mass_scale.toFixed(3)}, K_f x${d.rotor_gain_front.toFixed(3)} / x${d.rotor_gain_back.toFixed(3)}, ` +
    `reverse ${d.reverse_thrust_factor.toFixed(2)}, encoders ${d.encoders ? "on" : "off"}`;
  const style = SOURCE_STYLES.a;
  const traces = [{
    type: "scatter", mode: "markers", name: `bounded (${bounded.length})`, x: bounded.map(lag), y: bounded.map((d) => d.rmse),
    marker: { color: style.color, size: 7, symbol: bounded.map((d) => (d.encoders ? "circle" : "circle-open")) },
    text: bounded.map(parts), hovertemplate: "RMSE %{y:.4f} rad, lag %{x:.0f} ms<br>%{text}<extra></extra>",
  }, {
    type: "scatter", mode: "markers", name: `diverged (${diverged.length})`, x: diverged.map(lag), y: diverged.map(() => top),
    marker: { color: LIMIT_COLOR, size: 9, symbol: "x" },
    text: diverged.map(parts), hovertemplate: "diverged, lag %{x:.0f} ms<br>%{text}<extra></extra>",
  }];
  const layout = {
    ...themed(), margin: { l: 58, r: 12, t: 28, b: 40 }, showlegend: true,
    legend: { orientation: "h", x: 0, y: 1.0, yanchor: "bottom" }, hovermode: "closest", uirevision: "robustness",
    xaxis: { title: { text: "motor lag [ms]" }, zeroline: false, ...axisColors() },
    yaxis: { title: { text: "RMSE [rad]", standoff: 2 }, rangemode: "tozero", ...axisColors() },
  };
  return { traces, layout };
}

// ---------------------------------------------------------------- parallel coordinates (SVG)
// Plotly's `parcoords` (and every *gl trace) is WebGL, whose shader compiler (regl) generates code
// at run time: the service's CSP (script-src 'self', no 'unsafe-eval') blocks it. These are
// ordinary `scatter` lines on normalised axes (SVG): one trace per rank band, the candidate's
// values joined across the axes, the bands separated by nulls. The best band is drawn last (on
// top), thickest and opaque; the worse bands thinner and fainter.
const BANDS = [ // share of the drawn lines (best first), colour, width, opacity
  { upTo: 0.05, color: "#D55E00", width: 2.6, opacity: 1 },
  { upTo: 0.15, color: "#E69F00", width: 1.8, opacity: 0.9 },
  { upTo: 0.35, color: "#009E73", width: 1.3, opacity: 0.7 },
  { upTo: 0.6, color: "#56B4E9", width: 1, opacity: 0.5 },
  { upTo: 1, color: "#8a94a6", width: 0.8, opacity: 0.35 },
];

/** A short axis label: at most `max` characters, the end kept (the index of sigma_theta_3). */
export function shortLabel(name, max = 12) {
  return name.length <= max ? name : `${name.slice(0, max - 5)}…${name.slice(-4)}`;
}

/**
 * @param {Array<{name: string, values: number[], format?: (v: number) => string}>} axes  one value per line
 * @param {number[]} cost  the lines' costs, sorted best first (the lines' order)
 */
export function parallelFigure(axes, cost) {
  const n = cost.length;
  const k = axes.length;
  const ranges = axes.map((a) => {
    let lo = Infinity; let hi = -Infinity;
    for (const v of a.values) { if (v < lo) lo = v; if (v > hi) hi = v; }
    return [lo, hi];
  });
  const norm = (v, [lo, hi]) => (hi > lo ? (v - lo) / (hi - lo) : 0.5);
  const traces = [];
  let start = 0;
  BANDS.forEach((band, b) => {
    const end = b === BANDS.length - 1 ? n : Math.max(start, Math.min(n, Math.ceil(band.upTo * n)));
    if (end <= start) return;
    const x = []; const y = []; const text = [];
    for (let i = start; i < end; i++) {
      for (let j = 0; j < k; j++) {
        const v = axes[j].values[i];
        x.push(j); y.push(norm(v, ranges[j]));
        text.push(`#${i + 1} of ${n}: ${axes[j].name} = ${axes[j].format ? axes[j].format(v) : Number(v).toPrecision(4)}`);
      }
      x.push(null); y.push(null); text.push("");
    }
    const first = start + 1;
    traces.push({
      type: "scatter", mode: "lines", x, y, text, hovertemplate: "%{text}<extra></extra>",
      name: `best ${first === 1 ? "" : `${first}-`}${end} (RMSE ${cost[start].toPrecision(3)}-${cost[end - 1].toPrecision(3)})`,
      line: { color: band.color, width: band.width }, opacity: band.opacity, connectgaps: false,
    });
    start = end;
  });
  traces.reverse(); // the worst band first: the best is drawn on top
  const c = chartColors();
  const shapes = axes.map((a, j) => ({ type: "line", xref: "x", yref: "y", x0: j, x1: j, y0: 0, y1: 1,
    line: { color: c.ink, width: 1 }, layer: "below" }));
  const annotations = [];
  axes.forEach((a, j) => {
    const f = a.format || ((v) => Number(v).toPrecision(3));
    annotations.push({ x: j, y: 1, xref: "x", yref: "y", yanchor: "bottom", text: f(ranges[j][1]), showarrow: false, font: { size: 10 } },
      { x: j, y: 0, xref: "x", yref: "y", yanchor: "top", text: f(ranges[j][0]), showarrow: false, font: { size: 10 } });
  });
  const layout = {
    ...themed(), margin: { l: 30, r: 30, t: 24, b: 70 }, shapes, annotations, hovermode: "closest",
    showlegend: true, legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom", font: { size: 10 }, traceorder: "reversed" },
    // a few axes: whole names at -30 deg; many: shortened, steeper (no label on its neighbour)
    xaxis: { tickvals: axes.map((a, j) => j), ticktext: axes.map((a) => (k <= 10 ? a.name : shortLabel(a.name, 14))),
      tickangle: k <= 10 ? -30 : -60, automargin: true,
      range: [-0.4, k - 0.6], showgrid: false, zeroline: false, fixedrange: true, ...{ linecolor: c.grid } },
    yaxis: { range: [-0.1, 1.1], visible: false, fixedrange: true },
  };
  layout.margin.t = 44;
  return { traces, layout };
}

/** A log axis labelled at the powers of ten only (never its minor ticks 2, 5, ...) once the data
 * span a decade; below a decade Plotly's own ticks (all major) stay. */
export function logAxis(values, extra = {}) {
  const pos = values.filter((v) => v > 0 && Number.isFinite(v));
  const span = pos.length ? Math.log10(Math.max(...pos)) - Math.log10(Math.min(...pos)) : 0;
  return { type: "log", exponentformat: "power", ...(span >= 1 ? { dtick: 1, minor: { ticks: "outside", showgrid: true } } : {}), ...extra };
}
