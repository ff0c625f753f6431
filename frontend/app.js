// HeliTune dashboard entry point: tabs, the hash router, catalogue loading, connection state.
// Tabs are the [role=tab] buttons of index.html (data-tab="name", panel #panel-name); a tab
// module registers its routes with js/router.js (see docs/ARCHITECTURE.md, "Dashboard").
import { bus, jobs, loadCatalog, refreshJobs, startJobStream } from "./js/store.js";
import { OptimizeTab } from "./js/optimize.js";
import { TuneTab } from "./js/tune.js";
import { CompareTab } from "./js/compare.js";
import { ViewerTab } from "./js/viewer.js";
import { CampaignTab } from "./js/campaign.js";
import { AnalysisView } from "./js/analysis.js";
import { ensureLogin } from "./js/auth.js";
import { route, navigate, dispatch, startRouter, tabModules, registerTab, tabHash, currentRoute } from "./js/router.js";
import { initTheme } from "./js/theme.js";
import { $, $$, h, icon } from "./js/util.js";

// The plain route of each built-in tab (what a click on the tab goes to); other tabs call
// registerTab (js/router.js) themselves.
const TAB_HASH = { optimize: "#/optimize", tune: "#/tune", compare: "#/compare", viewer: "#/3d" };

const optimize = new OptimizeTab();
const tune = new TuneTab();
const compare = new CompareTab();
const viewer = new ViewerTab(() => tune.snapshot());
const campaign = new CampaignTab();
const analysis = new AnalysisView();
const modules = tabModules;
for (const [name, module] of Object.entries({ optimize, tune, compare, viewer })) registerTab(name, module, TAB_HASH[name].slice(1));
registerTab("campaign", campaign);
let ready = false;
let current = null;

/** Tab names in page order (a tab added to index.html joins by itself). */
function tabNames() {
  return $$("#tablist [role=tab]").map((b) => b.dataset.tab);
}

function showTab(name) {
  const tabs = tabNames();
  if (!tabs.includes(name)) name = tabs[0];
  const changed = current !== name;
  current = name;
  $("#panel-notfound").hidden = true;
  for (const tab of tabs) {
    const button = $(`#tab-${tab}`);
    const selected = tab === name;
    button.setAttribute("aria-selected", String(selected));
    button.tabIndex = selected ? 0 : -1;
    $(`#panel-${tab}`).hidden = !selected;
  }
  document.body.dataset.tab = name;
  if (ready && changed) modules[name]?.onShow?.();
}

/** A hash that names no route: say so, with a link to every tab (not some other view). */
function showNotFound(hash) {
  current = null; // the next tab shown runs its onShow
  for (const tab of tabNames()) {
    const button = $(`#tab-${tab}`);
    button.setAttribute("aria-selected", "false");
    button.tabIndex = tab === tabNames()[0] ? 0 : -1;
    $(`#panel-${tab}`).hidden = true;
  }
  document.body.dataset.tab = "notfound";
  $("#notfound-text").replaceChildren("The link ", h("code", {}, decodeURIComponentSafe(hash)),
    " names no page of this dashboard (it may be mistyped or from another version).");
  $("#notfound-links").replaceChildren(...tabNames().map((tab) => h("li", {},
    h("a", { href: tabHash(tab) }, $(`#tab-${tab}`).textContent.trim()))));
  $("#panel-notfound").hidden = false;
  if (ready) $("#notfound-title").focus({ preventScroll: true });
}

function decodeURIComponentSafe(text) {
  try { return decodeURIComponent(text); } catch { return text; }
}

/** A job opened (#/jobs/N, a click on its number): its analysis card scrolled into view and the
 * focus on its heading (the card starts below the fold; the row alone was only highlighted). */
function revealJob() {
  if (currentRoute()?.path !== "/jobs/:id") return; // only for the link that opens the job
  const card = $("#analysis-card");
  if (!card || card.hidden) return;
  requestAnimationFrame(() => {
    card.scrollIntoView({ block: "start" });
    $("#analysis-title").focus({ preventScroll: true });
  });
}

const INTRO_KEY = "helitune.introDismissed";

/** First visit: what this is and what to do first, until dismissed (remembered in localStorage). */
function setupIntro() {
  const intro = $("#intro");
  let dismissed = false;
  try { dismissed = localStorage.getItem(INTRO_KEY) === "1"; } catch { /* storage off: show it */ }
  intro.hidden = dismissed;
  $("#intro-dismiss").addEventListener("click", () => {
    try { localStorage.setItem(INTRO_KEY, "1"); } catch { /* nothing to remember it in */ }
    intro.hidden = true;
    $("#f-algorithm").focus();
  });
}

/** The convergence chart's empty line says what to do: get jobs first, or tick one. */
function renderConvergenceEmpty() {
  const empty = $("#conv-empty");
  const text = jobs.size
    ? ["Tick ", h("strong", {}, "Show"), " on a job in the table above to draw its convergence here."]
    : ["No jobs yet: start one with the ", h("em", {}, "Start an optimization"), " form; its convergence is drawn here."];
  empty.replaceChildren(...text);
  empty.dataset.jobs = String(jobs.size);
}

/** A click or a key on a tab: go to the tab's plain route (a history entry). */
function goToTab(name, { focus = false } = {}) {
  // the new history entry first (a tab's onShow may rewrite it), then the tab at once;
  // the hashchange that follows runs the route's handler
  navigate(tabHash(name));
  showTab(name);
  if (focus) $(`#tab-${name}`).focus();
}

function setupTabs() {
  const list = $("#tablist");
  list.addEventListener("click", (e) => {
    const button = e.target.closest("[role=tab]");
    if (button) goToTab(button.dataset.tab);
  });
  // WAI-ARIA tabs: arrows move between tabs, Home/End jump.
  list.addEventListener("keydown", (e) => {
    const tabs = tabNames();
    const i = tabs.indexOf(current);
    let next = null;
    if (e.key === "ArrowRight") next = tabs[(i + 1) % tabs.length];
    else if (e.key === "ArrowLeft") next = tabs[(i + tabs.length - 1) % tabs.length];
    else if (e.key === "Home") next = tabs[0];
    else if (e.key === "End") next = tabs[tabs.length - 1];
    if (next) { e.preventDefault(); goToTab(next, { focus: true }); }
  });
  // the links of before the router ("#3d", "#optimize") still work
  route("/viewer", "viewer");
  bus.on("show-tab", (name) => { if (name !== current) goToTab(name); });
  // the skip link moves the focus, not the route
  $(".skip-link").addEventListener("click", (e) => { e.preventDefault(); $("#main").focus(); });
  startRouter(showTab, showNotFound);
}

function setConnection(state) {
  const el = $("#conn-status");
  const text = { open: "Live", reconnecting: "Reconnecting…", closed: "Offline" }[state] || state;
  el.replaceChildren(icon("dot", { hollow: state !== "open" }), ` ${text}`);
  el.dataset.state = state;
  el.title = state === "open" ? "Receiving live job updates" : "Live updates unavailable; polling the server";
}

function globalError(message, retry) {
  const box = $("#global-error");
  box.replaceChildren(h("p", {}, message));
  if (retry) box.append(h("button", { type: "button", onclick: retry }, "Retry"));
  box.hidden = false;
}

async function waitForPlotly() {
  for (let i = 0; i < 100 && !window.Plotly; i++) await new Promise((r) => setTimeout(r, 50));
  if (!window.Plotly) throw new Error("Plotly (vendor/plotly.min.js) did not load; charts are unavailable.");
}

async function start() {
  initTheme();
  setupTabs();
  setupIntro();
  showTab(tabNames()[0]);
  await ensureLogin();
  try {
    await Promise.all([loadCatalog(), waitForPlotly()]);
  } catch (err) {
    globalError(`Could not load the dashboard: ${err.message}`, () => location.reload());
    $("#conn-status").textContent = "Offline";
    return;
  }
  $("#global-error").hidden = true;
  optimize.init();
  tune.init();
  compare.init();
  viewer.init();
  campaign.init();
  analysis.init();
  bus.on("job-hidden", () => analysis.hide());
  bus.on("job-shown", revealJob); // after analysis.init's own handler: the card is shown by then
  bus.on("jobs", renderConvergenceEmpty);
  renderConvergenceEmpty();
  bus.on("connection", setConnection);
  try {
    await refreshJobs();
  } catch (err) {
    $("#jobs-status").textContent = `Could not load jobs: ${err.message}`;
  }
  startJobStream();
  ready = true;
  current = null; // the first dispatch shows the tab the hash names and calls its onShow
  dispatch();
  document.body.dataset.ready = "true";
}

start();
window.__heli = { modules, bus, showTab: goToTab };
