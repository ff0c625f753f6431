// HeliTune dashboard entry point: tabs, catalogue loading, connection state.
import { bus, loadCatalog, refreshJobs, startJobStream } from "./js/store.js";
import { OptimizeTab } from "./js/optimize.js";
import { TuneTab } from "./js/tune.js";
import { CompareTab } from "./js/compare.js";
import { ViewerTab } from "./js/viewer.js";
import { CampaignTab } from "./js/campaign.js";
import { ensureLogin } from "./js/auth.js";
import { $, $$, h } from "./js/util.js";

const TABS = ["optimize", "tune", "compare", "viewer", "campaign"];
const HASH = { optimize: "#optimize", tune: "#tune", compare: "#compare", viewer: "#3d", campaign: "#campaign" };

const optimize = new OptimizeTab();
const tune = new TuneTab();
const compare = new CompareTab();
const viewer = new ViewerTab(() => tune.snapshot());
const campaign = new CampaignTab();
const modules = { optimize, tune, compare, viewer, campaign };
let ready = false;
let current = null;

function showTab(name, { focus = false, updateHash = true } = {}) {
  if (!TABS.includes(name)) name = "optimize";
  current = name;
  for (const tab of TABS) {
    const button = $(`#tab-${tab}`);
    const selected = tab === name;
    button.setAttribute("aria-selected", String(selected));
    button.tabIndex = selected ? 0 : -1;
    $(`#panel-${tab}`).hidden = !selected;
  }
  if (focus) $(`#tab-${name}`).focus();
  if (updateHash && location.hash !== HASH[name]) history.replaceState(null, "", HASH[name]);
  document.body.dataset.tab = name;
  if (ready) modules[name].onShow?.();
}

function tabFromHash() {
  const hash = location.hash.toLowerCase();
  return Object.keys(HASH).find((k) => HASH[k] === hash) || "optimize";
}

function setupTabs() {
  const list = $("#tablist");
  list.addEventListener("click", (e) => {
    const button = e.target.closest("[role=tab]");
    if (button) showTab(button.dataset.tab);
  });
  // WAI-ARIA tabs: arrows move between tabs, Home/End jump.
  list.addEventListener("keydown", (e) => {
    const i = TABS.indexOf(current);
    let next = null;
    if (e.key === "ArrowRight") next = TABS[(i + 1) % TABS.length];
    else if (e.key === "ArrowLeft") next = TABS[(i + TABS.length - 1) % TABS.length];
    else if (e.key === "Home") next = TABS[0];
    else if (e.key === "End") next = TABS[TABS.length - 1];
    if (next) { e.preventDefault(); showTab(next, { focus: true }); }
  });
  window.addEventListener("hashchange", () => showTab(tabFromHash(), { updateHash: false }));
  bus.on("show-tab", (name) => showTab(name));
}

function setConnection(state) {
  const el = $("#conn-status");
  const text = { open: "● Live", reconnecting: "○ Reconnecting…", closed: "○ Offline" }[state] || state;
  el.textContent = text;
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
  setupTabs();
  showTab(tabFromHash(), { updateHash: false });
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
  bus.on("connection", setConnection);
  try {
    await refreshJobs();
  } catch (err) {
    $("#jobs-status").textContent = `Could not load jobs: ${err.message}`;
  }
  startJobStream();
  ready = true;
  modules[current].onShow?.();
  document.body.dataset.ready = "true";
}

start();
window.__heli = { modules, bus, showTab };
void $$;
