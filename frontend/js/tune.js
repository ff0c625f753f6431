// Tune tab: the 25 parameters as sliders + number boxes, debounced re-simulation, the
// Figs. 4-7 layout (outputs vs references, tracking errors, control signals) and the rotor
// thrusts (demanded and applied, the profile's limits), under a model profile.
import { api, ApiError, downloadFile } from "./api.js";
import { bus, catalog, jobs, sortedJobs, jobTitle, profileByName, pidPresetFor, rigRotors } from "./store.js";
import { OptionsForm, fillProfileSelect } from "./options-form.js";
import { h, $, fmt, debounce, download, median, icon, ACTIVE_STATUSES } from "./util.js";
import { tuneFigure, rotorFigure, robustnessFigure, observeChart, PLOT_CONFIG, SOURCE_STYLES } from "./plots.js";
import { route, navigate, updateRoute } from "./router.js";

const GROUP_TITLES = {
  gains: "Gains K",
  Gamma_eps_psi: "Γ_ε = Γ_ψ (roll and yaw rule consequents)",
  Gamma_theta: "Γ_θ (pitch rule consequents)",
  centres_e: "Membership centres of e (±NL, ±NM, ±NS; Z = 0)",
  centres_de: "Membership centres of ė (±NL, ±NM, ±NS; Z = 0)",
};
const GREEK = { eps: "ε", psi: "ψ", theta: "θ" };
const SLIDER_STEP = 0.1;
const DEBOUNCE_MS = 10;
// While a parameter moves (slider drag, arrow keys, typing), the plot redraws with its axes held
// (no autorange) and the rotor panel waits; SETTLE_MS after the last move both redraw in full.
const SETTLE_MS = 250;
const POINTS = 500;
const MOVING_POINTS = 150; // while a parameter moves: fewer points to send and draw (full on settle)

/** "Gamma_eps_psi_NL" -> "Γ_ε,ψ NL", "K_eps" -> "K_ε", "c_de_NS" -> "c_ė NS". */
export function prettyName(name) {
  let m;
  if ((m = /^K_(\w+)$/.exec(name))) return `K_${GREEK[m[1]] || m[1]}`;
  if ((m = /^Gamma_eps_psi_(\w+)$/.exec(name))) return `Γ_ε=ψ ${m[1]}`;
  if ((m = /^Gamma_theta_(\w+)$/.exec(name))) return `Γ_θ ${m[1]}`;
  if ((m = /^c_e_(\w+)$/.exec(name))) return `c_e ${m[1]}`;
  if ((m = /^c_de_(\w+)$/.exec(name))) return `c_ė ${m[1]}`;
  return name;
}

/** What a run asks of the rotors beside what the rig's rotors give (null: nothing to say). */
export function rotorNote(actuators) {
  const rig = rigRotors();
  if (!actuators || !rig) return null;
  const peak = actuators.peak_demand;
  const saturated = Math.max(actuators.saturated_front, actuators.saturated_back);
  const held = actuators.limits && saturated > 0 ? ` (held at the limit ${fmt(100 * saturated, 3)} % of the run)` : "";
  if (peak > rig.limit) {
    return { exceeds: true, text: `needs ${fmt(peak, 3)} N; the ${rig.label}'s rotors give ${fmt(rig.limit, 3)} N${held}` };
  }
  return { exceeds: false, text: `peak ${fmt(peak, 3)} N, within the ${rig.label}'s ${fmt(rig.limit, 3)} N` };
}

/** Keep the axis ranges of the figure on screen (`shown`, Plotly's layout after autorange). */
function holdRanges(layout, shown) {
  for (const key of Object.keys(layout)) {
    const range = /^[xy]axis\d*$/.test(key) && shown?.[key]?.range;
    if (range) Object.assign(layout[key], { autorange: false, range: [...range] });
  }
}

// ------------------------------------------------------------ the Tune grid's fit to its width
const NARROW_PX = 640; // below: a phone's grid (row titles on the left column only, no toolbar)
const NARROW_ROW_TITLES = ["angle [rad]", "error [rad]", "input [N]"];

/** The Tune grid laid out for a chart `width` px wide: the y titles clear of the tick labels
 * (standoff, gaps wide enough for both), the toolbar in a right margin of its own (vertical,
 * never over a panel title) or, on a phone, none. Edits `layout` in place; returns the config. */
export function fitTuneLayout(layout, width, config = PLOT_CONFIG) {
  const narrow = width > 0 && width < NARROW_PX;
  layout.margin = narrow ? { l: 50, r: 10, t: 24, b: 36 } : { l: 62, r: 34, t: 26, b: 40 };
  layout.grid = { ...layout.grid, xgap: narrow ? 0.3 : 0.24, ygap: narrow ? 0.2 : 0.16 };
  layout.modebar = { orientation: "v" };
  for (const key of Object.keys(layout)) {
    const m = /^([xy])axis(\d*)$/.exec(key);
    if (!m) continue;
    const index = Number(m[2] || 1) - 1;
    const [row, col] = [Math.floor(index / 3), index % 3];
    const ax = layout[key];
    if (m[1] === "x") {
      if (narrow) Object.assign(ax, { nticks: 4, tickfont: { size: 9 } });
      continue;
    }
    if (narrow) {
      Object.assign(ax, { nticks: 5, tickfont: { size: 9 } });
      ax.title = col === 0 ? { text: NARROW_ROW_TITLES[row], standoff: 4, font: { size: 10 } } : undefined;
    } else if (ax.title) {
      ax.title = { ...ax.title, standoff: 6 };
    }
  }
  return narrow ? { ...config, displayModeBar: false } : config;
}

/** Each panel's y range from the fuzzy run (and the reference) alone when an overlay would flatten
 * it (the PID's 100 N spike beside a fuzzy u2 of a few N): the overlay is clipped at the panel's
 * edge and the panel says so. Edits `layout` in place. */
export function fitOverlays(traces, layout) {
  const extent = (ys) => {
    let lo = Infinity; let hi = -Infinity;
    for (const v of ys || []) if (v !== null && Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
    return lo <= hi ? [lo, hi] : null;
  };
  const panels = new Map(); // yaxis id -> {own: [lo, hi], others: [{lo, hi, name}]}
  for (const t of traces) {
    const id = t.yaxis || "y";
    const e = extent(t.y);
    if (!e) continue;
    const panel = panels.get(id) || { own: null, others: [] };
    if (t.legendgroup === "a" || t.legendgroup === "ref") {
      panel.own = panel.own ? [Math.min(panel.own[0], e[0]), Math.max(panel.own[1], e[1])] : e;
    } else panel.others.push({ lo: e[0], hi: e[1], name: t.name, group: t.legendgroup });
    panels.set(id, panel);
  }
  const clipped = [];
  for (const [id, { own, others }] of panels) {
    if (!own || !others.length) continue;
    const span = Math.max(own[1] - own[0], 1e-9);
    const lo = Math.min(...others.map((o) => o.lo));
    const hi = Math.max(...others.map((o) => o.hi));
    if (lo >= own[0] - 0.5 * span && hi <= own[1] + 0.5 * span) continue; // they fit together
    const pad = 0.08 * span;
    const key = `yaxis${id.slice(1)}`;
    layout[key] = { ...layout[key], autorange: false, range: [own[0] - pad, own[1] + pad] };
    const peak = Math.abs(hi) > Math.abs(lo) ? hi : lo;
    const who = others.filter((o) => o.hi > own[1] + pad || o.lo < own[0] - pad).map((o) => (o.group === "pid" ? "PID" : "B"));
    clipped.push(id);
    layout.annotations.push({
      text: `${[...new Set(who)].join(", ")} clipped (peak ${fmt(peak, 3)})`, showarrow: false,
      xref: `x${id.slice(1)} domain`, yref: `${id} domain`, x: 1, y: 1, xanchor: "right", yanchor: "top",
      font: { size: 9 }, bgcolor: "rgba(128,128,128,0.18)", name: "clip-note",
    });
  }
  return clipped;
}

/** The rotor panel with every controller on screen: A's demanded and applied thrust, then each
 * overlay's applied thrust (its own colour and dash). A's four traces come first. */
export function rotorsOfAll(sources, width = 0) {
  const figure = rotorFigure(sources[0].result);
  for (const t of figure.traces) t.legendgroup = "a";
  const narrow = width > 0 && width < NARROW_PX;
  for (const src of sources.slice(1)) {
    const style = SOURCE_STYLES[src.key];
    const r = src.result;
    [["F_f", ""], ["F_b", "2"]].forEach(([key, n]) => {
      figure.traces.push({
        type: "scatter", mode: "lines", x: r.time || [], y: r.series?.[key] || [], xaxis: `x${n}`, yaxis: `y${n}`,
        name: `${src.label || style.label} applied`, legendgroup: src.key,
        line: { color: style.color, dash: style.dash, width: 1.5 },
        hovertemplate: `${key} applied %{y:.4g} N at t=%{x:.2f} s<extra>${src.label || style.label}</extra>`,
      });
    });
  }
  // the key: A's lines, the limits, the overlays; on a phone one group a line
  const limits = sources[0].result?.actuators?.limits;
  const groups = [
    `${sources.length > 1 ? `<span style="color:${SOURCE_STYLES.a.color}">A</span>: ` : ""}dotted: demanded · solid: applied`,
    limits ? `<span style="color:#B2182B">dashed: the limits ${fmt(limits[0], 3)} .. ${fmt(limits[1], 3)} N</span>` : "no rotor limits",
  ];
  const overlays = sources.slice(1).map((src) => `<span style="color:${SOURCE_STYLES[src.key].color}">${src.key === "pid" ? "PID" : "B"} (${SOURCE_STYLES[src.key].dash})</span>`);
  if (overlays.length) groups.push(`${overlays.join(", ")}: applied`);
  const key = figure.layout.annotations.at(-1);
  key.text = narrow ? groups.join("<br>") : groups.join(" · ");
  const lines = narrow ? groups.length : 1;
  key.yshift = 20; // above the panel titles; the top margin holds every line of it
  figure.layout.margin = { ...figure.layout.margin, t: Math.max(40, 26 + 15 * lines), ...(narrow ? { l: 44, r: 8 } : {}) };
  fitOverlays(figure.traces, figure.layout); // the PID's spike does not flatten A's thrust either
  return figure;
}

/** While a parameter moves: redraw the fuzzy run's lines (and the references, which follow it:
 * θ_d comes from the roll and yaw loops) in place (their SVG paths, on the axes
 * held as they are), without Plotly's full redraw of nine panels. gd.data follows, so what is
 * read back is what is drawn; hover catches up on the settle's full redraw. False when the
 * chart is not in a state to do it (the caller then redraws with Plotly.react). */
function redrawLinesInPlace(gd, traces) {
  const full = gd._fullLayout;
  if (!full || !gd.data || gd.data.length !== traces.length) return false;
  const groups = new Map();
  for (const g of gd.querySelectorAll(".scatterlayer g.trace")) {
    const index = g.__data__?.[0]?.trace?.index;
    if (index !== undefined) groups.set(index, g);
  }
  const jobs = [];
  for (let i = 0; i < traces.length; i++) {
    const t = traces[i];
    if (t.legendgroup !== "a" && t.legendgroup !== "ref") continue; // the reference: θ_d follows the run
    const old = gd.data[i];
    if (old.legendgroup !== t.legendgroup || old.xaxis !== t.xaxis || old.yaxis !== t.yaxis) return false;
    const path = groups.get(i)?.querySelector("path.js-line");
    const xa = full[`xaxis${t.xaxis.slice(1)}`];
    const ya = full[`yaxis${t.yaxis.slice(1)}`];
    if (!path || !xa?.c2p || !ya?.c2p || xa.type !== "linear" || ya.type !== "linear") return false;
    jobs.push({ i, t, path, xa, ya });
  }
  for (const { i, t, path, xa, ya } of jobs) {
    let d = "";
    let pen = "M";
    const { x, y } = t;
    for (let k = 0; k < x.length; k++) {
      const v = y[k];
      if (v === null || v === undefined || !Number.isFinite(v)) { pen = "M"; continue; }
      const px = xa.c2p(x[k]);
      const py = ya.c2p(v);
      d += `${pen}${px.toFixed(1)},${Math.max(-1e5, Math.min(1e5, py)).toFixed(1)}`;
      pen = "L";
    }
    path.setAttribute("d", d || "M0,0");
    gd.data[i].x = x;
    gd.data[i].y = y;
  }
  return jobs.length > 0;
}

/** A parameter's three ranges: {table4, wide (the slider), limits (the box)}. */
function rangesOf(spec) {
  return { table4: spec.table4, wide: spec.wide, limits: spec.limits };
}

function mostCommon(list) {
  const counts = new Map();
  for (const item of list) counts.set(JSON.stringify(item), (counts.get(JSON.stringify(item)) || 0) + 1);
  return JSON.parse([...counts].sort((x, y) => y[1] - x[1])[0][0]);
}

/** "Table 4 [0, 200] (the band) · slider [0, 200] · box [0, 1000]"; with `common`, only the parts
 * that differ from it ("" when none does). */
function rangeText(r, common = null) {
  const same = (key) => common && common[key][0] === r[key][0] && common[key][1] === r[key][1];
  const parts = [];
  if (!same("table4")) parts.push(`Table 4 [${r.table4[0]}, ${r.table4[1]}]${common ? "" : " (the band)"}`);
  if (!same("wide")) parts.push(`slider [${r.wide[0]}, ${r.wide[1]}]`);
  if (!same("limits")) parts.push(`box [${r.limits[0]}, ${r.limits[1]}]`);
  return parts.join(" · ");
}

/** A select shows its choice whole: the chosen option's full text as the select's title, and the
 * select may take the row's width (a long label is not cut at a fixed width). */
function showWhole(select) {
  const sync = () => {
    const option = select.selectedOptions[0];
    const text = option?.textContent.trim() || "";
    select.title = option?.title && !option.title.startsWith(text) ? `${text}: ${option.title}` : option?.title || text;
  };
  select.style.minWidth = "0";
  select.style.maxWidth = "100%";
  select.style.textOverflow = "ellipsis";
  select.addEventListener("change", sync);
  new MutationObserver(sync).observe(select, { childList: true, subtree: true });
  sync();
  return sync;
}

/** Jobs that have stopped (completed, cancelled, failed, interrupted) with a best parameter set. */
function finishedWithParams() {
  return sortedJobs().filter((j) => j.best_params && !ACTIVE_STATUSES.has(j.status));
}

// Timing of slider/number change -> redrawn plot, read by the browser tests.
const timing = {
  samples: [], // {total, debounce, fetch, draw} in ms
  draws: 0,
  median() { return median(this.samples.map((s) => s.total)); },
};
window.__heliTiming = timing;

const ROBUSTNESS_DRAWS = 50; // a sweep from the Tune tab: a few seconds on the rig profile

/** Whether the sliders hold exactly `values` (a preset's or a job's parameters). */
function sameParams(current, values) {
  const names = Object.keys(values || {});
  return names.length > 0 && names.every((name) => Number(current[name]) === Number(values[name]));
}

export class TuneTab {
  constructor() {
    this.params = {};
    this.rows = new Map(); // name -> {slider, number, err, spec}
    this.badInputs = new Set(); // parameters whose box holds no number (nothing simulated for them)
    this.loadedJob = null;
    this.loadedJobInfo = null; // the loaded job as fetched, until the jobs store knows it
    this.loadedPreset = null; // the name of the preset last loaded
    this.source = "";
    this.shown = false;
    this.compareB = null; // {label, body}
    this.cache = new Map(); // key -> result (PID and B overlays)
    this.inFlight = false;
    this.dirty = false;
    this.pendingChangeAt = null;
    this.lastResult = null;
    this.plot = $("#tune-plot");
    this.rotorPlot = $("#tune-rotors");
    this.simulateSoon = debounce(() => this.simulate(), DEBOUNCE_MS);
    this.settlePending = false;
    this.fastMoves = true;
    this.settleSoon = debounce(() => this.settle(), SETTLE_MS);
  }

  init() {
    const presetSelect = $("#t-preset");
    presetSelect.replaceChildren(...catalog.presets.fuzzy.map((p) =>
      h("option", { value: p.name, title: p.description }, p.label)));
    this.options = new OptionsForm($("#tune-options"), catalog.options, {
      prefix: "tune", summary: $("#tune-options-summary"), onChange: () => this.contextChanged(),
    });
    fillProfileSelect($("#t-profile"), catalog.profiles);
    this.setProfile($("#t-profile").value);
    this.buildParams();
    const first = catalog.presets.fuzzy[0];
    if (first) this.loadPreset(first);

    $("#t-load-preset").addEventListener("click", () => {
      const preset = catalog.presets.fuzzy.find((p) => p.name === presetSelect.value);
      if (preset) { this.clearErrors(); this.loadPreset(preset); this.contextChanged(); }
    });
    $("#t-profile").addEventListener("change", () => { this.setProfile($("#t-profile").value); this.contextChanged(); });
    $("#t-load-job").addEventListener("click", () => {
      const id = Number($("#t-job").value);
      if (id) { this.loadedJob = null; navigate(`#/tune?job=${id}`); }
    });
    $("#t-file").addEventListener("change", (e) => this.loadFile(e.target));
    $("#t-save").addEventListener("click", () => this.save());
    this.buildExport();
    $("#t-scenario").addEventListener("change", () => { this.describeScenario(); this.contextChanged(); });
    $("#t-robustness").addEventListener("click", () => this.sweep());
    $("#t-pid").addEventListener("change", () => { this.change(); this.recordRoute(); });
    $("#t-compare").addEventListener("change", () => this.compareChanged());
    $("#t-snapshot").addEventListener("click", () => this.pin());
    $("#t-3d").addEventListener("click", () => this.showIn3D());
    this.selectTitles = ["#t-preset", "#t-job", "#t-profile", "#t-scenario", "#t-compare"].map((sel) => showWhole($(sel)));
    bus.on("jobs", () => { this.renderJobChoices(); this.renderExport(); });
    bus.on("theme", () => { if (this.results) this.draw(); });
    observeChart(this.plot);
    observeChart(this.rotorPlot);
    route("/tune", "tune", (params, query) => this.fromRoute(query));
    this.renderJobChoices();
    this.renderCompareChoices();
    this.renderMetrics();
  }

  /** #/tune?job=12&scenario=disturbance&profile=rig&preset=helitune_de&pid=1&compare=preset:X:
   * open what the link names. What the link says wins over what a job or preset brings with it
   * (`job=1&profile=rig` opens job 1's best on the rig profile). */
  async fromRoute(query) {
    const job = Number(query.get("job"));
    const presetName = query.get("preset");
    const preset = catalog.presets.fuzzy.find((p) => p.name === presetName);
    const scenario = query.get("scenario");
    const profile = query.get("profile");
    const knownScenario = scenario && catalog.scenarios.some((s) => s.name === scenario);
    const knownProfile = profile && catalog.profiles.some((p) => p.name === profile);
    const problems = [];
    this.applyingRoute = true;
    try {
      if (preset && !(job > 0)) { this.clearErrors(); this.loadPreset(preset); }
      if (Number.isInteger(job) && job > 0 && job !== this.loadedJob) await this.loadJob(job, { scenario });
      if (knownProfile) this.setProfile(profile); // the link's profile over the job's or the preset's
      if (knownScenario) $("#t-scenario").value = scenario;
      if (query.has("pid")) $("#t-pid").checked = query.get("pid") === "1";
      if (query.has("compare")) this.setCompare(query.get("compare"), problems);
    } finally {
      this.applyingRoute = false;
    }
    this.describeScenario();
    if (profile && !knownProfile) {
      problems.push(`profile "${profile}" in the link is not one of ${catalog.profiles.map((p) => p.name).join(", ")}.`);
    }
    if (presetName && !preset) {
      problems.push(`preset "${presetName}" in the link is not one of ${catalog.presets.fuzzy.map((p) => p.name).join(", ")}.`);
    }
    if (scenario && !knownScenario) {
      problems.push(`scenario "${scenario}" in the link is not one of ${catalog.scenarios.map((s) => s.name).join(", ")}.`);
    }
    if (problems.length) this.showErrors(problems);
    if (query.toString()) this.contextChanged(); // and records the state the link opened
  }

  /** The comparison a link names ("preset:NAME", "job:ID"; "" none); a bad one is named. */
  setCompare(value, problems = []) {
    const select = $("#t-compare");
    const ok = !value || (/^preset:/.test(value) && catalog.presets.fuzzy.some((p) => `preset:${p.name}` === value))
      || /^job:[1-9]\d*$/.test(value);
    if (!ok) { problems.push(`compare "${value}" in the link is neither a preset ("preset:NAME") nor a job ("job:ID").`); return; }
    if (value && ![...select.options].some((o) => o.value === value)) {
      select.append(h("option", { value }, value.startsWith("job:") ? `job #${value.slice(4)}` : `preset ${value.slice(7)}`));
    }
    select.value = value;
    this.setCompareB(value);
  }

  /** Record what Tune shows in the URL (no new history entry: the change was the step): the job
   * or preset loaded, profile, scenario, overlays. A pinned set has no name a link could carry. */
  recordRoute() {
    for (const sync of this.selectTitles || []) sync();
    if (this.applyingRoute || document.body.dataset.tab !== "tune") return;
    const compare = $("#t-compare").value;
    updateRoute("/tune", {
      job: this.loadedJob || undefined,
      preset: this.loadedJob ? undefined : this.loadedPreset || undefined,
      profile: $("#t-profile").value,
      scenario: $("#t-scenario").value,
      pid: $("#t-pid").checked ? 1 : undefined,
      compare: compare && compare !== "pinned" ? compare : undefined,
    });
  }

  /** Start the model options from a profile (edits of options it does not set stay). */
  setProfile(name) {
    const profile = profileByName(name);
    if (!profile) return;
    $("#t-profile").value = profile.name;
    this.options.setProfile(profile);
    this.renderScenarios(profile);
  }

  /** The profile's own scenarios first (what its robust cost and presets are judged on), the
   * others after them; the chosen one stays chosen. */
  renderScenarios(profile) {
    const select = $("#t-scenario");
    const chosen = select.value;
    const own = profile.scenarios || [];
    const option = (s) => h("option", { value: s.name, title: s.description }, s.label);
    const others = catalog.scenarios.filter((s) => !own.includes(s.name));
    select.replaceChildren(
      h("optgroup", { label: `${profile.label} scenarios` },
        ...own.map((name) => catalog.scenarios.find((s) => s.name === name)).filter(Boolean).map(option)),
      ...(others.length ? [h("optgroup", { label: "Other scenarios" }, ...others.map(option))] : []));
    if (chosen && catalog.scenarios.some((s) => s.name === chosen)) select.value = chosen;
    this.describeScenario();
  }

  /** The chosen scenario's magnitudes in words, under the select. */
  describeScenario() {
    const scenario = catalog.scenarios.find((s) => s.name === $("#t-scenario").value);
    $("#t-scenario-about").textContent = scenario ? scenario.description : "";
  }

  /** A preset's parameters, under the profile it was made for. */
  loadPreset(preset) {
    if (preset.profile && preset.profile !== $("#t-profile").value) this.setProfile(preset.profile);
    $("#t-preset").value = preset.name;
    this.loadedJob = null;
    this.loadedPreset = preset.name;
    this.setParams(preset.params, `preset ${preset.label}`);
  }

  onShow() {
    if (!this.shown) {
      this.shown = true;
      this.change();
    } else if (window.Plotly && this.plot.data) {
      window.Plotly.Plots.resize(this.plot);
      if (this.rotorPlot.data) window.Plotly.Plots.resize(this.rotorPlot);
    }
  }

  // ------------------------------------------------------------ parameter inputs
  buildParams() {
    const container = $("#param-groups");
    const byGroup = new Map();
    for (const spec of catalog.presets.parameters) {
      if (!byGroup.has(spec.group)) byGroup.set(spec.group, []);
      byGroup.get(spec.group).push(spec);
    }
    // The ranges are said once: a legend for the whole form, a line per group with the ranges
    // most of its parameters share, and under a slider only what differs from its group's line.
    const fieldsets = [h("p", { class: "hint param-legend", id: "param-legend" },
      "Each slider's band marks the parameter's Table 4 range; the box beside it takes any value " +
      "in its allowed range, beyond the slider's too (a value outside Table 4 is starred).")];
    for (const [group, specs] of byGroup) {
      const common = mostCommon(specs.map(rangesOf));
      const noteId = `group-bounds-${group}`;
      const rows = specs.map((spec) => this.buildRow(spec, common, noteId));
      fieldsets.push(h("fieldset", { class: "param-group", id: `group-${group}` },
        h("legend", {}, GROUP_TITLES[group] || group),
        h("p", { class: "hint param-bounds group-bounds", id: noteId }, rangeText(common)), rows));
    }
    container.replaceChildren(...fieldsets);
  }

  buildRow(spec, common = null, groupNoteId = null) {
    const { name } = spec;
    const [wlo, whi] = spec.wide;
    const [tlo, thi] = spec.table4;
    const [llo, lhi] = spec.limits;
    const labelId = `p-label-${name}`;
    const boundsId = `p-bounds-${name}`;
    const errId = `p-err-${name}`;
    const slider = h("input", {
      type: "range", id: `p-slider-${name}`, min: wlo, max: whi, step: SLIDER_STEP,
      "aria-labelledby": labelId, "aria-describedby": `${boundsId} ${errId}`, class: "slider",
      dataset: { param: name },
    });
    // Indicate the Table 4 range on the track.
    const a = ((tlo - wlo) / (whi - wlo)) * 100;
    const b = ((thi - wlo) / (whi - wlo)) * 100;
    slider.style.setProperty("--t4-from", `${a}%`);
    slider.style.setProperty("--t4-to", `${b}%`);
    const number = h("input", {
      type: "number", id: `p-num-${name}`, min: llo, max: lhi, step: "any", inputmode: "decimal",
      "aria-describedby": `${boundsId} ${errId}`, class: "num-box", dataset: { param: name },
    });
    const err = h("p", { class: "field-error", id: errId });
    const row = h("div", { class: "param-row", id: `p-row-${name}` },
      h("label", { for: number.id, id: labelId, class: "param-label", title: name }, prettyName(name)),
      slider, number,
      h("p", { class: "param-bounds hint", id: boundsId, title: rangeText(rangesOf(spec)) },
        rangeText(rangesOf(spec), common)),
      err);
    if (groupNoteId) { // the group's line describes the ranges this row shares with it
      for (const el of [slider, number]) el.setAttribute("aria-describedby", `${groupNoteId} ${boundsId} ${errId}`);
    }
    slider.addEventListener("input", () => {
      const v = Number(slider.value);
      number.value = v;
      this.badInputs.delete(name);
      this.clearParamError(name);
      this.params[name] = v;
      this.markOutside(name);
      this.markEdited();
      this.change({ moving: true });
    });
    number.addEventListener("input", () => {
      const raw = number.value.trim();
      const v = Number(raw);
      if (number.validity.badInput || raw === "" || !Number.isFinite(v)) {
        // never another value: the plot keeps the last valid run and says why
        this.badInputs.add(name);
        this.showParamError(name, number.validity.badInput ? "not a number; enter a number such as 12.5" : "Enter a number.");
        $("#tune-status").textContent = `Not simulated: ${prettyName(name)} is not a number.`;
        return;
      }
      this.badInputs.delete(name);
      this.clearParamError(name);
      this.params[name] = v;
      slider.value = Math.min(Math.max(v, wlo), whi);
      this.markOutside(name);
      this.markEdited();
      this.change({ moving: true });
    });
    this.rows.set(name, { slider, number, err, spec, row });
    return row;
  }

  markOutside(name) {
    const { spec, row } = this.rows.get(name);
    const bounds = row.querySelector(".param-bounds");
    const v = this.params[name];
    const [tlo, thi] = spec.table4;
    const [wlo, whi] = spec.wide;
    row.classList.toggle("outside-t4", v < tlo || v > thi);
    row.classList.toggle("outside-wide", v < wlo || v > whi);
    row.dataset.note = v > whi ? "beyond the slider" : (v < tlo || v > thi ? "outside Table 4" : "");
    if (bounds) bounds.hidden = !bounds.textContent && !row.dataset.note; // nothing of its own to say
  }

  setParams(values, source) {
    for (const [name, entry] of this.rows) {
      if (!(name in values)) continue;
      const v = Number(values[name]);
      this.params[name] = v;
      entry.number.value = v;
      entry.slider.value = Math.min(Math.max(v, entry.spec.wide[0]), entry.spec.wide[1]);
      this.badInputs.delete(name);
      this.clearParamError(name);
      this.markOutside(name);
    }
    this.source = source;
    this.baseSource = source;
    $("#t-source").textContent = `Loaded: ${source}.`;
  }

  /** After a manual change the label says so: "preset X, edited". */
  markEdited() {
    if (!this.baseSource || this.source !== this.baseSource) return;
    this.source = `${this.baseSource}, edited`;
    $("#t-source").textContent = `Loaded: ${this.baseSource}; edited since.`;
  }

  showParamError(name, msg) {
    const entry = this.rows.get(name);
    if (!entry) return false;
    entry.err.textContent = msg;
    entry.number.setAttribute("aria-invalid", "true");
    entry.row.classList.add("has-error");
    return true;
  }

  clearParamError(name) {
    const entry = this.rows.get(name);
    if (!entry) return;
    entry.err.textContent = "";
    entry.number.removeAttribute("aria-invalid");
    entry.row.classList.remove("has-error");
  }

  // ------------------------------------------------------------ sources
  renderJobChoices() {
    const select = $("#t-job");
    const current = select.value;
    const finished = finishedWithParams();
    select.replaceChildren(...(finished.length
      ? finished.map((j) => h("option", { value: j.id },
        `#${j.id} ${jobTitle(j)}: RMSE ${fmt(j.best_cost)}${j.status === "completed" ? "" : ` (${j.status})`}`))
      : [h("option", { value: "" }, "no finished jobs")]));
    if (finished.some((j) => String(j.id) === current)) select.value = current;
    $("#t-load-job").disabled = !finished.length;
    this.renderCompareChoices();
  }

  renderCompareChoices() {
    const select = $("#t-compare");
    const current = select.value;
    const opts = [h("option", { value: "" }, "nothing")];
    if (this.pinned) opts.push(h("option", { value: "pinned" }, `pinned set (${this.pinned.source})`));
    for (const p of catalog.presets.fuzzy) {
      opts.push(h("option", { value: `preset:${p.name}`, title: `preset ${p.label}: ${p.description}` }, `preset ${p.label}`));
    }
    for (const j of finishedWithParams()) {
      opts.push(h("option", { value: `job:${j.id}` }, `job #${j.id} ${jobTitle(j)}`));
    }
    select.replaceChildren(...opts);
    if ([...select.options].some((o) => o.value === current)) select.value = current;
  }

  async loadJob(id, { scenario } = {}) {
    this.clearErrors();
    let job = jobs.get(id);
    try {
      if (!job || !job.best_params) job = await api.get(`api/jobs/${id}`);
    } catch (err) {
      this.showErrors([err.message]);
      return;
    }
    if (!job.best_params) { this.showErrors([`Job #${id} has no best parameters yet.`]); return; }
    // the label names the source only: the current RMSE is in the table beside it
    this.setParams(job.best_params, `job #${id}'s best`);
    this.loadedJob = id;
    this.loadedJobInfo = job;
    this.loadedPreset = null;
    $("#t-source").textContent = `Loaded: job #${id}'s best (the job's own RMSE ${fmt(job.best_cost)} rad).`;
    $("#t-job").value = String(id);
    const known = (name) => catalog.scenarios.some((s) => s.name === name);
    if (scenario && known(scenario)) $("#t-scenario").value = scenario;
    else if (job.request?.cost?.scenario) $("#t-scenario").value = job.request.cost.scenario;
    this.describeScenario();
    this.setProfile(job.request?.profile || catalog.profiles[0]?.name);
    if (job.request?.options) this.options.set(job.request.options);
    this.contextChanged();
  }

  async loadFile(input) {
    this.clearErrors();
    const file = input.files?.[0];
    if (!file) return;
    let data;
    try {
      data = JSON.parse(await file.text());
    } catch (err) {
      this.showErrors([`${file.name}: not valid JSON (${err.message}).`]);
      input.value = "";
      return;
    }
    const problems = [];
    const params = data && typeof data.params === "object" && !Array.isArray(data.params) ? data.params
      : data && typeof data.best_params === "object" && data.best_params ? data.best_params : data;
    if (!params || typeof params !== "object" || Array.isArray(params)) {
      problems.push(`${file.name}: expected an object {name: value} of the 25 parameters, or {"params": {...}}.`);
    } else {
      const names = new Set(this.rows.keys());
      const missing = [...names].filter((n) => !(n in params));
      const unknown = Object.keys(params).filter((n) => !names.has(n));
      const bad = Object.entries(params).filter(([n, v]) => names.has(n) && (typeof v !== "number" || !Number.isFinite(v)));
      if (missing.length) problems.push(`missing parameters: ${missing.join(", ")}`);
      if (unknown.length) problems.push(`unknown parameters: ${unknown.join(", ")}`);
      for (const [n, v] of bad) problems.push(`${n}: must be a number, got ${JSON.stringify(v)}`);
    }
    input.value = "";
    if (problems.length) { this.showErrors(problems.map((p) => `${file.name}: ${p}`)); return; }
    this.setParams(params, `file ${file.name}`);
    if (typeof data.scenario === "string" && catalog.scenarios.some((s) => s.name === data.scenario)) {
      $("#t-scenario").value = data.scenario;
      this.describeScenario();
    }
    if (typeof data.profile === "string" && catalog.profiles.some((p) => p.name === data.profile)) {
      this.setProfile(data.profile);
    }
    if (data.options && typeof data.options === "object") this.options.set(data.options);
    this.contextChanged();
  }

  save() {
    const body = {
      params: { ...this.params }, scenario: $("#t-scenario").value, profile: $("#t-profile").value,
      options: this.options.values(),
      source: this.source, rmse: this.lastResult?.rmse ?? null, iacs: this.lastResult?.iacs ?? null,
    };
    download("helitune-params.json", JSON.stringify(body, null, 2));
    $("#tune-status").textContent = "Saved helitune-params.json.";
  }

  pin() {
    this.pinned = { params: { ...this.params }, source: this.source || "current" };
    this.renderCompareChoices();
    $("#t-compare").value = "pinned";
    this.compareChanged();
  }

  compareChanged() {
    this.setCompareB($("#t-compare").value);
    this.change();
    this.recordRoute();
  }

  setCompareB(v) {
    if (!v) this.compareB = null;
    else if (v === "pinned") this.compareB = { label: `B: pinned (${this.pinned.source})`, body: { params: this.pinned.params }, key: `pinned:${JSON.stringify(this.pinned.params)}` };
    else if (v.startsWith("preset:")) this.compareB = { label: `B: preset ${v.slice(7)}`, body: { preset: v.slice(7) }, key: v };
    else if (v.startsWith("job:")) this.compareB = { label: `B: job #${v.slice(4)}`, body: { job_id: Number(v.slice(4)) }, key: v };
  }

  contextChanged() {
    this.cache.clear();
    this.change();
    this.recordRoute();
  }

  // ------------------------------------------------------------ export (C sources)
  // "Export controller (C)": the service exports only what it can name, a published preset
  // (GET api/presets/{name}/export) or a job's best (GET api/jobs/{id}/export), while the sliders
  // are free-form. A user who clicks it expects the controller on screen, so it exports the loaded
  // preset or job only while the sliders hold exactly its parameters; once a slider is edited (or
  // parameters come from a JSON file that matches neither) the button is disabled and its title
  // says why, rather than exporting something other than what is shown. A preset goes out under
  // the profile chosen here (the service refuses, 422, a profile the preset was not tuned on, and
  // the error box says so) with that profile's own option values: edits in the model-options form
  // are not part of a preset's export, and the title says that too. A job goes out with its own
  // profile and options, as it ran.
  buildExport() {
    const button = h("button", { type: "button", id: "t-export", "aria-describedby": "t-export-note" },
      "Export controller (C)");
    const note = h("span", { id: "t-export-note", class: "muted small", role: "status", "aria-live": "polite",
                             style: "flex: 1; min-width: 0; overflow-wrap: anywhere" });
    button.addEventListener("click", () => this.exportController());
    $("#t-source").before(h("div", { class: "field inline", id: "t-export-row", style: "flex-wrap: wrap" }, button, note));
    this.renderExport();
  }

  /** What the export button would download now: {path, what} or {why} (disabled). */
  exportTarget() {
    if (this.badInputs.size) return { why: "a parameter box holds no number" };
    if (this.loadedJob) {
      const job = jobs.get(this.loadedJob) ?? this.loadedJobInfo;
      if (job?.best_params && sameParams(this.params, job.best_params)) {
        if (job.status !== "completed") {
          return { why: `job #${job.id} is ${job.status}: only a completed job's best is exported` };
        }
        return { path: `api/jobs/${job.id}/export`, what: `job #${job.id}'s best`,
                 title: `Download job #${job.id}'s best controller as C sources (zip), with the job's own profile and options` };
      }
    }
    const preset = catalog.presets.fuzzy.find((p) => p.name === this.loadedPreset);
    if (preset && sameParams(this.params, preset.params)) {
      const profile = $("#t-profile").value;
      return { path: `api/presets/${encodeURIComponent(preset.name)}/export?profile=${encodeURIComponent(profile)}`,
               what: `preset ${preset.label}`,
               title: `Download preset ${preset.label} as C sources (zip), under the ${profile} profile's own options ` +
                 "(edits in the model options are not exported; a profile the preset was not tuned on is refused)" };
    }
    return { why: "the sliders no longer match a preset or a job's best: load one to export it" };
  }

  renderExport() {
    const button = $("#t-export");
    if (!button || this.exporting) return;
    const target = this.exportTarget();
    button.disabled = !target.path;
    button.title = target.path ? target.title : `Nothing to export: ${target.why}.`;
    button.dataset.target = target.path || "";
  }

  async exportController() {
    const target = this.exportTarget();
    if (!target.path) return;
    const button = $("#t-export");
    const note = $("#t-export-note");
    this.clearErrors("export");
    this.exporting = true;
    button.disabled = true;
    note.textContent = `Exporting ${target.what}…`;
    try {
      const name = await downloadFile(target.path, "helitune_controller.zip");
      note.textContent = `Saved ${name} (${target.what}).`;
    } catch (err) {
      note.textContent = "";
      this.showErrors([`Export of ${target.what} failed: ${err.message}`], "export");
    } finally {
      this.exporting = false;
      this.renderExport();
    }
  }

  // ------------------------------------------------------------ robustness
  /** The current parameters on ROBUSTNESS_DRAWS seeded draws of the rig's uncertain parts
   * (POST /api/robustness): how many stay bounded, the RMSE quantiles, each draw against its lag. */
  async sweep() {
    const button = $("#t-robustness");
    const summary = $("#t-robustness-summary");
    const chart = $("#t-robustness-plot");
    const { points, ...ctx } = this.context();
    button.disabled = true;
    summary.textContent = `Sweeping ${ROBUSTNESS_DRAWS} draws…`;
    try {
      const sweep = await api.post("api/robustness", { params: { ...this.params }, controller: "fuzzy", ...ctx,
                                                      draws: ROBUSTNESS_DRAWS, seed: 0 });
      const n = sweep.draws.length;
      const bounded = sweep.draws.filter((d) => d.bounded).length;
      const q = sweep.rmse_quantiles;
      summary.textContent = `Bounded in ${bounded} of ${n} draws (${fmt(100 * sweep.bounded_fraction, 3)} %)` +
        (bounded ? `; RMSE of those p10 ${fmt(q.p10)}, median ${fmt(q.p50)}, p90 ${fmt(q.p90)} rad.` : ".");
      chart.hidden = false;
      const figure = robustnessFigure(sweep);
      await window.Plotly.react(chart, figure.traces, figure.layout, PLOT_CONFIG);
      observeChart(chart);
    } catch (err) {
      summary.textContent = `Sweep failed: ${err.message}`;
    } finally {
      button.disabled = false;
    }
  }

  // ------------------------------------------------------------ simulation
  context() {
    return { scenario: $("#t-scenario").value, profile: $("#t-profile").value, options: this.options.values(), points: POINTS };
  }

  /** A change happened: remember when, and simulate after the debounce. */
  change({ moving = false } = {}) {
    // a context change (scenario, profile, overlay) draws in full; only parameter moves hold the axes
    this.moving = moving && (this.moving ?? true);
    if (this.pendingChangeAt === null) this.pendingChangeAt = performance.now();
    this.latestChangeAt = performance.now();
    this.renderExport();
    if (!this.shown) return;
    this.simulateSoon();
  }

  async overlay(key, body, ctx) {
    const cacheKey = `${key}|${JSON.stringify(ctx)}`;
    if (this.cache.has(cacheKey)) return this.cache.get(cacheKey);
    const result = await api.post("api/simulate", { ...body, ...ctx });
    this.cache.set(cacheKey, result);
    return result;
  }

  async simulate({ settling = false } = {}) {
    if (this.inFlight) { this.dirty = true; return; }
    this.inFlight = true;
    this.dirty = false;
    // fastMoves = false: every change a full run (bench/bench_tune_loop.py's baseline)
    const moving = this.fastMoves && !settling && Boolean(this.moving) && Boolean(this.plot.data);
    this.moving = null;
    const changeAt = this.latestChangeAt ?? performance.now();
    this.pendingChangeAt = null;
    const requestAt = performance.now();
    const ctx = { ...this.context(), points: moving ? MOVING_POINTS : POINTS };
    const status = $("#tune-status");
    status.textContent = "Simulating…";
    this.plot.setAttribute("aria-busy", "true");
    const pidPreset = pidPresetFor(ctx.profile);
    try {
      const [a, pid, b] = await Promise.all([
        api.post("api/simulate", { params: { ...this.params }, controller: "fuzzy", ...ctx }),
        $("#t-pid").checked ? this.overlay(`pid:${pidPreset}`, { preset: pidPreset, controller: "pid" }, ctx) : null,
        this.compareB ? this.overlay(this.compareB.key, { ...this.compareB.body, controller: "fuzzy" }, ctx) : null,
      ]);
      const responseAt = performance.now();
      this.lastResult = a;
      this.results = { a, pid, b };
      for (const name of this.rows.keys()) if (!this.badInputs.has(name)) this.clearParamError(name);
      this.clearErrors("simulate");
      await this.draw({ moving });
      const drawnAt = performance.now();
      if (settling) {
        timing.settles = (timing.settles || 0) + 1;
      } else {
        timing.draws += 1;
        timing.samples.push({
          total: drawnAt - changeAt, debounce: requestAt - changeAt, fetch: responseAt - requestAt, draw: drawnAt - responseAt,
          overlays: (pid ? 1 : 0) + (b ? 1 : 0), moving,
        });
      }
      if (moving) { this.settlePending = true; this.settleSoon(); }
      timing.last = { rmse: a.rmse, iacs: a.iacs, at: drawnAt };
      status.textContent = this.badInputs.size
        ? `Not simulated: ${[...this.badInputs].map(prettyName).join(", ")} is not a number; the plot keeps its last valid value.`
        : a.diverged ? `Simulated: the closed loop diverged at t = ${fmt(a.t_end, 3)} s.`
          : `Simulated ${fmt(a.t_end, 3)} s in ${Math.round(responseAt - requestAt)} ms, drawn in ${Math.round(drawnAt - responseAt)} ms.`;
      bus.emit("tune-simulated", this.snapshot());
    } catch (err) {
      this.handleError(err);
      status.textContent = "Simulation failed; the plot shows the last valid run.";
    } finally {
      this.plot.removeAttribute("aria-busy");
      this.inFlight = false;
      if (this.dirty) this.simulate();
    }
  }

  handleError(err) {
    const messages = [];
    if (err instanceof ApiError && err.fields.length) {
      for (const { field, msg } of err.fields) {
        let shown = false;
        const names = [...field, (/^([A-Za-z_]\w*)\s*:/.exec(msg) || [])[1]].filter(Boolean);
        for (const n of names) {
          if (this.rows.has(n)) { shown = this.showParamError(n, msg); break; }
          if (this.options.inputs.has(n)) {
            shown = this.options.showError(n, msg);
            $("#tune-options-details").open = true;
            break;
          }
        }
        messages.push(field.length && !msg.startsWith(field.at(-1)) ? `${field.join(".")}: ${msg}` : msg);
        void shown;
      }
    } else {
      messages.push(err.message || String(err));
    }
    this.showErrors(messages, "simulate");
  }

  /** kind: "load" (a preset, job or file) or "simulate" (the API refused a simulation). */
  showErrors(messages, kind = "load") {
    const box = $("#tune-errors");
    box.replaceChildren(h("ul", {}, messages.map((m) => h("li", {}, m))));
    box.dataset.kind = kind;
    box.hidden = false;
  }

  /** Clear the messages of one kind (all when kind is omitted). */
  clearErrors(kind) {
    const box = $("#tune-errors");
    if (kind && box.dataset.kind && box.dataset.kind !== kind) return;
    box.hidden = true;
    box.replaceChildren();
    delete box.dataset.kind;
    this.options?.clearErrors();
  }

  /** The full run once a parameter stops moving: every point, axes fitted, the rotor panel. */
  async settle() {
    if (this.inFlight || this.dirty) { this.settleSoon(); return; }
    try {
      await this.simulate({ settling: true });
    } finally {
      this.settlePending = this.inFlight || this.dirty;
      if (this.settlePending) this.settleSoon();
    }
  }

  /** moving: the axes keep their ranges (no autorange, the costly part of a redraw), only the
   * fuzzy run's lines are redrawn (in place, redrawLinesInPlace) and the rotor panel waits for
   * settle(). Otherwise a full Plotly.react, laid out for the chart's width. */
  async draw({ moving = false } = {}) {
    const { a, pid, b } = this.results;
    const sources = [{ key: "a", result: a, label: `Fuzzy: ${this.source || "current"}` }];
    if (pid) sources.push({ key: "pid", result: pid });
    if (b) sources.push({ key: "b", result: b, label: this.compareB.label });
    this.renderMetrics(sources);
    for (const sync of this.selectTitles || []) sync(); // a choice set by code shows its whole text too
    const { traces, layout } = tuneFigure(sources);
    $("#tune-plot-empty").hidden = true;
    if (moving && this.fastMoves && redrawLinesInPlace(this.plot, traces)) {
      this.plot.dataset.held = "true";
      timing.inPlace = (timing.inPlace || 0) + 1;
      return;
    }
    const config = fitTuneLayout(layout, this.plot.clientWidth);
    this.plot.dataset.clipped = fitOverlays(traces, layout).join(",");
    if (moving) holdRanges(layout, this.plot.layout);
    await window.Plotly.react(this.plot, traces, layout, config);
    this.plot.dataset.held = String(moving);
    this.plot.dataset.narrow = String(config.displayModeBar === false);
    if (moving) return;
    const rotors = rotorsOfAll(sources, this.rotorPlot.clientWidth);
    const narrowRotors = this.rotorPlot.clientWidth > 0 && this.rotorPlot.clientWidth < NARROW_PX;
    await window.Plotly.react(this.rotorPlot, rotors.traces, rotors.layout,
      narrowRotors ? { ...PLOT_CONFIG, displayModeBar: false } : PLOT_CONFIG);
    this.rotorPlot.dataset.limits = a.actuators?.limits ? a.actuators.limits.join(",") : "";
    this.rotorPlot.dataset.sources = sources.map((src) => src.key).join(",");
  }

  renderMetrics(sources = []) {
    const box = $("#metrics");
    if (!sources.length) {
      box.replaceChildren(h("p", { class: "loading" }, "Open this tab to simulate."));
      return;
    }
    const rows = sources.map((s) => {
      const style = SOURCE_STYLES[s.key];
      const r = s.result;
      return h("tr", { dataset: { source: s.key } },
        h("th", { scope: "row" },
          h("span", { class: `swatch swatch-${style.dash}`, style: `border-color:${style.color}`, "aria-hidden": "true" }),
          s.label || style.label),
        h("td", { class: "num metric-rmse" }, fmt(r.rmse, 5)),
        this.rotorCell(r.actuators),
        h("td", { class: "num metric-iacs" }, fmt(r.iacs, 5)),
        h("td", {}, r.diverged ? h("span", { class: "warn" }, icon("warn"), ` diverged at t = ${fmt(r.t_end, 3)} s`) : h("span", {}, icon("check"), " stable")));
    });
    const ref = SOURCE_STYLES.ref;
    rows.push(h("tr", { dataset: { source: "ref" }, class: "ref-row" },
      h("th", { scope: "row" },
        h("span", { class: "swatch swatch-dot", style: `border-color:${ref.color}`, "aria-hidden": "true" }),
        "Reference (ε_d, ψ_d, θ_d)"),
      h("td", { colspan: 4, class: "muted small" }, "Top row: outputs vs references · middle: tracking errors · bottom: control signals")));
    const table = h("table", { class: "metrics-table", id: "metrics-table" },
      h("caption", { class: "visually-hidden" }, "RMSE and IACS of the simulated controllers"),
      h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "Controller"), h("th", { scope: "col", class: "num" }, "RMSE [rad]"),
        h("th", { scope: "col" }, "Rotors"), h("th", { scope: "col", class: "num" }, "IACS"), h("th", { scope: "col" }, "Run"))),
      h("tbody", {}, rows));
    box.replaceChildren(table, ...[this.rotorInfo(sources)].filter(Boolean));
    box.dataset.rmse = sources[0].result.rmse;
  }

  /** The rotor demand beside the rig's rotors, next to the RMSE. A warning (amber, the symbol)
   * only where it means something: a profile with rotor limits. Without them (the paper model)
   * the comparison with the rig's rotors is information, said so under the table. */
  rotorCell(actuators) {
    const note = rotorNote(actuators);
    if (!note) return h("td", { class: "metric-rotors muted" }, "—");
    const limited = Boolean(actuators.limits);
    const warn = note.exceeds && limited;
    return h("td", {
      class: `metric-rotors rotor-note${warn ? " warn" : ""}`,
      dataset: { exceeds: String(note.exceeds), informational: String(!limited) },
      title: limited ? undefined : "For information: this profile has no rotor limits, so nothing is held at them",
    }, warn ? [icon("warn"), ` ${note.text}`] : note.text);
  }

  /** Under the table, once: what the Rotors column means on a profile without rotor limits. */
  rotorInfo(sources) {
    const rig = rigRotors();
    const free = sources.some((s) => s.result.actuators && !s.result.actuators.limits);
    if (!rig || !free) return null;
    const profile = profileByName($("#t-profile").value);
    return h("p", { id: "t-rotor-info", class: "muted small" },
      `For information: the ${profile?.label || "chosen"} profile has no rotor limits; the Rotors column compares each run's ` +
      `peak demand with the ${rig.label}'s ${fmt(rig.limit, 3)} N (choose that profile to fly within them).`);
  }

  /** What the 3D view should show: the same source, scenario, profile and options. */
  snapshot() {
    const ctx = this.context();
    const context = { scenario: ctx.scenario, profile: ctx.profile, options: ctx.options };
    // the 3D view labels each run with what it is: "job #3's best", "preset X, edited", "PID baseline"
    const label = (text) => String(text).slice(0, 80);
    const body = { params: { ...this.params }, controller: "fuzzy", label: label(this.source || "current parameters"), ...context };
    if (this.compareB) body.compare = { ...this.compareB.body, controller: "fuzzy", label: label(this.compareB.label.replace(/^B: /, "")), ...context };
    else if ($("#t-pid").checked) body.compare = { preset: pidPresetFor(ctx.profile), controller: "pid", label: "PID baseline", ...context };
    return body;
  }

  showIn3D() {
    bus.emit("viewer-load", this.snapshot());
  }
}
