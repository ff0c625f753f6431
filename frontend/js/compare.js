// Compare tab: convergence of finished jobs, best/mean RMSE per algorithm, campaign tables.
import { api, hasRoute } from "./api.js";
import { bus, catalog, sortedJobs, watchHistory, historyOf, algorithmLabel, jobTitle } from "./store.js";
import { h, $, fmt, fmtSeconds, icon, PALETTE, DASHES } from "./util.js";
import { convergenceLayout, observeChart, PLOT_CONFIG } from "./plots.js";
import { route, navigate, hashFor } from "./router.js";

// Opening Compare selects the latest few finished jobs started by hand, never a campaign's runs
// (a campaign has its own tab); a job finishing later, started by hand, is added.
const DEFAULT_SELECTED = 4;
/** A campaign's run (backend/campaigns.py labels its jobs "campaign N: alg run r"). */
export function isCampaignRun(job) {
  return /^campaign \d+:/.test(job?.label || "");
}

export class CompareTab {
  constructor() {
    this.selected = new Set();
    this.known = new Set(); // finished job ids already offered
    this.chart = $("#c-chart");
    this.pending = false;
    this.shown = false;
  }

  init() {
    bus.on("jobs", () => { if (this.shown) this.renderList(); });
    bus.on("history", (id) => { if (this.shown && this.selected.has(id)) this.scheduleChart(); });
    $("#c-all").addEventListener("click", () => { for (const j of this.finished()) this.selected.add(j.id); this.renderList(); });
    $("#c-none").addEventListener("click", () => { this.selected.clear(); this.renderList(); });
    $("#c-refresh").addEventListener("click", () => { this.renderList(); this.loadCampaigns(); });
    bus.on("theme", () => { if (this.shown) this.scheduleChart(); });
    observeChart(this.chart);
    route("/compare", "compare", (params, query) => this.fromRoute(query));
  }

  /** #/compare?jobs=3,5: exactly those jobs selected (every other finished job offered, unticked). */
  fromRoute(query) {
    const wanted = query.get("jobs");
    if (wanted === null) return;
    this.selected = new Set(wanted.split(",").map(Number).filter((n) => Number.isInteger(n) && n > 0));
    this.linked = true; // finished jobs are offered unticked, not added to the link's selection
    if (this.shown) this.renderList();
  }

  /** Keep the URL naming the selection (no history entry for each tick). */
  recordRoute() {
    if (document.body.dataset.tab !== "compare") return;
    const ids = [...this.selected].sort((a, b) => a - b);
    navigate(hashFor("compare", { jobs: ids.join(",") || undefined }), { replace: true });
  }

  onShow() {
    if (!this.shown) {
      this.shown = true;
      this.loadCampaigns();
    }
    this.renderList();
    if (window.Plotly && this.chart.data) window.Plotly.Plots.resize(this.chart);
  }

  finished() {
    return sortedJobs().filter((j) => j.status === "completed");
  }

  renderList() {
    const finished = this.finished();
    const fresh = finished.filter((j) => !this.known.has(j.id));
    const first = this.known.size === 0;
    for (const j of fresh) this.known.add(j.id);
    if (!this.linked) {
      const byHand = fresh.filter((j) => !isCampaignRun(j)).sort((a, b) => b.id - a.id);
      for (const j of first ? byHand.slice(0, DEFAULT_SELECTED) : byHand) this.selected.add(j.id);
    }
    const box = $("#c-jobs");
    if (!finished.length) {
      box.replaceChildren(h("p", { class: "muted" }, "No finished jobs yet. Start some on the Optimize tab."));
    } else {
      box.replaceChildren(h("ul", { class: "check-list" }, finished.map((j) => {
        const id = `c-job-${j.id}`;
        const cb = h("input", { type: "checkbox", id });
        cb.checked = this.selected.has(j.id);
        cb.addEventListener("change", () => {
          if (cb.checked) this.selected.add(j.id); else this.selected.delete(j.id);
          this.renderResults();
        });
        return h("li", {}, cb, h("label", { for: id }, `#${j.id} ${jobTitle(j)} · ${j.request?.iterations} it × ${j.request?.population} · RMSE ${fmt(j.best_cost)}`));
      })));
    }
    this.renderResults();
  }

  renderResults() {
    this.recordRoute();
    for (const id of this.selected) watchHistory(id);
    this.scheduleChart();
    this.renderTable();
  }

  scheduleChart() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => { this.pending = false; this.drawChart(); });
  }

  drawChart() {
    if (!window.Plotly) return;
    const jobsById = new Map(this.finished().map((j) => [j.id, j]));
    const ids = [...this.selected].filter((id) => jobsById.has(id)).sort((a, b) => a - b);
    // One trace, colour and legend entry per job ("MPSO #12"); the dash tells the algorithms apart.
    const algos = [...new Set(ids.map((id) => jobsById.get(id).request?.algorithm))];
    const traces = ids.map((id, k) => {
      const algo = jobsById.get(id).request?.algorithm;
      const a = algos.indexOf(algo);
      const items = historyOf(id);
      const name = `${algorithmLabel(algo)} #${id}`;
      return {
        type: "scatter", mode: "lines", name, legendgroup: `job-${id}`, showlegend: true,
        x: items.map((it) => it.iteration), y: items.map((it) => it.best_cost),
        line: { color: PALETTE[k % PALETTE.length], dash: DASHES[a % DASHES.length], width: 1.8 },
        hovertemplate: `iteration %{x}<br>best RMSE %{y:.4g}<extra>${name}</extra>`,
      };
    });
    $("#c-chart-empty").hidden = ids.length > 0;
    this.chart.dataset.traces = traces.length;
    const last = Math.max(0, ...traces.map((t) => t.x.at(-1) ?? 0));
    window.Plotly.react(this.chart, traces, convergenceLayout({ uirevision: "compare" }, !ids.length, last), PLOT_CONFIG);
  }

  renderTable() {
    const jobsList = this.finished().filter((j) => this.selected.has(j.id) && j.best_cost !== null);
    const box = $("#c-table");
    if (!jobsList.length) {
      box.replaceChildren(h("p", { class: "muted" }, "Select finished jobs to compare."));
      return;
    }
    const groups = new Map();
    for (const j of jobsList) {
      const algo = j.request?.algorithm;
      if (!groups.has(algo)) groups.set(algo, []);
      groups.get(algo).push(j);
    }
    const rows = [...groups].map(([algo, list]) => {
      const costs = list.map((j) => j.best_cost);
      const mean = costs.reduce((a, b) => a + b, 0) / costs.length;
      const std = costs.length > 1 ? Math.sqrt(costs.reduce((a, c) => a + (c - mean) ** 2, 0) / (costs.length - 1)) : null;
      const elapsed = list.map((j) => j.elapsed).filter((e) => e !== null && e !== undefined);
      const meanElapsed = elapsed.length ? elapsed.reduce((a, b) => a + b, 0) / elapsed.length : null;
      const scenarios = [...new Set(list.map((j) => j.request?.scenario))].join(", ");
      const budget = [...new Set(list.map((j) => `${j.request?.iterations}×${j.request?.population}`))].join(", ");
      return { algo, n: list.length, best: Math.min(...costs), mean, std, meanElapsed, scenarios, budget };
    }).sort((a, b) => a.mean - b.mean);
    const bestMean = rows[0].mean;
    const bestBest = Math.min(...rows.map((r) => r.best));
    const table = h("table", { class: "data-table", id: "compare-table" },
      h("caption", { class: "visually-hidden" }, "Best and mean RMSE per algorithm over the selected jobs"),
      h("thead", {}, h("tr", {}, ["Algorithm", "Runs", "Best RMSE", "Mean RMSE", "Std", "Mean elapsed", "Scenario", "Iterations × population"]
        .map((t, i) => h("th", { scope: "col", class: i >= 1 && i <= 5 ? "num" : "" }, t)))),
      h("tbody", {}, rows.map((r) => h("tr", {},
        h("th", { scope: "row" }, algorithmLabel(r.algo)),
        h("td", { class: "num" }, r.n),
        h("td", { class: "num" }, fmt(r.best, 5), r.best === bestBest ? h("span", { class: "best-mark" }, " ", icon("star"), " best") : ""),
        h("td", { class: "num" }, fmt(r.mean, 5), r.mean === bestMean ? h("span", { class: "best-mark" }, " ", icon("star"), " best") : ""),
        h("td", { class: "num" }, fmt(r.std, 3)),
        h("td", { class: "num" }, fmtSeconds(r.meanElapsed)),
        h("td", {}, r.scenarios),
        h("td", {}, r.budget)))));
    box.replaceChildren(table);
  }

  async loadCampaigns() {
    const box = $("#c-campaign");
    box.replaceChildren(h("p", { class: "loading" }, "Loading campaign results…"));
    const none = () => box.replaceChildren(h("p", { class: "muted", id: "no-campaign" },
      "No campaign yet. Launch one on the Campaign tab (or run `helitune campaign`)."));
    try {
      const declared = await hasRoute("/api/campaigns");
      if (declared === false) { none(); return; }
      const data = await api.get("api/campaigns");
      const items = Array.isArray(data) ? data : (data?.items ?? (data ? [data] : []));
      if (!items.length) { none(); return; }
      box.replaceChildren(...items.map((c, i) => renderCampaign(c, i)));
    } catch (err) {
      if (err.status === 404) { none(); return; }
      box.replaceChildren(h("p", { class: "error-text" }, `Could not load campaign results: ${err.message}`));
    }
  }
}

// A campaign of GET /api/campaigns (CampaignPublic): its per-algorithm summary; the rest is on
// the Campaign tab.
function renderCampaign(c, i) {
  const title = c.label || (c.id !== undefined ? `Campaign #${c.id}` : `Campaign ${i + 1}`);
  const open = h("button", { type: "button", class: "small", onclick: () => bus.emit("campaign-show", c.id) },
    "Open in the Campaign tab");
  const rows = (c.algorithms || []).map((a) => ({ Algorithm: a.label, Runs: `${a.completed} / ${a.planned}`,
    Best: a.best, Mean: a.mean, Median: a.median }));
  return h("div", { class: "campaign" }, h("h3", {}, title, c.status ? ` (${c.status}) ` : " ", open),
    rows.length ? renderAnyTable(rows) : null);
}

function renderAnyTable(t) {
  if (t && Array.isArray(t.columns) && Array.isArray(t.rows)) {
    return h("div", { class: "table-wrap" }, h("table", { class: "data-table" },
      h("thead", {}, h("tr", {}, t.columns.map((c) => h("th", { scope: "col" }, String(c))))),
      h("tbody", {}, t.rows.map((r) => h("tr", {}, (Array.isArray(r) ? r : t.columns.map((c) => r[c]))
        .map((v) => h("td", { class: typeof v === "number" ? "num" : "" }, typeof v === "number" ? fmt(v, 5) : String(v ?? "—"))))))));
  }
  if (Array.isArray(t) && t.length && typeof t[0] === "object") {
    const cols = [...new Set(t.flatMap((r) => Object.keys(r)))];
    return renderAnyTable({ columns: cols, rows: t });
  }
  if (typeof t === "string") return h("pre", { class: "pre" }, t);
  return h("pre", { class: "pre" }, JSON.stringify(t, null, 2));
}
