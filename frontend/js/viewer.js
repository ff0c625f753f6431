// 3D tab: the viser view (GET /api/viewer), embedded; "Show in 3D" posts the Tune tab's state.
import { api, hasRoute } from "./api.js";
import { bus } from "./store.js";
import { h, $, fmt, icon } from "./util.js";

/** How long each shown run held a rotor at its limit (its disc turns red in the 3D view). */
function saturationText(status) {
  const held = (status.helicopters || []).filter((heli) => heli.actuators?.limits).map((heli) => {
    const a = heli.actuators;
    return `${heli.prefix.replace("/", "").toUpperCase()}: front ${fmt(100 * a.saturated_front, 3)} %, back ${fmt(100 * a.saturated_back, 3)} %`;
  });
  return held.length ? ` Rotors at their limit (red disc): ${held.join("; ")}.` : "";
}

export class ViewerTab {
  constructor(getSnapshot) {
    this.getSnapshot = getSnapshot;
    this.available = null; // null unknown, true, false
    this.url = null;
  }

  init() {
    $("#v-reload").addEventListener("click", () => this.refresh(true));
    $("#v-send").addEventListener("click", () => this.load(this.getSnapshot()));
    bus.on("viewer-load", (body) => this.load(body));
  }

  onShow() {
    if (this.available === null) this.refresh(false);
  }

  status(text, kind = "") {
    const el = $("#viewer-status");
    el.textContent = text;
    el.className = `status-text ${kind}`;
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
    this.status("Checking the 3D viewer…");
    try {
      const declared = await hasRoute("/api/viewer");
      if (declared === false) { this.unavailable("this server has no /api/viewer endpoint."); return; }
      const info = await api.get("api/viewer");
      if (!info || !info.url) { this.unavailable("the viewer did not report a URL."); return; }
      this.available = true;
      $("#v-send").disabled = false;
      this.show(this.fixUrl(info.url), force);
      this.status(`Viewer at ${info.url}: ${info.clients ?? 0} client(s), ${info.loaded ? "a run is loaded" : "nothing loaded yet; use Show in 3D on the Tune tab"}.`);
    } catch (err) {
      this.unavailable(err.message);
    }
  }

  show(url, force) {
    const box = $("#viewer-box");
    let frame = box.querySelector("iframe");
    if (!frame || this.url !== url || force) {
      frame = h("iframe", { src: url, title: "3D view of the helicopter (viser)", class: "viewer-frame", id: "viewer-frame" });
      box.replaceChildren(frame);
      this.url = url;
    }
    const open = $("#v-open");
    open.href = url;
    open.hidden = false;
  }

  async load(body) {
    bus.emit("show-tab", "viewer");
    this.status("Sending the parameters to the 3D viewer…");
    try {
      const declared = await hasRoute("/api/viewer/load");
      if (declared === false) { this.unavailable("this server has no /api/viewer/load endpoint."); return; }
      const res = await api.post("api/viewer/load", body);
      this.available = true;
      $("#v-send").disabled = false;
      if (res.url) this.show(this.fixUrl(res.url), false);
      this.status(`Showing the Tune tab's run (${body.scenario}, profile ${body.profile ?? "default"}` +
        `${body.compare ? ", with comparison" : ""}); duration ${fmt(res.duration, 3)} s.` + saturationText(res));
    } catch (err) {
      if (err.status === 404 || err.status === 503 || err.status === 0) this.unavailable(err.message);
      else this.status(`Could not load the run into the 3D viewer: ${err.message}`, "error-text");
    }
  }
}
