// A job's analysis views, as Optuna Dashboard offers for a study: every evaluated candidate
// (GET /api/jobs/{id}/evaluations) as parallel coordinates of the best candidates on the most
// important parameters (SVG lines: no WebGL trace draws under the service's CSP), a slice plot
// (cost against one parameter), the parameter importance the service computes
// (GET /api/jobs/{id}/importance), CSV/JSON exports, and the job's best controller as C sources
// (GET /api/jobs/{id}/export, a zip). Shown for #/jobs/N.
import { api, downloadFile } from "./api.js";
import { bus, catalog, jobs } from "./store.js";
import { h, $, fmt } from "./util.js";
import { themed, axisColors, observeChart, PLOT_CONFIG, parallelFigure, logAxis } from "./plots.js";

// Parallel coordinates: how many axes (the most important parameters, then the cost) and lines
// (the best candidates) by default; the chooser offers the others.
const AXES_CHOICES = [6, 10, 0]; // 0: every parameter
const LINES_CHOICES = [50, 150, 500, 0]; // 0: every kept candidate
const DEFAULT_AXES = 6;
const DEFAULT_LINES = 150;

export class AnalysisView {
  constructor() {
    this.card = $("#analysis-card");
    this.jobId = null;
    this.data = null;
  }

  init() {
    bus.on("job-shown", (id) => this.show(id));
    bus.on("jobs", () => this.renderExport());
    // Export controller (C): a completed job's best parameters as a zip of C sources
    this.exportButton = h("button", { type: "button", id: "analysis-export-c", class: "small" }, "Export controller (C)");
    this.exportButton.addEventListener("click", () => this.exportController());
    $("#analysis-close").before(this.exportButton);
    this.exportError = h("div", { id: "analysis-export-error", class: "form-errors", role: "alert", hidden: true });
    $("#analysis-status").before(this.exportError);
    bus.on("theme", () => { if (this.data) this.draw(); });
    $("#analysis-slice-param").addEventListener("change", () => this.drawSlice());
    this.axesSelect = h("select", { id: "analysis-pc-axes" }, AXES_CHOICES.map((n) =>
      h("option", { value: n, selected: n === DEFAULT_AXES }, n ? `the ${n} most important parameters` : "every parameter")));
    this.linesSelect = h("select", { id: "analysis-pc-lines" }, LINES_CHOICES.map((n) =>
      h("option", { value: n, selected: n === DEFAULT_LINES }, n ? `the best ${n}` : "every candidate")));
    for (const select of [this.axesSelect, this.linesSelect]) select.addEventListener("change", () => { if (this.data) this.drawParcoords(); });
    $("#analysis-parcoords").closest(".chart-box").before(h("p", { class: "hint", id: "analysis-pc-controls" },
      h("label", { for: "analysis-pc-axes" }, "Axes: "), this.axesSelect, " ",
      h("label", { for: "analysis-pc-lines" }, "lines: "), this.linesSelect,
      h("span", { id: "analysis-pc-order" }, "")));
    $("#analysis-close").addEventListener("click", () => { location.hash = "#/optimize"; });
    for (const id of ["#analysis-parcoords", "#analysis-slice", "#analysis-importance"]) observeChart($(id));
  }

  hide() {
    this.card.hidden = true;
    this.jobId = null;
  }

  /** The export button: enabled for a completed job with best parameters, else disabled saying why. */
  renderExport() {
    const button = this.exportButton;
    if (!button || this.exporting) return;
    const job = this.jobId === null ? null : jobs.get(this.jobId);
    const why = !job ? "the job is not loaded yet"
      : job.status === "queued" || job.status === "running" ? `job #${job.id} is ${job.status}: it must finish first`
        : job.status !== "completed" ? `job #${job.id} is ${job.status}: only a completed job's best is exported`
          : !job.best_params ? `job #${job.id} has no best parameters` : null;
    button.disabled = Boolean(why);
    button.title = why ? `Nothing to export: ${why}.`
      : `Download job #${job.id}'s best controller as C sources (zip), with the job's profile and options`;
  }

  async exportController() {
    const id = this.jobId;
    if (id === null) return;
    const button = this.exportButton;
    const status = $("#analysis-status");
    this.exportError.hidden = true;
    this.exportError.replaceChildren();
    this.exporting = true;
    button.disabled = true;
    status.textContent = `Exporting job #${id}'s controller…`;
    try {
      const name = await downloadFile(`api/jobs/${id}/export`, `helitune_job_${id}.zip`);
      status.textContent = `Saved ${name}: job #${id}'s best controller as C sources.`;
    } catch (err) {
      status.textContent = "";
      this.exportError.replaceChildren(h("p", {}, `Export of job #${id} failed: ${err.message}`));
      this.exportError.hidden = false;
    } finally {
      this.exporting = false;
      this.renderExport();
    }
  }

  async show(id) {
    this.jobId = id;
    this.ranking = null; // the parameters by importance, once GET .../importance answers
    this.card.hidden = false;
    this.exportError.hidden = true;
    this.exportError.replaceChildren();
    this.renderExport();
    $("#analysis-title").textContent = `Job #${id}: every evaluated candidate`;
    const base = `api/jobs/${id}`;
    $("#analysis-exports").replaceChildren(
      h("a", { href: `${base}/history?format=csv`, download: `job-${id}-history.csv` }, "history CSV"),
      h("a", { href: `${base}/history`, download: `job-${id}-history.json` }, "history JSON"),
      h("a", { href: `${base}/evaluations?format=csv`, download: `job-${id}-evaluations.csv` }, "evaluations CSV"),
      h("a", { href: `${base}/evaluations`, download: `job-${id}-evaluations.json` }, "evaluations JSON"));
    const status = $("#analysis-status");
    status.textContent = "Loading the evaluations…";
    try {
      const data = await api.get(`${base}/evaluations`);
      if (this.jobId !== id) return;
      this.data = data;
      status.textContent = data.stored
        ? `${data.stored} candidates kept of ${data.nfev} evaluated${data.stored < data.nfev ? ` (the first ${data.cap}, the cap)` : ""}.`
        : "No evaluated candidates kept for this job yet.";
      const select = $("#analysis-slice-param");
      if (!select.options.length) select.replaceChildren(...data.parameters.map((p) => h("option", { value: p }, p)));
      this.showRacing(id);
      this.draw();
      this.loadImportance(id);
    } catch (err) {
      status.textContent = `Could not load the evaluations: ${err.message}`;
    }
  }

  /** The run's racing setting and how many of its evaluations came back as lower bounds. */
  async showRacing(id) {
    const line = $("#analysis-racing");
    let job = jobs.get(id);
    if (!job || job.racing === undefined) {
      try { job = await api.get(`api/jobs/${id}`); } catch { line.textContent = ""; return; }
      if (this.jobId !== id) return;
    }
    const kept = (this.data.raced || []).filter(Boolean).length;
    line.dataset.racing = job.racing ? "on" : "off";
    line.dataset.raced = kept;
    const algorithm = catalog.algorithms.find((a) => a.name === job.request?.algorithm);
    if (!job.racing) {
      line.textContent = job.request?.racing === false ? "Racing off: every candidate was simulated to the end."
        : `Racing asked, but ${algorithm?.label ?? job.request?.algorithm} ` +
          `${algorithm?.race_rule ?? "does not race"}; every candidate was simulated to the end.`;
      return;
    }
    line.textContent = `Racing on (exact: the same result as without): ${job.nraced ?? 0} of ${job.nfev} evaluations ` +
      `stopped early, ${kept} of them among the kept candidates; their costs are lower bounds (≥ in the slice, ` +
      "left out of the importance).";
  }

  draw() {
    this.drawParcoords();
    this.drawSlice();
  }

  /** The parameters shown as axes: the most important first (the service's importance, or
   * until it answers the candidates' |correlation| with log cost), in the job's order. */
  axisNames() {
    const { params, cost, parameters } = this.data;
    const wanted = Number(this.axesSelect.value) || parameters.length;
    let ranked = this.ranking;
    if (!ranked) {
      const logc = cost.map((c) => Math.log10(Math.max(c, 1e-12)));
      const corr = parameters.map((name, k) => {
        const xs = params.map((p) => p[k]);
        const mx = xs.reduce((a, b) => a + b, 0) / xs.length; const my = logc.reduce((a, b) => a + b, 0) / logc.length;
        let sxy = 0; let sxx = 0; let syy = 0;
        xs.forEach((x, i) => { sxy += (x - mx) * (logc[i] - my); sxx += (x - mx) ** 2; syy += (logc[i] - my) ** 2; });
        return [name, sxx > 0 && syy > 0 ? Math.abs(sxy) / Math.sqrt(sxx * syy) : 0];
      });
      ranked = corr.sort((a, b) => b[1] - a[1]).map((p) => p[0]);
    }
    const chosen = new Set(ranked.slice(0, wanted));
    return { names: parameters.filter((p) => chosen.has(p)), by: this.ranking ? "importance" : "correlation with log10 RMSE" };
  }

  drawParcoords() {
    const { params, cost, parameters } = this.data;
    const el = $("#analysis-parcoords");
    const wantedLines = Number(this.linesSelect.value) || cost.length;
    const order = cost.map((c, i) => [c, i]).filter((p) => Number.isFinite(p[0])).sort((a, b) => a[0] - b[0])
      .slice(0, wantedLines).map((p) => p[1]);
    if (!order.length) { window.Plotly.purge(el); el.dataset.lines = 0; return; }
    const { names, by } = this.axisNames();
    const axes = names.map((name) => { const k = parameters.indexOf(name); return { name, values: order.map((i) => params[i][k]) }; });
    axes.push({ name: "RMSE [rad]", values: order.map((i) => cost[i]), format: (v) => Number(v).toPrecision(3) });
    const figure = parallelFigure(axes, order.map((i) => cost[i]));
    window.Plotly.react(el, figure.traces, figure.layout, PLOT_CONFIG);
    el.dataset.dimensions = axes.length;
    el.dataset.lines = order.length;
    el.dataset.axes = axes.map((a) => a.name).join(",");
    el.setAttribute("aria-label", `Parallel coordinates of the best ${order.length} of ${cost.length} candidates on ` +
      `${names.length} parameters (${names.join(", ")}) and the RMSE`);
    $("#analysis-pc-order").textContent = ` (axes: the ${names.length === parameters.length ? "" : "most important "}` +
      `parameters by ${by}; each axis from its lowest to its highest value among the lines drawn)`;
  }

  drawSlice() {
    if (!this.data) return;
    const name = $("#analysis-slice-param").value;
    const k = this.data.parameters.indexOf(name);
    const axes = axisColors();
    const raced = this.data.raced || this.data.cost.map(() => false); // a raced cost is a lower bound
    // `scatter` (SVG), not `scattergl`: WebGL cannot start under the service's CSP
    window.Plotly.react($("#analysis-slice"), [{
      type: "scatter", mode: "markers", x: this.data.params.map((p) => p[k]), y: this.data.cost,
      text: raced.map((r) => (r ? "≥ " : "")), customdata: raced.map((r) => (r ? " (raced: a lower bound)" : "")),
      marker: {
        size: 4, color: this.data.iteration, colorscale: "Blues", showscale: true, colorbar: { title: { text: "iteration" } },
        symbol: raced.map((r) => (r ? "triangle-up-open" : "circle")),
      },
      hovertemplate: `${name} %{x:.4g}<br>RMSE %{text}%{y:.4g} rad%{customdata}<extra></extra>`,
    }], {
      ...themed(), margin: { l: 64, r: 16, t: 10, b: 44 }, uirevision: name,
      xaxis: { title: { text: name }, ...axes }, yaxis: logAxis(this.data.cost, { title: { text: "cost (RMSE) [rad]" }, ...axes }),
    }, PLOT_CONFIG);
    $("#analysis-slice").dataset.points = this.data.cost.length;
  }

  async loadImportance(id) {
    const note = $("#analysis-importance-note");
    note.textContent = "Computing the importance…";
    try {
      const result = await api.get(`api/jobs/${id}/importance`);
      if (this.jobId !== id) return;
      const sorted = [...result.importances].sort((a, b) => a.importance - b.importance);
      this.ranking = [...sorted].reverse().map((i) => i.name);
      if (this.data) this.drawParcoords(); // the axes: the most important parameters
      window.Plotly.react($("#analysis-importance"), [{
        type: "bar", orientation: "h", x: sorted.map((i) => i.importance), y: sorted.map((i) => i.name),
        error_x: { type: "data", array: sorted.map((i) => i.std), visible: true },
        hovertemplate: "%{y}: %{x:.3f}<extra></extra>",
      }], {
        ...themed(), margin: { l: 120, r: 16, t: 10, b: 44 },
        xaxis: { title: { text: "importance (share)" }, rangemode: "tozero", ...axisColors() }, yaxis: { automargin: true, ...axisColors() },
      }, PLOT_CONFIG);
      $("#analysis-importance").dataset.bars = sorted.length;
      note.textContent = `${result.method}; fitted on ${result.n} candidates, R² ${fmt(result.r2, 3)}.`;
    } catch (err) {
      note.textContent = `No importance: ${err.message}`;
      window.Plotly.purge($("#analysis-importance"));
    }
  }
}
