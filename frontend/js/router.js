// Hash router: "#/path/segments?key=value". Each tab module registers the routes it answers
// (`route("/jobs/:id", "optimize", handler)`), so a new tab adds its own deep links without
// touching this file. Moving between routes pushes a history entry (the back button walks
// them); a tab that only records its state in the URL replaces the current entry.

const routes = []; // {parts: ["jobs", ":id"], tab, handler}
let onTab = () => {};
let onNotFound = null; // (hash) => void: a hash that names no route
const listeners = new Set(); // (current) => void, after every dispatch
/** The route last dispatched: {tab, path, params, query (URLSearchParams), hash}, or null. */
let current = null;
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

/** True for a hash that names no route on purpose: none at all ("", "#", "#/"). */
function isHome(hash) {
  return /^#?\/?$/.test(String(hash || ""));
}

/** An in-page anchor ("#main", the skip link's), not a route: the id of an element of the page. */
function isAnchor(hash) {
  const text = String(hash || "").replace(/^#/, "");
  return Boolean(text) && !text.startsWith("/") && !match(hash) && document.getElementById(text) !== null;
}

/** Show what the current hash names: no hash, the first registered route; a hash that names no
 * route, the not-found page (startRouter's onNotFound) rather than some other view. */
export function dispatch() {
  const hash = location.hash;
  if (isAnchor(hash)) return;
  let found = match(hash);
  if (!found && isHome(hash) && routes.length) found = { route: routes[0], params: {}, query: new URLSearchParams() };
  if (!found) {
    current = { tab: null, path: null, params: {}, query: parseHash(hash).query, hash, notFound: true };
    if (onNotFound) onNotFound(hash);
    for (const fn of listeners) fn(current);
    return;
  }
  current = { tab: found.route.tab, path: `/${found.route.parts.join("/")}`, params: found.params, query: found.query, hash };
  onTab(found.route.tab);
  found.route.handler(found.params, found.query);
  for (const fn of listeners) fn(current);
}

/** The route last dispatched ({tab, path, params, query, hash}; notFound: true for an unknown
 * hash), or null before the first dispatch. `query` is a URLSearchParams: the link's own values. */
export function currentRoute() {
  return current;
}

/** The link's query values of the route last dispatched, as a plain object ({} when none). */
export function routeParams() {
  return current ? Object.fromEntries(current.query) : {};
}

/** Call `fn(currentRoute())` after every dispatch; returns a function that stops it. */
export function onRoute(fn) {
  listeners.add(fn);
  return () => listeners.delete(fn);
}

/** Record a view's state in the URL: `#/path?query` (hashFor), replacing the current history
 * entry (push: true adds one). Only the tab that is shown writes (a hidden tab's state change
 * must not rewrite another tab's link); nothing is dispatched: the view already shows it.
 * Returns the hash written, or null when nothing was written. */
export function updateRoute(path, query = {}, { push = false } = {}) {
  const hash = hashFor(path, query);
  const target = match(hash);
  if (target && document.body.dataset.tab && target.route.tab !== document.body.dataset.tab) return null;
  if (location.hash !== hash) {
    if (push) history.pushState(null, "", hash);
    else history.replaceState(null, "", hash);
  }
  if (target) current = { tab: target.route.tab, path: `/${target.route.parts.join("/")}`, params: target.params, query: target.query, hash };
  return hash;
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

/** Start listening; `showTab(name)` is called with the tab of every route reached,
 * `notFound(hash)` (optional) for a hash that names no route. */
export function startRouter(showTab, notFound = null) {
  onTab = showTab;
  onNotFound = notFound;
  window.addEventListener("hashchange", dispatch);
}
