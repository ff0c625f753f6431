// Campaign tab: launch a campaign (with a time estimate measured by the service), watch it per
// algorithm over WS /ws/campaigns/{id}, and read its statistics: box plots of the final costs,
// Fig. 8 (mean best-so-far with the interquartile band), Friedman ranks, Wilcoxon / Mann-Whitney.
import { api, ApiError, openSocket } from "./api.js";
import { bus, catalog, costChoiceLabels, profileByName } from "./store.js";
import { CostForm } from "./cost-form.js";
import { OptionsForm, fillProfileSelect } from "./options-form.js";
import { h, $, fmt, fmtSeconds, debounce, statusBadge, PALETTE, DASHES } from "./util.js";
import { convergenceLayout, PLOT_CONFIG } from "./plots.js";
import { route, navigate, updateRoute } from "./router.js";

const NUMBER_FIELDS = ["runs", "iterations", "population", "seed"];

function colorOf(k) { return PALETTE[k % PALETTE.length]; }

/** "#rrggbb" at opacity a, for the Fig. 8 bands. */
function translucent(hex, a) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${a})`;
}

function table(id, caption, head, rows) {
  return h("div", { class: "table-wrap" }, h("table", { class: "data-table", id },
    h("caption", { class: "visually-hidden" }, caption),
    h("thead", {}, h("tr", {}, head.map((t, i) => h("th", { scope: "col", class: i ? "num" : "" }, t)))),
    h("tbody", {}, rows.map((r) => h("tr", {}, r.map((c, i) => (i ? h("td", { class: "num" }, c) : h("th", { scope: "row" }, c))))))));
}

export class CampaignTab {
  constructor() {
    this.form = $("#campaign-form");
    this.current = null; // the campaign shown (CampaignPublic)
    this.socket = null;
    this.tablesFor = null; // completed count the tables were fetched for
    this.tablesBusy = false;
    this.shown = false;
    this.hyperInputs = new Map(); // "alg.name" -> input
    this.estimateSoon = debounce(() => this.estimate(), 600);
    this.listSeq = 0; // the newest loadList wins (a link, the select, a final update)
    this.showSeq = 0; // the newest show wins
    this.firstLoad = false; // the first list load is queued (a link's route may name the campaign)
  }

  init() {
    const algos = $("#cf-algorithms");
    algos.replaceChildren(...catalog.algorithms.map((a, i) => h("label", { class: "check" },
      h("input", { type: "checkbox", name: "algorithm", value: a.name, id: `cf-alg-${a.name}`, checked: i < 2 }),
      ` ${a.label}`)));
    this.cost = new CostForm($("#campaign-cost-fields"), catalog.costFields, {
      prefix: "cf", choiceLabels: costChoiceLabels(), onChange: () => this.estimateSoon(),
    });
    fillProfileSelect($("#cf-profile"), catalog.profiles);
    this.options = new OptionsForm($("#campaign-options"), catalog.options, {
      prefix: "campaign", summary: $("#campaign-options-summary"), onChange: () => this.estimateSoon(),
    });
    const profileChanged = () => this.options.setProfile(profileByName($("#cf-profile").value));
    $("#cf-profile").addEventListener("change", profileChanged);
    profileChanged();
    this.renderHyperparameters();
    algos.addEventListener("change", () => this.renderHyperparameters());
    this.form.addEventListener("input", () => this.estimateSoon());
    this.form.addEventListener("submit", (e) => { e.preventDefault(); this.start(); });
    $("#cf-estimate").addEventListener("click", () => this.estimate());
    // choosing a campaign is a step of the history, and its link: #/campaigns/N
    $("#cp-select").addEventListener("change", () => {
      const id = Number($("#cp-select").value);
      if (id) { updateRoute(`campaigns/${id}`, {}, { push: true }); this.show(id); }
    });
    $("#cp-refresh").addEventListener("click", () => this.loadList());
    $("#cp-cancel").addEventListener("click", () => this.cancel());
    bus.on("campaign-show", (id) => navigate(`#/campaigns/${id}`)); // from the Compare tab
    // the tab's plain route: the campaign shown is named in the link (once loaded, by show())
    const plain = () => { if (this.current && !this.firstLoad) updateRoute(`campaigns/${this.current.id}`); };
    route("/campaign", "campaign", plain);
    route("/campaigns", "campaign", plain);
    route("/campaigns/:id", "campaign", ({ id }) => this.fromRoute(id));
  }

  /** #/campaigns/N: the Campaign tab with campaign N selected (or a line saying it does not exist). */
  fromRoute(text) {
    const id = Number(text);
    if (!Number.isInteger(id) || id < 1) {
      this.requested = undefined;
      $("#cp-status").textContent = `"${text}" in the link is not a campaign number (#/campaigns/1, #/campaigns/2, …).`;
      this.loadError = true;
      return;
    }
    this.requested = id;
    if (this.shown && !this.firstLoad) this.loadList(id);
  }

  onShow() {
    if (!this.shown) {
      this.shown = true;
      // after the route's handler (dispatch shows the tab first): a link's campaign is the one loaded
      this.firstLoad = true;
      queueMicrotask(() => { this.firstLoad = false; this.loadList(this.requested); this.estimate(); });
    }
    for (const id of ["#cp-box", "#cp-fig8"]) if (window.Plotly && $(id).data) window.Plotly.Plots.resize($(id));
  }

  // ------------------------------------------------------------ the form
  algorithms() {
    return [...this.form.querySelectorAll("input[name=algorithm]:checked")].map((el) => el.value);
  }

  renderHyperparameters() {
    const box = $("#cf-hyper");
    const previous = new Map([...this.hyperInputs].map(([k, input]) => [k, input.value]));
    this.hyperInputs.clear();
    const groups = this.algorithms().map((name) => {
      const info = catalog.algorithms.find((a) => a.name === name);
      if (!info?.hyperparameters.length) return null;
      return h("fieldset", { class: "cf-hyper-alg" }, h("legend", {}, info.label),
        info.hyperparameters.map((hp) => {
          const key = `${name}.${hp.name}`;
          const id = `cf-hp-${name}-${hp.name}`;
          const input = h("input", { id, type: "number", step: hp.kind === "int" ? "1" : "any", min: hp.low, max: hp.high,
            value: previous.get(key) ?? hp.default, title: `${hp.description}. Default ${hp.default}, [${hp.low}, ${hp.high}].` });
          input.dataset.default = hp.default;
          this.hyperInputs.set(key, input);
          return h("div", { class: "field" }, h("label", { for: id }, hp.name), input);
        }));
    }).filter(Boolean);
    box.replaceChildren(...(groups.length ? groups : [h("p", { class: "muted" }, "No hyperparameters.")]));
  }

  body() {
    const f = this.form.elements;
    const body = {
      algorithms: this.algorithms(), profile: f.profile.value, cost: this.cost.values(),
      bound_policy: f.bound_policy.value, options: this.options.values(), label: f.label.value.trim() || null,
      hyperparameters: {},
    };
    for (const name of NUMBER_FIELDS) {
      const raw = f[name].value.trim();
      if (raw !== "") body[name] = Number.isFinite(Number(raw)) ? Number(raw) : raw; // the API names a bad value
    }
    if (body.seed === undefined) body.seed = null;
    for (const [key, input] of this.hyperInputs) {
      const [alg, name] = key.split(".");
      if (!body.algorithms.includes(alg)) continue; // the service refuses settings of an algorithm not run
      if (input.value.trim() !== "" && Number(input.value) !== Number(input.dataset.default)) {
        (body.hyperparameters[alg] ??= {})[name] = Number(input.value);
      }
    }
    return body;
  }

  clearErrors() {
    for (const el of this.form.querySelectorAll(".field-error")) el.textContent = "";
    for (const el of this.form.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
    this.cost?.clearErrors();
    $("#campaign-form-errors").hidden = true;
  }

  showErrors(err, what) {
    const messages = [];
    for (const { field, msg } of (err instanceof ApiError ? err.fields : [])) {
      const el = this.form.querySelector(`[data-error-for="${field[0]}"]`);
      if (el) el.textContent = msg;
      this.form.elements[field[0]]?.setAttribute?.("aria-invalid", "true");
      if (field[0] === "options" && field[1]) this.options.showError(field[1], msg);
      if (field[0] === "cost" && field[1]) this.cost.showError(field[1], msg);
      messages.push(msg);
    }
    if (!messages.length) messages.push(err.message || String(err));
    const box = $("#campaign-form-errors");
    box.replaceChildren(h("p", {}, what), h("ul", {}, messages.map((m) => h("li", {}, m))));
    box.hidden = false;
  }

  async estimate() {
    if (!this.shown) return; // each estimate measures on the server: only for a user looking at it
    const out = $("#cf-estimate-text");
    const body = this.body();
    if (!body.algorithms.length) { out.textContent = "Choose at least one algorithm."; return; }
    const asked = JSON.stringify(body);
    this.estimateAsked = asked;
    out.textContent = "Measuring this machine's throughput…";
    try {
      const e = await api.post("api/campaign-estimate", body);
      if (this.estimateAsked !== asked) return; // a newer form state is being estimated
      this.clearErrors();
      out.dataset.seconds = e.seconds;
      out.textContent = `Estimated time: ${e.text}.`;
    } catch (err) {
      if (this.estimateAsked !== asked) return;
      delete out.dataset.seconds;
      out.textContent = "No estimate: the settings are refused (see below).";
      this.showErrors(err, "These settings would be refused:");
    }
  }

  async start() {
    this.clearErrors();
    const status = $("#cf-status");
    const button = $("#cf-start");
    button.disabled = true;
    status.textContent = "Starting the campaign…";
    try {
      const campaign = await api.post("api/campaigns", this.body());
      status.textContent = `Campaign #${campaign.id} started: ${campaign.planned} runs.`;
      await this.loadList(campaign.id);
    } catch (err) {
      status.textContent = "";
      this.showErrors(err, "The campaign was not started:");
    } finally {
      button.disabled = false;
    }
  }

  // ------------------------------------------------------------ the campaigns
  async loadList(select) {
    const status = $("#cp-status");
    const seq = ++this.listSeq;
    try {
      const { items } = await api.get("api/campaigns?limit=100");
      if (seq !== this.listSeq) return; // a newer load is on its way
      const sel = $("#cp-select");
      sel.replaceChildren(...(items.length ? items.map((c) => h("option", { value: c.id },
        `#${c.id} ${c.label || c.config.algorithms.join(", ")} (${c.status})`))
        : [h("option", { value: "" }, "no campaigns yet")]));
      sel.disabled = !items.length;
      const id = select ?? (this.current && items.some((c) => c.id === this.current.id) ? this.current.id : items[0]?.id);
      if (id) { sel.value = String(id); await this.show(id); } else this.render(null);
      this.requested = undefined; // a link's campaign is shown; later loads keep the one chosen
    } catch (err) {
      status.textContent = `Could not load campaigns: ${err.message}`;
    }
  }

  async show(id) {
    const seq = ++this.showSeq;
    this.socket?.close();
    this.socket = null;
    this.tablesFor = null;
    this.tables = null;
    let campaign;
    try {
      campaign = await api.get(`api/campaigns/${id}`);
    } catch (err) {
      if (seq !== this.showSeq) return;
      $("#cp-status").textContent = err.status === 404 ? `Campaign #${id} does not exist.` : `Could not load campaign #${id}: ${err.message}`;
      this.loadError = true;
      this.render(null, { missing: true });
      return;
    }
    if (seq !== this.showSeq) return; // another campaign was chosen meanwhile
    // a load error's text goes once a campaign loads; any other (a cancel's confirmation) stays
    if (this.loadError) $("#cp-status").textContent = "";
    this.loadError = false;
    this.render(campaign);
    updateRoute(`campaigns/${id}`); // the link names what is shown (only while this tab is)
    if (this.current.status === "running") {
      this.socket = openSocket(`ws/campaigns/${id}`, {
        onMessage: (m) => {
          if (m.type === "error" || this.current?.id !== id) return;
          this.render(m.campaign);
          if (m.type === "final") { this.socket?.close(); this.loadList(id); }
        },
      });
    }
  }

  async cancel() {
    if (!this.current) return;
    const status = $("#cp-status");
    try {
      this.render(await api.del(`api/campaigns/${this.current.id}`));
      status.textContent = `Campaign #${this.current.id} cancelled; its finished runs stay.`;
    } catch (err) {
      status.textContent = `Could not cancel: ${err.message}`;
    }
  }

  // ------------------------------------------------------------ rendering
  render(c, { missing = false } = {}) {
    this.current = c;
    const view = $("#cp-view");
    view.hidden = !c;
    $("#cp-empty").hidden = Boolean(c) || missing;
    if (!c) return;
    view.dataset.campaignId = c.id;
    view.dataset.status = c.status;
    view.dataset.completed = c.completed;
    $("#cp-head").replaceChildren(statusBadge(c.status === "running" ? "running" : c.status === "failed" ? "failed"
      : c.status), ` #${c.id} ${c.label || ""} · ${c.completed} of ${c.planned} runs completed` +
      (c.active ? `, ${c.active} active` : "") + ` · ${c.config.iterations} iterations × population ` +
      `${c.config.population} · ${c.config.profile} profile · ${c.cost}` + (c.message ? ` · ${c.message}` : ""));
    $("#cp-cancel").hidden = c.status !== "running";
    for (const [id, path] of [["#cp-report-md", "report?format=md"], ["#cp-report-html", "report?format=html"],
      ["#cp-bests-json", "bests?format=json"], ["#cp-bests-csv", "bests?format=csv"]]) {
      const a = $(id);
      a.href = `api/campaigns/${c.id}/${path}`;
      a.hidden = !c.completed;
    }
    this.renderProgress(c);
    this.renderBoxes(c);
    this.renderRuns(c);
    if (c.completed && this.tablesFor !== c.completed) this.loadTables(c);
    if (!c.completed) this.renderTables(null);
  }

  renderProgress(c) {
    const rows = c.algorithms.map((a) => {
      const bar = h("progress", { max: 1, value: a.progress, "aria-label": `${a.label} progress` });
      const best = a.best_job_id ? [h("button", { type: "button", class: "small", "data-job": a.best_job_id,
        onclick: () => bus.emit("tune-load-job", a.best_job_id), "aria-label": `Open ${a.label}'s best in Tune` }, "Tune"),
      h("button", { type: "button", class: "small", onclick: () => bus.emit("viewer-load", { job_id: a.best_job_id }),
        "aria-label": `Show ${a.label}'s best in 3D` }, "3D")] : "—";
      return h("tr", { dataset: { algorithm: a.algorithm } },
        h("th", { scope: "row" }, a.label),
        h("td", {}, bar, ` ${Math.round(a.progress * 100)} %`),
        h("td", { class: "num cp-done" }, `${a.completed} / ${a.planned}`),
        h("td", { class: "num" }, `${a.running} running, ${a.queued} queued` + (a.failed ? `, ${a.failed} failed` : "")),
        h("td", { class: "num" }, fmt(a.best)), h("td", { class: "num" }, fmt(a.mean)),
        h("td", { class: "num" }, fmt(a.median)), h("td", { class: "num" }, fmt(a.std, 3)),
        h("td", { class: "actions-cell" }, best));
    });
    $("#cp-progress").replaceChildren(h("div", { class: "table-wrap" }, h("table", { class: "data-table", id: "cp-progress-table" },
      h("caption", { class: "visually-hidden" }, "Progress and final-cost statistics per algorithm"),
      h("thead", {}, h("tr", {}, ["Algorithm", "Progress", "Runs done", "Now", "Best", "Mean", "Median", "Std", "Best run"]
        .map((t, i) => h("th", { scope: "col", class: i >= 2 && i <= 7 ? "num" : "" }, t)))),
      h("tbody", {}, rows))));
  }

  /** The y axis's title with its unit: J = RMSE [rad], + lambda IACS / T with an effort weight. */
  costAxis(c, what) {
    const weighted = Number(c?.config?.cost?.effort_weight) > 0;
    return `${what} J = RMSE${weighted ? " + λ IACS / T" : ""} [rad]`;
  }

  renderBoxes(c) {
    if (!window.Plotly) return;
    const traces = c.algorithms.filter((a) => a.final_costs.length).map((a) => ({
      type: "box", name: `${a.label} (n = ${a.final_costs.length})`, y: a.final_costs, boxpoints: "all", jitter: 0.3,
      pointpos: 0, marker: { color: colorOf(c.algorithms.indexOf(a)), size: 6 }, line: { color: colorOf(c.algorithms.indexOf(a)) },
      hovertemplate: `%{y:.5g}<extra>${a.label}</extra>`,
    }));
    const box = $("#cp-box");
    box.dataset.points = traces.reduce((n, t) => n + t.y.length, 0);
    window.Plotly.react(box, traces, {
      ...convergenceLayout({ uirevision: "cp-box", showlegend: false }, !traces.length),
      xaxis: { visible: traces.length > 0 }, yaxis: { title: { text: this.costAxis(c, "final cost") }, type: "log", visible: traces.length > 0 },
    }, PLOT_CONFIG);
  }

  renderRuns(c) {
    // runs are numbered from 1 as a reader counts them (the API's run index is 0-based), and
    // each algorithm is named as the registry labels it
    const rows = c.runs.map((r) => h("tr", { id: `cp-run-${r.job_id}`, dataset: { status: r.status, run: r.run } },
      h("td", {}, this.label(r.algorithm)), h("td", { class: "num" }, String(r.run + 1)), h("td", { class: "num" }, `#${r.job_id}`),
      h("td", {}, statusBadge(r.status)), h("td", { class: "num" }, `${r.iteration} / ${c.config.iterations}`),
      h("td", { class: "num" }, fmt(r.best_cost)),
      h("td", { class: "actions-cell" }, r.best_cost === null ? "" : [
        h("button", { type: "button", class: "small", onclick: () => bus.emit("tune-load-job", r.job_id),
          "aria-label": `Open run ${r.run + 1} of ${this.label(r.algorithm)} in Tune` }, "Tune"),
        h("button", { type: "button", class: "small", onclick: () => bus.emit("viewer-load", { job_id: r.job_id }),
          "aria-label": `Show run ${r.run + 1} of ${this.label(r.algorithm)} in 3D` }, "3D")])));
    // a header is aligned as its column's values are (numbers to the right)
    const NUMERIC = new Set(["Run", "Job", "Iteration", "Best cost"]);
    $("#cp-runs").replaceChildren(h("div", { class: "table-wrap" }, h("table", { class: "data-table", id: "cp-runs-table" },
      h("caption", { class: "visually-hidden" }, "The campaign's runs (each a job)"),
      h("thead", {}, h("tr", {}, ["Algorithm", "Run", "Job", "Status", "Iteration", "Best cost", "Open"].map((t) =>
        h("th", { scope: "col", class: NUMERIC.has(t) ? "num" : "" }, t)))),
      h("tbody", {}, rows))));
  }

  async loadTables(c) {
    if (this.tablesBusy) return; // the answer re-checks the count
    this.tablesBusy = true;
    const wanted = c.completed;
    try {
      const tables = await api.get(`api/campaigns/${c.id}/tables`);
      if (this.current?.id !== c.id) return;
      this.tablesFor = wanted;
      this.renderTables(tables);
    } catch (err) {
      $("#cp-stats").replaceChildren(h("p", { class: "error-text" }, `Could not load the tables: ${err.message}`));
    } finally {
      this.tablesBusy = false;
      if (this.current?.id === c.id && this.current.completed !== this.tablesFor) this.loadTables(this.current);
    }
  }

  renderTables(t) {
    const stats = $("#cp-stats");
    const fig = $("#cp-fig8");
    stats.dataset.runs = t ? Object.values(t.runs_found).reduce((a, b) => a + b, 0) : 0;
    if (!t) {
      stats.replaceChildren(h("p", { class: "muted" }, "The statistics appear when the first run completes."));
      if (window.Plotly) window.Plotly.react(fig, [], convergenceLayout({ uirevision: "cp-fig8" }, true), PLOT_CONFIG);
      return;
    }
    this.renderFig8(t);
    const t7 = t.table7;
    const friedman = table("cp-friedman", "Friedman mean ranks", ["", ...t7.algorithms.map((a) => this.label(a))],
      [["mean rank (1 = best)", ...t7.mean_ranks.map((r) => fmt(r, 3))]]);
    const t6 = t.table6;
    const pairs = (r) => (r.wilcoxon_n ?? 0);
    const wilcoxon = t6.rows.length ? table("cp-wilcoxon", "Wilcoxon signed-rank and Mann-Whitney tests",
      ["comparison", "pairs n", "Wilcoxon statistic", "p two-sided", "p one-sided", "runs (n, m)", "Mann-Whitney p one-sided"],
      t6.rows.map((r) => [`${this.label(r.reference)} vs ${this.label(r.other)}`, pairs(r), fmt(r.wilcoxon_statistic, 3),
        fmt(r.wilcoxon_p_two_sided, 3), fmt(r.wilcoxon_p_less, 3),
        `${t.runs_found[r.reference]}, ${t.runs_found[r.other]}`, fmt(r.mannwhitney_p_less, 3)]))
      : h("p", { class: "muted" }, "One algorithm: nothing to compare.");
    const note = t.simulation_error ? h("p", { class: "warn", id: "cp-simulation-error" }, t.simulation_error) : null;
    stats.replaceChildren(
      h("h3", {}, `Friedman ranks over ${t7.blocks.length} complete run${t7.blocks.length === 1 ? "" : "s"}`),
      h("p", { class: "small muted" }, `χ² = ${fmt(t7.statistic, 4)}, p = ${fmt(t7.p_value, 3)}` + (t7.note ? ` (${t7.note})` : "")),
      friedman,
      h("h3", {}, `${this.label(t6.reference)} against each (paired by run index; Mann-Whitney on all runs)`),
      wilcoxon, ...(note ? [note] : []));
  }

  renderFig8(t) {
    if (!window.Plotly) return;
    const traces = [];
    const algs = Object.keys(t.fig8_band);
    algs.forEach((alg, k) => {
      const b = t.fig8_band[alg];
      const x = b.mean.map((_, i) => i + 1);
      const color = colorOf(this.current.config.algorithms.indexOf(alg));
      traces.push({ type: "scatter", mode: "lines", x, y: b.high, line: { width: 0 }, hoverinfo: "skip",
        showlegend: false, legendgroup: alg },
      { type: "scatter", mode: "lines", x, y: b.low, fill: "tonexty", fillcolor: translucent(color, 0.18),
        line: { width: 0 }, hoverinfo: "skip", showlegend: false, legendgroup: alg },
      { type: "scatter", mode: "lines", x, y: b.mean, name: `${this.label(alg)} mean of ${b.runs}`, legendgroup: alg,
        line: { color, width: 2, dash: DASHES[k % DASHES.length] },
        hovertemplate: `iteration %{x}<br>mean best %{y:.4g}<extra>${this.label(alg)}</extra>` });
    });
    const fig = $("#cp-fig8");
    fig.dataset.traces = algs.length;
    window.Plotly.react(fig, traces, convergenceLayout({ uirevision: "cp-fig8", yaxis: { title: { text: this.costAxis(this.current, "best cost so far") },
      type: "log", exponentformat: "power" } }, !algs.length), PLOT_CONFIG);
  }

  label(alg) {
    return catalog.algorithms.find((a) => a.name === alg)?.label || alg;
  }
}
