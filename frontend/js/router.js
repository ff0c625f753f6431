// Hash router: "#/path/segments?key=value". Each tab module registers the routes it answers
// (`route("/jobs/:id", "optimize", handler)`), so a new tab adds its own deep links without
// touching this file. Moving between routes pushes a history entry (the back button walks
// them); a tab that only records its state in the URL replaces the current entry.

const routes = []; // {parts: ["jobs", ":id"], tab, handler}
let onTab = () => {};
export const tabModules = {}; // tab name -> module ({init?, onShow?}); app.js shows them
const tabPlainRoutes = {}; // tab name -> its plain route ("/3d")

/** A tab's module (its onShow() runs when the tab is shown) and its plain route "#/name":
 * a new tab (a [role=tab] button #tab-NAME and a panel #panel-NAME in index.html) calls this
 * from its module, then route() for its deep links, e.g. route("/campaigns/:id", "campaign", fn). */
export function registerTab(name, module, pattern = `/${name}`) {
  tabModules[name] = module;
  tabPlainRoutes[name] = pattern;
  route(pattern, name);
}

/** The hash a click on the tab goes to. */
export function tabHash(name) {
  return `#/${(tabPlainRoutes[name] || name).replace(/^\//, "")}`;
}

/** Split "#/a/b?x=1" into path segments and the query. Old "#tune" links parse as "/tune". */
export function parseHash(hash) {
  const text = String(hash || "").replace(/^#\/?/, "");
  const q = text.indexOf("?");
  const path = q < 0 ? text : text.slice(0, q);
  const query = new URLSearchParams(q < 0 ? "" : text.slice(q + 1));
  const parts = path.split("/").filter(Boolean).map((p) => {
    try { return decodeURIComponent(p); } catch { return p; }
  });
  return { parts, query };
}

/** Build "#/a/b?x=1" from a path and an object of query values (empty ones left out). */
export function hashFor(path, query = {}) {
  const params = new URLSearchParams();
  for (const [key, value] of Object.entries(query)) {
    if (value !== undefined && value !== null && value !== "") params.set(key, String(value));
  }
  const qs = params.toString().replaceAll("%2C", ",");
  return `#/${path.replace(/^\//, "")}${qs ? `?${qs}` : ""}`;
}

/** Register a route: `pattern` like "/jobs/:id" (":name" segments are parameters). */
export function route(pattern, tab, handler = () => {}) {
  const parts = pattern.split("/").filter(Boolean);
  const same = routes.find((r) => r.parts.join("/") === parts.join("/"));
  if (same) Object.assign(same, { tab, handler }); // a tab module takes over its plain route
  else routes.push({ parts, tab, handler });
}

/** The route a hash names, with its parameters, or null. Matching ignores case of fixed segments. */
export function match(hash) {
  const { parts, query } = parseHash(hash);
  for (const r of routes) {
    if (r.parts.length !== parts.length) continue;
    const params = {};
    const ok = r.parts.every((p, i) => {
      if (p.startsWith(":")) { params[p.slice(1)] = parts[i]; return true; }
      return p.toLowerCase() === parts[i].toLowerCase();
    });
    if (ok) return { route: r, params, query };
  }
  return null;
}

/** Show what the current hash names (the first registered route when it names nothing). */
export function dispatch() {
  const found = match(location.hash) || (routes.length ? { route: routes[0], params: {}, query: new URLSearchParams() } : null);
  if (!found) return;
  onTab(found.route.tab);
  found.route.handler(found.params, found.query);
}

/** Go to a hash: a new history entry (replace: rewrite the current one, no new entry). */
export function navigate(hash, { replace = false } = {}) {
  if (replace) {
    if (location.hash !== hash) history.replaceState(null, "", hash);
    return;
  }
  if (location.hash === hash) { dispatch(); return; }
  location.hash = hash; // fires hashchange -> dispatch
}

/** Start listening; `showTab(name)` is called with the tab of every route reached. */
export function startRouter(showTab) {
  onTab = showTab;
  window.addEventListener("hashchange", dispatch);
}
