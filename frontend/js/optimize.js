// Optimize tab: the job form, the jobs table and the live convergence chart.
import { api, ApiError, jobFieldLimits } from "./api.js";
import {
  bus, catalog, jobs, sortedJobs, jobTitle, watchHistory, historyOf, cancelJob, algorithmLabel, profileByName,
  costChoiceLabels,
} from "./store.js";
import { CostForm } from "./cost-form.js";
import { OptionsForm, fillProfileSelect } from "./options-form.js";
import {
  h, $, $$, fmt, fmtSeconds, secondsBetween, statusBadge, readNumberField, withoutField,
  ACTIVE_STATUSES, PALETTE, DASHES, SYMBOLS,
} from "./util.js";
import { convergenceLayout, observeChart, PLOT_CONFIG } from "./plots.js";
import { route, navigate } from "./router.js";

const STATUSES = ["queued", "running", "completed", "failed", "cancelled", "interrupted"];
const SELECTION_KEY = "helitune.chartJobs"; // the jobs overlaid on the chart survive a reload
// The jobs table's sort keys (nulls last whatever the direction).
const SORT_KEYS = {
  id: (j) => j.id,
  title: (j) => jobTitle(j).toLowerCase(),
  status: (j) => STATUSES.indexOf(j.status),
  progress: (j) => j.progress ?? 0,
  best: (j) => j.best_cost,
  elapsed: (j) => j.elapsed,
};
const NUMBER_FIELDS = [
  { name: "iterations", integer: true, required: true }, { name: "population", integer: true, required: true },
  { name: "seed", integer: true }, // empty: no seed (random)
];

/** What a job's status line says now (it follows the job until it ends). */
export function jobStatusLine(job, verb = "submitted") {
  const base = `Job #${job.id} ${verb}`;
  if (job.status === "running") return `${base}: running, ${Math.round(100 * (job.progress ?? 0))} %.`;
  if (job.status === "queued") return `${base}: queued.`;
  if (job.status === "completed") return `${base}: completed, best RMSE ${fmt(job.best_cost)} rad.`;
  if (job.status === "failed") return `${base}: failed${job.error ? ` (${job.error})` : ""}.`;
  return `${base}: ${job.status}.`;
}

const FORM_FIELDS = ["algorithm", "iterations", "population", "seed", "bound_policy", "label", "profile"];

export class OptimizeTab {
  constructor() {
    this.form = $("#job-form");
    this.algoSelect = $("#f-algorithm");
    this.hyperBox = $("#hyper-fields");
    this.selected = new Set(); // job ids overlaid on the chart
    this.autoSelected = false;
    this.rows = new Map(); // id -> {tr, cells...}
    this.chart = $("#conv-chart");
    this.chartPending = false;
    this.hyperInputs = new Map();
    this.sort = { key: "id", dir: -1 };
    this.filters = { status: "", algorithm: "", label: "" };
    this.followers = new Map(); // status line element -> {id, verb}: lines that follow a job
    this.currentJob = null; // the job a #/jobs/N link named
    this.limits = {};
  }

  init() {
    // Algorithms
    this.algoSelect.replaceChildren(...catalog.algorithms.map((a) =>
      h("option", { value: a.name }, `${a.label} (${a.year})`)));
    this.algoSelect.disabled = false;
    this.algoSelect.addEventListener("change", () => this.renderAlgorithm());
    // The cost: a field per GET /api/cost-fields
    this.cost = new CostForm($("#job-cost-fields"), catalog.costFields, {
      prefix: "f", errorId: (name) => `err-${name}`, choiceLabels: costChoiceLabels(), onChange: () => this.renderCost(),
    });
    this.options = new OptionsForm($("#job-options"), catalog.options, {
      prefix: "job", summary: $("#job-options-summary"),
    });
    fillProfileSelect($("#f-profile"), catalog.profiles);
    $("#f-profile").addEventListener("change", () => this.profileChanged());
    this.profileChanged();
    this.renderCost();
    this.renderAlgorithm();
    $("#start-job").disabled = false;
    this.form.addEventListener("submit", (event) => { event.preventDefault(); this.submit(); });
    for (const name of FORM_FIELDS) {
      this.form.elements[name]?.addEventListener("input", () => this.clearFieldError(name));
    }

    jobFieldLimits().then((limits) => { this.limits = limits; });
    this.setupTable();
    observeChart(this.chart);
    bus.on("jobs", () => { this.renderJobs(); this.renderFollowed(); });
    bus.on("history", (id) => { if (this.selected.has(id)) this.scheduleChart(); });
    bus.on("theme", () => this.scheduleChart());
    bus.on("tune-load-job", (id) => navigate(`#/tune?job=${id}`));
    route("/optimize", "optimize", () => this.showJob(null));
    route("/jobs", "optimize", () => this.showJob(null));
    route("/jobs/:id", "optimize", ({ id }) => this.showJob(Number(id)));
    this.renderJobs();
    this.drawChart();
    // Keep the elapsed column of running jobs ticking.
    setInterval(() => this.tickElapsed(), 1000);
  }

  onShow() {
    if (window.Plotly && this.chart.data) window.Plotly.Plots.resize(this.chart);
  }

  // ------------------------------------------------------------ form
  renderAlgorithm() {
    const info = catalog.algorithms.find((a) => a.name === this.algoSelect.value);
    if (!info) return;
    $("#f-algorithm-info").textContent = `${info.reference}.` +
      (info.uses_paper_bounds ? " Gets Table 4 bounds under the paper policy." : " Gets [0, 200] under the paper policy.");
    const minPop = info.min_popsize ?? 2;
    const pop = $("#f-population");
    pop.min = minPop;
    $("#f-population-hint").textContent = `at least ${minPop}`;
    this.hyperInputs.clear();
    const fields = info.hyperparameters.map((hp) => {
      const id = `f-hp-${hp.name}`;
      const input = h("input", {
        id, name: `hp-${hp.name}`, type: "number", step: hp.kind === "int" ? "1" : "any",
        min: hp.low, max: hp.high, value: hp.default, inputmode: hp.kind === "int" ? "numeric" : "decimal",
        "aria-describedby": `${id}-hint ${id}-err`,
      });
      input.addEventListener("input", () => this.clearHyperError(hp.name));
      input.addEventListener("change", () => this.clearHyperError(hp.name));
      const err = h("p", { class: "field-error", id: `${id}-err` });
      this.hyperInputs.set(hp.name, { input, err, hp });
      return h("div", { class: "field" },
        h("label", { for: id }, hp.name),
        input,
        h("p", { class: "hint", id: `${id}-hint` },
          `${hp.description}. Default ${hp.default}, ${hp.kind} in [${hp.low}, ${hp.high}].`),
        err);
    });
    this.hyperBox.replaceChildren(...(fields.length ? fields : [h("p", { class: "muted" }, "No hyperparameters.")]));
    this.clearErrors();
  }

  /** The profile fills the model options (the user's other edits stay). */
  profileChanged() {
    const profile = profileByName($("#f-profile").value);
    this.options.setProfile(profile);
    $("#f-profile-hint").textContent = profile?.description || "";
    if (this.cost) this.renderCost();  // the robust cost is over the profile's scenarios
  }

  /** Say what the job will minimize: the service's own sentence (POST /api/cost), the `cost`
   * the job will carry, so the form and the job page never word it differently. */
  renderCost() {
    const summary = $("#f-cost-summary");
    const [problem] = this.cost.check();
    if (problem) {  // the service would answer 422: say so here, without asking
      this.costRequest?.abort();
      summary.textContent = `Cost: fix the ${problem.field[1].replaceAll("_", " ")} (${problem.msg}).`;
      return;
    }
    this.costRequest?.abort();
    const controller = new AbortController();
    this.costRequest = controller;
    const profile = encodeURIComponent($("#f-profile").value);
    api.post(`api/cost?profile=${profile}`, this.cost.values(), { signal: controller.signal }).then((answer) => {
      if (this.costRequest === controller) summary.textContent = `Cost: ${answer.description}.`;
    }).catch((err) => {
      if (err.name === "AbortError" || this.costRequest !== controller) return;
      summary.textContent = `Cost: not known (${err.message}).`;
    });
  }

  /** The form's number fields and hyperparameters checked against the limits the service
   * declares, all at once: [{field: [...], msg}] (empty when every field is fine). */
  check() {
    const problems = [];
    const f = this.form.elements;
    for (const { name, integer, required } of NUMBER_FIELDS) {
      const input = f[name];
      const limit = this.limits[name] || {};
      const { error } = readNumberField(input, {
        name, integer, required, min: input.min !== "" ? input.min : limit.minimum, max: input.max !== "" ? input.max : limit.maximum,
      });
      if (error) problems.push({ field: [name], msg: error });
    }
    for (const [name, { input, hp }] of this.hyperInputs) {
      // an empty or unreadable hyperparameter is refused, never sent as "use the default"
      const { error } = readNumberField(input, { name, integer: hp.kind === "int", min: hp.low, max: hp.high, required: true });
      if (error) problems.push({ field: ["hyperparameters", name], msg: `hyperparameters.${error}${/required/.test(error) ? ` (default ${hp.default})` : ""}` });
    }
    problems.push(...this.cost.check());
    for (const spec of this.options.specs.filter((sp) => sp.kind === "float" || sp.kind === "int")) {
      const { error } = readNumberField(this.options.inputs.get(spec.name), { name: spec.name, min: spec.low, max: spec.high, required: true });
      if (error) problems.push({ field: ["options", spec.name], msg: `options.${error}` });
    }
    return problems;
  }

  readNumber(input, opts = {}) {
    return readNumberField(input, { name: input.name, ...opts }).value;
  }

  body() {
    const f = this.form.elements;
    const hyperparameters = {};
    for (const [name, { input }] of this.hyperInputs) {
      const v = this.readNumber(input);
      if (v !== undefined) hyperparameters[name] = v;
    }
    const body = {
      algorithm: f.algorithm.value,
      hyperparameters,
      bound_policy: f.bound_policy.value,
      profile: f.profile.value,
      cost: this.cost.values(),
      options: this.options.values(),
      seed: this.readNumber(f.seed, { integer: true }) ?? null,
      label: f.label.value.trim() || null,
    };
    const iterations = this.readNumber(f.iterations, { integer: true });
    const population = this.readNumber(f.population, { integer: true });
    if (iterations !== undefined) body.iterations = iterations;
    if (population !== undefined) body.population = population;
    return body;
  }

  async submit() {
    this.clearErrors();
    const status = $("#job-form-status");
    this.followers.delete(status);
    const problems = this.check();
    if (problems.length) { // every field's problem at once, before anything is sent
      status.textContent = "";
      this.showApiError(new ApiError(422, "invalid fields", problems));
      return;
    }
    const button = $("#start-job");
    button.disabled = true;
    status.textContent = "Starting job…";
    try {
      const job = await api.post("api/jobs", this.body());
      jobs.set(job.id, jobs.get(job.id) ?? job); // the stream may have told us more already
      this.follow(job.id, "submitted", status);
      this.select(job.id, true);
      bus.emit("jobs", jobs);
    } catch (err) {
      status.textContent = "";
      this.showApiError(err);
    } finally {
      button.disabled = false;
    }
  }

  showApiError(err) {
    const box = $("#job-form-errors");
    const messages = [];
    let firstInvalid = null;
    const fields = err instanceof ApiError ? err.fields : [];
    for (const { field, msg } of fields) {
      let target = null;
      let [top, sub] = field;
      if (!top) {
        // No location: try a leading "name:" in the message.
        const m = /^([A-Za-z_][\w]*)\s*:/.exec(msg);
        if (m) top = m[1];
      }
      const path = field.join(".");
      // under the field: the message without the field's name (its label names it)
      const own = withoutField(withoutField(msg, path), sub ?? top ?? "");
      if (top === "hyperparameters" && sub && this.hyperInputs.has(sub)) {
        const { input, err: el } = this.hyperInputs.get(sub);
        el.textContent = own; input.setAttribute("aria-invalid", "true"); target = input;
      } else if (top && this.hyperInputs.has(top)) {
        const { input, err: el } = this.hyperInputs.get(top);
        el.textContent = withoutField(msg, top); input.setAttribute("aria-invalid", "true"); target = input;
      } else if (top === "cost" && sub && this.cost.showError(sub, own)) {
        target = this.cost.inputs.get(sub);
      } else if (top === "options" && sub && this.options.showError(sub, own)) {
        $("#job-options-details").open = true;
        target = this.options.inputs.get(sub);
      } else if (top && this.options.inputs.has(top) && this.options.showError(top, withoutField(msg, top))) {
        $("#job-options-details").open = true;
        target = this.options.inputs.get(top);
      } else {
        const el = this.form.querySelector(`[data-error-for="${top}"]`);
        if (el) {
          el.textContent = withoutField(msg, top);
          const input = this.form.elements[top];
          if (input && input.setAttribute) { input.setAttribute("aria-invalid", "true"); target = input; }
        }
      }
      firstInvalid ??= target;
      // in the summary: the field named once ("iterations: ...", never "iterations: iterations: ...")
      const line = !path || msg.startsWith(`${path}:`) || msg.startsWith(`${field.at(-1)}:`) ? msg : `${path}: ${msg}`;
      if (!messages.includes(line)) messages.push(line);
    }
    if (!messages.length) messages.push(err.message || String(err));
    box.replaceChildren(h("p", {}, "The job was not started:"),
      h("ul", {}, messages.map((m) => h("li", {}, m))));
    box.hidden = false;
    firstInvalid?.focus();
  }

  clearFieldError(name) {
    const el = this.form.querySelector(`[data-error-for="${name}"]`);
    if (el) el.textContent = "";
    this.form.elements[name]?.removeAttribute?.("aria-invalid");
  }

  clearHyperError(name) {
    const entry = this.hyperInputs.get(name);
    if (entry) { entry.err.textContent = ""; entry.input.removeAttribute("aria-invalid"); }
  }

  clearErrors() {
    for (const el of this.form.querySelectorAll(".field-error")) el.textContent = "";
    for (const el of this.form.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
    this.options?.clearErrors();
    this.cost?.clearErrors();
    const box = $("#job-form-errors");
    box.hidden = true;
    box.replaceChildren();
  }

  // ------------------------------------------------------------ status lines that follow a job
  /** Let `el` say what job `id` is doing until it ends ("submitted: running, 40 %" ... "completed"). */
  follow(id, verb, el) {
    this.followers.set(el, { id, verb });
    this.renderFollowed();
  }

  renderFollowed() {
    for (const [el, { id, verb }] of this.followers) {
      const job = jobs.get(id);
      if (!job) continue;
      el.textContent = verb === "cancel" ? (job.status === "cancelled" ? `Job #${job.id} cancelled.`
        : ACTIVE_STATUSES.has(job.status) ? `Job #${job.id}: cancellation requested; it stops after its current iteration.`
          : `Job #${job.id} ended before the cancellation: ${job.status}.`) : jobStatusLine(job, verb);
      if (!ACTIVE_STATUSES.has(job.status)) this.followers.delete(el);
    }
  }

  // ------------------------------------------------------------ jobs table
  setupTable() {
    const status = $("#jobs-filter-status");
    status.append(...STATUSES.map((s) => h("option", { value: s }, s)));
    $("#jobs-filter-algorithm").append(...catalog.algorithms.map((a) => h("option", { value: a.name }, a.label)));
    const refilter = () => {
      this.filters = { status: status.value, algorithm: $("#jobs-filter-algorithm").value, label: $("#jobs-filter-label").value.trim().toLowerCase() };
      this.renderJobs();
    };
    for (const id of ["#jobs-filter-status", "#jobs-filter-algorithm", "#jobs-filter-label"]) $(id).addEventListener("input", refilter);
    for (const th of $$("#jobs-table th[data-sort]")) {
      const key = th.dataset.sort;
      const button = h("button", { type: "button", class: "sort-button", "aria-label": `Sort by ${th.textContent}` },
        th.textContent, h("span", { class: "sort-mark", "aria-hidden": "true" }));
      button.addEventListener("click", () => {
        this.sort = { key, dir: this.sort.key === key ? -this.sort.dir : (key === "title" || key === "status" ? 1 : -1) };
        this.renderJobs();
      });
      th.replaceChildren(button);
    }
  }

  /** The jobs the filters let through, in the table's order. */
  visibleJobs() {
    const { status, algorithm, label } = this.filters;
    const list = sortedJobs().filter((j) => (!status || j.status === status)
      && (!algorithm || j.request?.algorithm === algorithm)
      && (!label || `${j.label ?? ""} ${jobTitle(j)}`.toLowerCase().includes(label)));
    const { key, dir } = this.sort;
    const value = SORT_KEYS[key];
    return list.sort((a, b) => {
      const va = value(a);
      const vb = value(b);
      if (va === vb) return b.id - a.id;
      if (va === null || va === undefined) return 1;
      if (vb === null || vb === undefined) return -1;
      return (va < vb ? -1 : 1) * dir;
    });
  }

  renderSortMarks() {
    for (const th of $$("#jobs-table th[data-sort]")) {
      const on = th.dataset.sort === this.sort.key;
      if (on) th.setAttribute("aria-sort", this.sort.dir > 0 ? "ascending" : "descending");
      else th.removeAttribute("aria-sort");
      const mark = th.querySelector(".sort-mark");
      if (mark) mark.textContent = on ? (this.sort.dir > 0 ? "\u2191" : "\u2193") : "";
    }
  }

  /** Which jobs start on the chart: the ones shown before the reload, plus those running. */
  initialSelection(list) {
    let stored = [];
    try { stored = JSON.parse(localStorage.getItem(SELECTION_KEY) || "[]"); } catch { stored = []; }
    const known = new Set(list.map((j) => j.id));
    const ids = Array.isArray(stored) ? stored.filter((id) => known.has(id)) : [];
    const active = list.filter((j) => ACTIVE_STATUSES.has(j.status)).slice(0, 6).map((j) => j.id);
    return [...new Set([...ids, ...active])];
  }

  select(id, on) {
    if (on) { this.selected.add(id); watchHistory(id); } else this.selected.delete(id);
    const row = this.rows.get(id);
    if (row) row.show.checked = on;
    localStorage.setItem(SELECTION_KEY, JSON.stringify([...this.selected]));
    this.scheduleChart();
  }

  /** #/jobs/N: the job's row marked, in view, and on the chart; null: no job named. */
  async showJob(id) {
    this.currentJob = id;
    for (const [rid, row] of this.rows) row.tr.classList.toggle("current", rid === id);
    if (id === null) { bus.emit("job-hidden"); return; }
    if (!jobs.has(id)) {
      try {
        const job = await api.get(`api/jobs/${id}`);
        jobs.set(job.id, job);
        bus.emit("jobs", jobs);
      } catch (err) {
        $("#jobs-status").textContent = err.status === 404 ? `Job #${id} does not exist.` : `Could not load job #${id}: ${err.message}`;
        return;
      }
    }
    if (!this.visibleJobs().some((j) => j.id === id)) { // the filters hid it: show it anyway
      for (const sel of ["#jobs-filter-status", "#jobs-filter-algorithm", "#jobs-filter-label"]) $(sel).value = "";
      this.filters = { status: "", algorithm: "", label: "" };
      this.renderJobs();
    }
    if (!this.selected.has(id)) this.select(id, true);
    const row = this.rows.get(id);
    row?.tr.classList.add("current");
    row?.tr.scrollIntoView({ block: "nearest" });
    bus.emit("job-shown", id);
  }

  renderJobs() {
    const all = sortedJobs();
    if (!this.autoSelected && all.length) {
      this.autoSelected = true;
      for (const id of this.initialSelection(all)) this.select(id, true);
    }
    const list = this.visibleJobs();
    const tbody = $("#jobs-body");
    const shown = new Set(list.map((j) => j.id));
    for (const [id, row] of this.rows) if (!shown.has(id)) row.tr.remove();
    if (!list.length) {
      tbody.querySelector("tr.empty")?.remove();
      tbody.append(h("tr", { class: "empty" }, h("td", { colspan: 8 },
        all.length ? "No job matches the filters." : "No jobs yet. Start one with the form.")));
    } else {
      tbody.querySelector("tr.empty")?.remove();
      let previous = null;
      for (const job of list) {
        let row = this.rows.get(job.id);
        if (!row) { row = this.makeRow(job); this.rows.set(job.id, row); }
        this.updateRow(row, job);
        const expected = previous ? previous.nextSibling : tbody.firstChild;
        if (expected !== row.tr) tbody.insertBefore(row.tr, expected);
        previous = row.tr;
      }
    }
    this.renderSortMarks();
    const active = all.filter((j) => ACTIVE_STATUSES.has(j.status)).length;
    const filtered = list.length !== all.length ? `, ${list.length} shown` : "";
    $("#jobs-count").textContent = `${all.length} job${all.length === 1 ? "" : "s"}, ${active} active${filtered}`;
    // Active jobs keep their history live.
    for (const id of this.selected) watchHistory(id);
    this.scheduleChart();
  }

  makeRow(job) {
    const show = h("input", { type: "checkbox", id: `show-job-${job.id}`, "aria-label": `Show job ${job.id} on the chart` });
    show.checked = this.selected.has(job.id);
    show.addEventListener("change", () => this.select(job.id, show.checked));
    const progress = h("progress", { max: 1, value: 0, "aria-hidden": "true" });
    const progressText = h("span", { class: "progress-text" });
    const cancel = h("button", { type: "button", class: "small danger", "aria-label": `Cancel job ${job.id}` }, "Cancel");
    cancel.addEventListener("click", () => this.cancel(job.id, cancel));
    const tune = h("button", { type: "button", class: "small", "aria-label": `Open job ${job.id}'s best in Tune` }, "Tune");
    tune.addEventListener("click", () => navigate(`#/tune?job=${job.id}`));
    const link = h("a", { href: `#/jobs/${job.id}`, "aria-label": `Job ${job.id}` }, String(job.id));
    const cells = {
      show: h("td", {}, show), id: h("td", {}, link), title: h("td", { class: "job-title" }), status: h("td", {}),
      progress: h("td", { class: "progress-cell" }, progress, progressText), best: h("td", { class: "num" }),
      elapsed: h("td", { class: "num" }), actions: h("td", { class: "actions-cell sticky-end" }, cancel, tune),
    };
    const tr = h("tr", { id: `job-row-${job.id}`, dataset: { jobId: job.id } }, Object.values(cells));
    tr.classList.toggle("current", job.id === this.currentJob);
    return { tr, cells, show, progress, progressText, cancel, tune };
  }

  updateRow(row, job) {
    row.tr.dataset.status = job.status;
    row.cells.title.replaceChildren(jobTitle(job), h("div", { class: "small muted job-cost" },
      `${job.request?.profile ?? "paper"} profile · ${job.cost ?? ""}`));
    row.cells.title.title = JSON.stringify(job.request);
    if (row.cells.status.dataset.status !== job.status) {
      row.cells.status.dataset.status = job.status;
      row.cells.status.replaceChildren(statusBadge(job.status));
      if (job.error) row.cells.status.append(h("div", { class: "small error-text" }, job.error));
    }
    const p = Math.max(0, Math.min(1, job.progress ?? 0));
    row.progress.value = p;
    const total = job.request?.iterations;
    row.progressText.textContent = `${Math.round(p * 100)} %` + (total ? ` (${job.iteration ?? 0}/${total})` : "");
    row.cells.best.textContent = fmt(job.best_cost);
    row.cells.elapsed.textContent = fmtSeconds(this.elapsedOf(job));
    const active = ACTIVE_STATUSES.has(job.status);
    row.cancel.hidden = !active;
    row.cancel.disabled = !active;
    row.tune.hidden = !job.best_params;
  }

  elapsedOf(job) {
    if (job.elapsed !== null && job.elapsed !== undefined && !ACTIVE_STATUSES.has(job.status)) return job.elapsed;
    if (job.status === "running") return secondsBetween(job.started_at, null) ?? job.elapsed;
    return job.elapsed ?? null;
  }

  tickElapsed() {
    for (const [id, row] of this.rows) {
      const job = jobs.get(id);
      if (job && job.status === "running") row.cells.elapsed.textContent = fmtSeconds(this.elapsedOf(job));
    }
  }

  async cancel(id, button) {
    button.disabled = true;
    const status = $("#jobs-status");
    status.textContent = `Cancelling job #${id}…`;
    try {
      await cancelJob(id);
      this.follow(id, "cancel", status);
    } catch (err) {
      status.textContent = `Could not cancel job #${id}: ${err.message}`;
      button.disabled = false;
    }
  }

  // ------------------------------------------------------------ chart
  scheduleChart() {
    if (this.chartPending) return;
    this.chartPending = true;
    requestAnimationFrame(() => { this.chartPending = false; this.drawChart(); });
  }

  drawChart() {
    if (!window.Plotly) return;
    const ids = [...this.selected].sort((a, b) => a - b);
    const traces = ids.map((id, i) => {
      const items = historyOf(id);
      const job = jobs.get(id);
      return {
        type: "scatter", mode: "lines+markers", name: `#${id} ${job ? algorithmLabel(job.request?.algorithm) : ""}`,
        legendgroup: `job-${id}`,
        x: items.map((it) => it.iteration), y: items.map((it) => it.best_cost),
        line: { color: PALETTE[i % PALETTE.length], dash: DASHES[i % DASHES.length], width: 2 },
        marker: { symbol: SYMBOLS[i % SYMBOLS.length], size: 5 },
        hovertemplate: "iteration %{x}<br>best RMSE %{y:.4g}<extra>%{fullData.name}</extra>",
      };
    });
    // Each job's population mean, behind a legend click (a diverged candidate's penalty puts it
    // far above the best): where racing stopped a candidate early, the mean counts a lower bound
    // of its cost, so that iteration's mean is itself a lower bound ("≥", an open triangle).
    const means = ids.map((id, i) => meanTrace(id, historyOf(id), PALETTE[i % PALETTE.length]));
    const points = traces.reduce((n, t) => n + t.x.length, 0);
    this.chart.dataset.points = points;
    this.chart.dataset.traces = traces.length;
    this.chart.dataset.boundMeans = means.reduce((n, t) => n + t.bounds, 0);
    $("#conv-empty").hidden = ids.length > 0;
    const last = Math.max(0, ...traces.map((t) => t.x.at(-1) ?? 0));
    window.Plotly.react(this.chart, [...traces, ...means.map((t) => t.trace)], convergenceLayout({}, !ids.length, last),
      PLOT_CONFIG);
  }
}

/** The population-mean trace of job `id` ({trace, bounds}: bounds = iterations whose mean is a
 * lower bound); hidden until its legend entry is clicked. */
export function meanTrace(id, items, color) {
  const bounds = items.filter((it) => it.mean_is_bound).length;
  const text = items.map((it) => (it.mean_is_bound
    ? `≥ ${fmt(it.mean_cost)} (lower bound: ${it.raced ?? 0} raced)` : fmt(it.mean_cost)));
  return {
    bounds,
    trace: {
      type: "scatter", mode: "lines+markers", visible: "legendonly", legendgroup: `job-${id}`,
      name: `#${id} population mean${bounds ? " (lower bound where raced)" : ""}`,
      x: items.map((it) => it.iteration), y: items.map((it) => it.mean_cost), text,
      line: { color, dash: "dot", width: 1 },
      marker: { size: 6, symbol: items.map((it) => (it.mean_is_bound ? "triangle-up-open" : "circle-open")) },
      hovertemplate: "iteration %{x}<br>population mean %{text}<extra>%{fullData.name}</extra>",
    },
  };
}
