// 3D tab: the viser view (GET /api/viewer), embedded; "Show in 3D" posts the Tune tab's state.
// Its link names its source: #/3d?preset=NAME or #/3d?job=N (with scenario and profile), which
// the tab's own picker writes too; a load from Tune (free-form sliders) leaves the plain #/3d.
import { api, hasRoute } from "./api.js";
import { bus, catalog, sortedJobs, jobTitle } from "./store.js";
import { h, $, fmt, icon } from "./util.js";
import { route, updateRoute } from "./router.js";

/** How long each shown run held a rotor at its limit (its disc turns red in the 3D view). */
function saturationText(status) {
  const held = (status.helicopters || []).filter((heli) => heli.actuators?.limits).map((heli) => {
    const a = heli.actuators;
    return `${heli.prefix.replace("/", "").toUpperCase()}: front ${fmt(100 * a.saturated_front, 3)} %, back ${fmt(100 * a.saturated_back, 3)} %`;
  });
  return held.length ? ` Rotors at their limit (red disc): ${held.join("; ")}.` : "";
}

/** This browser tab's name in the shared scene (kept for the tab's life in sessionStorage). */
export function tabName() {
  let name = sessionStorage.getItem("helitune.viewerTab");
  if (!name) {
    name = `browser tab ${Math.random().toString(36).slice(2, 6)}`;
    sessionStorage.setItem("helitune.viewerTab", name);
  }
  return name;
}

const clock = (iso) => (iso ? new Date(iso).toLocaleTimeString() : "?");

export class ViewerTab {
  constructor(getSnapshot) {
    this.getSnapshot = getSnapshot;
    this.available = null; // null unknown, true, false
    this.url = null;
    this.myLoadId = null; // load_id of this tab's last load, while the scene still shows it
    this.loading = false; // a load of this tab is on its way (its own notice is not "another browser")
    this.newest = null; // the newest owner notice seen (pushed on /ws/jobs, or polled)
    this.statusSeq = 0; // bumped by every status line, so a slow refresh does not overwrite a newer one
    this.poll = null;
  }

  /** Who the shared scene shows: this tab's run, or another browser's (and since when). */
  ownerText(info) {
    if (!info.loaded || !info.loaded_at) return "";
    if (info.loaded_by === tabName() && info.load_id === this.myLoadId) return ` The scene shows your run (${tabName()}, ${clock(info.loaded_at)}).`;
    const who = info.loaded_by || "another client";
    const replaced = this.myLoadId ? " It replaced your run: the scene is shared by every browser." : "";
    return ` The scene shows a run loaded by ${who} at ${clock(info.loaded_at)}.${replaced}`;
  }

  init() {
    this.renderPicker();
    bus.on("jobs", () => this.renderJobChoices());
    $("#v-picker").addEventListener("submit", (e) => { e.preventDefault(); this.loadPicked(); });
    route("/3d", "viewer", (params, query) => this.fromRoute(query));
    $("#v-reload").addEventListener("click", () => this.refresh(true));
    $("#v-send").addEventListener("click", () => this.load(this.getSnapshot()));
    bus.on("viewer-load", (body) => this.load(body));
    // the service pushes every load of the shared scene on the job stream; the poll of onShow is
    // the fallback while that stream is down, and a page coming back to the front checks at once
    bus.on("viewer-owner", (info) => this.noticeOwner(info));
    document.addEventListener("visibilitychange", () => {
      if (!document.hidden && document.body.dataset.tab === "viewer" && this.available) this.checkOwner();
    });
  }

  // ------------------------------------------------------------ the picker and the link
  renderPicker() {
    const scenario = $("#v-scenario");
    scenario.replaceChildren(...catalog.scenarios.map((s) => h("option", { value: s.name }, s.label || s.name)));
    this.renderJobChoices();
  }

  /** Presets and finished jobs' bests, in one select ("preset:NAME", "job:N"). */
  renderJobChoices() {
    const select = $("#v-source");
    const keep = select.value;
    const presets = catalog.presets.fuzzy.map((p) => h("option", { value: `preset:${p.name}` }, p.label || p.name));
    const done = sortedJobs().filter((j) => j.status === "completed" && j.best_params);
    const jobs = done.map((j) => h("option", { value: `job:${j.id}` }, `#${j.id} ${jobTitle(j)}`));
    select.replaceChildren(h("optgroup", { label: "Presets" }, presets),
      h("optgroup", { label: "Jobs' best" }, jobs.length ? jobs : [h("option", { value: "", disabled: true }, "no finished jobs yet")]));
    if (keep && [...select.options].some((o) => o.value === keep)) select.value = keep;
    else if (this.pickedKey) select.value = this.pickedKey;
  }

  /** The request of a picker value ("preset:NAME" or "job:N") and scenario, or null. */
  sourceBody(key, scenario, profile) {
    const body = { scenario };
    if (key.startsWith("preset:")) {
      const preset = catalog.presets.fuzzy.find((p) => p.name === key.slice(7));
      if (!preset) return null;
      Object.assign(body, { preset: preset.name, label: `preset ${preset.name}`.slice(0, 80) });
      if (profile || preset.profile) body.profile = profile || preset.profile;
    } else if (key.startsWith("job:")) {
      const id = Number(key.slice(4));
      if (!Number.isInteger(id) || id < 1) return null;
      Object.assign(body, { job_id: id, label: `job #${id}'s best` });
      if (profile) body.profile = profile;
    } else return null;
    return body;
  }

  loadPicked() {
    const body = this.sourceBody($("#v-source").value, $("#v-scenario").value, null);
    if (!body) { this.status("Choose a preset or a finished job to show.", "error-text"); return; }
    this.load(body);
  }

  /** #/3d?preset=NAME&scenario=S&profile=P or #/3d?job=N&scenario=S: show that source. */
  fromRoute(query) {
    const preset = query.get("preset");
    const job = query.get("job");
    if (!preset && !job) return; // the plain #/3d: the scene as it is
    const scenario = query.get("scenario") || "nominal";
    if (!catalog.scenarios.some((s) => s.name === scenario)) {
      this.status(`Scenario "${scenario}" in the link is not one of ${catalog.scenarios.map((s) => s.name).join(", ")}.`, "error-text");
      return;
    }
    const key = preset ? `preset:${preset}` : `job:${job}`;
    const body = this.sourceBody(key, scenario, query.get("profile"));
    if (!body) {
      this.status(preset ? `Preset "${preset}" in the link does not exist.` : `"${job}" in the link is not a job number.`, "error-text");
      return;
    }
    const linkKey = JSON.stringify(body);
    if (this.myLoadId !== null && this.linkKey === linkKey) return; // the scene shows it already (back, forward)
    this.load(body);
  }

  /** After a load: the picker and the link name its source (a preset or a job; Tune's free-form
   * parameters have no name, so their link is the plain #/3d). */
  recordSource(body) {
    const named = body.preset ? `preset:${body.preset}` : body.job_id ? `job:${body.job_id}` : null;
    this.linkKey = named ? JSON.stringify(body) : null;
    if (named) {
      this.pickedKey = named;
      this.renderJobChoices();
      $("#v-source").value = named;
      if (body.scenario) $("#v-scenario").value = body.scenario;
    }
    const query = named ? { [body.preset ? "preset" : "job"]: body.preset || body.job_id, scenario: body.scenario,
      profile: body.profile } : {};
    updateRoute("3d", query);
  }

  onShow() {
    if (this.available === null) this.refresh(false);
    // while the tab is open, notice when another browser replaces the shared scene
    clearInterval(this.poll);
    this.poll = setInterval(() => {
      if (document.body.dataset.tab !== "viewer") { clearInterval(this.poll); return; }
      if (this.available) this.checkOwner();
    }, 3000);
  }

  async checkOwner() {
    try {
      this.noticeOwner(await api.get("api/viewer"));
    } catch { /* the next refresh says what is wrong */ }
  }

  /** Say so once when a load other than this tab's last one replaced the shared scene. */
  noticeOwner(info) {
    if (!info?.load_id) return;
    if (!this.newest || info.load_id >= this.newest.load_id) this.newest = info;
    if (this.loading || this.myLoadId === null || info.load_id <= this.myLoadId) return;
    this.status(`Another browser replaced the scene.${this.ownerText({ loaded: true, ...info })}`, "warn");
    this.myLoadId = null;
  }

  status(text, kind = "") {
    const el = $("#viewer-status");
    el.textContent = text;
    el.className = `status-text ${kind}`;
    return ++this.statusSeq;
  }

  unavailable(reason) {
    this.available = false;
    this.status(`3D viewer unavailable: ${reason}`, "error-text");
    $("#viewer-box").replaceChildren(h("div", { class: "viewer-empty", id: "viewer-unavailable" },
      h("p", {}, icon("warn"), " The 3D viewer is not available on this server."),
      h("p", { class: "muted" }, reason)));
    $("#v-send").disabled = true;
    $("#v-open").hidden = true;
  }

  fixUrl(url) {
    try {
      const u = new URL(url, location.href);
      if (["0.0.0.0", "::", "[::]"].includes(u.hostname)) u.hostname = location.hostname;
      return u.href;
    } catch {
      return url;
    }
  }

  async refresh(force) {
    const mine = this.status("Checking the 3D viewer…");
    try {
      const declared = await hasRoute("/api/viewer");
      if (declared === false) { this.unavailable("this server has no /api/viewer endpoint."); return; }
      const info = await api.get("api/viewer");
      if (!info || !info.url) { this.unavailable("the viewer did not report a URL."); return; }
      this.available = true;
      $("#v-send").disabled = false;
      this.show(this.fixUrl(info.url), force);
      // a load that started meanwhile (Show in 3D opens this tab) has the newer word
      if (this.statusSeq === mine) this.status(`Viewer at ${info.url}: ${info.clients ?? 0} client(s), ${info.loaded ? "a run is loaded" : "nothing loaded yet; use Show in 3D on the Tune tab"}.` + this.ownerText(info));
    } catch (err) {
      this.unavailable(err.message);
    }
  }

  show(url, force) {
    const box = $("#viewer-box");
    let frame = box.querySelector("iframe");
    if (!frame || this.url !== url || force) {
      frame = h("iframe", { src: url, title: "3D view of the helicopter (viser)", class: "viewer-frame", id: "viewer-frame" });
      frame.addEventListener("load", () => this.compactControls(frame));
      box.replaceChildren(frame);
      this.url = url;
    }
    const open = $("#v-open");
    open.href = url;
    open.hidden = false;
  }

  /** On a narrow frame (viser's phone layout, under 576 px) viser's controls open as a bottom
   * sheet over the lower 60 % of the scene, where the helicopter is: fold it once to its handle
   * ("HeliTune 3D", a tap opens it again). Only for a viewer served from this origin (the
   * service's /viewer/ proxy); a viewer elsewhere is left as it is. */
  compactControls(frame) {
    if (frame.clientWidth > 576) return;
    let tries = 0;
    const attempt = () => {
      let doc;
      try { doc = frame.contentDocument; } catch { return; } // another origin
      if (!doc || !frame.isConnected) return;
      const sheet = [...doc.querySelectorAll("div")].find((el) => el.style.position === "fixed" && el.style.bottom === "0px"
        && el.style.maxHeight === "60%");
      const handle = sheet && [...sheet.querySelectorAll("div")].find((el) => el.style.cursor === "pointer");
      if (handle) { handle.click(); frame.dataset.controls = "folded"; return; }
      if (++tries < 60) setTimeout(attempt, 250);
    };
    attempt();
  }

  async load(body) {
    bus.emit("show-tab", "viewer");
    this.status("Sending the parameters to the 3D viewer…");
    try {
      const declared = await hasRoute("/api/viewer/load");
      if (declared === false) { this.unavailable("this server has no /api/viewer/load endpoint."); return; }
      const before = await api.get("api/viewer").catch(() => null);
      let res;
      this.loading = true;
      try {
        res = await api.post("api/viewer/load", { ...body, loaded_by: tabName() });
      } finally {
        this.loading = false;
      }
      this.myLoadId = res.load_id ?? null;
      const other = before?.loaded && before.loaded_by !== tabName() && before.loaded_at
        ? ` This replaced the run ${before.loaded_by || "another client"} loaded at ${clock(before.loaded_at)} (the scene is shared).` : "";
      this.available = true;
      $("#v-send").disabled = false;
      if (res.url) this.show(this.fixUrl(res.url), false);
      this.recordSource(body);
      const what = body.preset ? `preset ${body.preset}` : body.job_id && !body.params ? `job #${body.job_id}'s best` : "the Tune tab's run";
      this.status(`Showing ${what} (${body.scenario}, profile ${body.profile ?? "default"}` +
        `${body.compare ? ", with comparison" : ""}); duration ${fmt(res.duration, 3)} s.` + saturationText(res) + other);
      if (this.newest) this.noticeOwner(this.newest); // another load landed after this one, during it
    } catch (err) {
      if (err.status === 404 || err.status === 503 || err.status === 0) this.unavailable(err.message);
      else this.status(`Could not load the run into the 3D viewer: ${err.message}`, "error-text");
    }
  }
}
