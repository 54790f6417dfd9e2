// The dashboard's shell: who is signed in, the navigation, and which page the address shows.

import { api, whenSignedOut } from "./api.js";
import { fill, h } from "./dom.js";
import { navigate } from "./nav.js";
import { forget } from "./store.js";
import * as signIn from "./pages/sign-in.js";
import * as overview from "./pages/overview.js";
import * as patients from "./pages/patients.js";
import * as patient from "./pages/patient.js";
import * as newSession from "./pages/new-session.js";
import * as live from "./pages/live.js";
import * as study from "./pages/study.js";
import * as approach from "./pages/approach.js";

const SIGNED_IN_HINT = "attune.signedIn";
const main = document.getElementById("main");
const topbar = document.getElementById("topbar");
const who = document.getElementById("who");

// Routes: "#/patients/3" -> patient.render(main, {id: "3"}, query).
const ROUTES = [
  [/^\/?$/, overview, "sessions"],
  [/^\/sessions\/new$/, newSession, "new"],
  [/^\/sessions\/(?<id>\d+)$/, live, "sessions"],
  [/^\/patients$/, patients, "patients"],
  [/^\/patients\/(?<id>\d+)$/, patient, "patients"],
  [/^\/study$/, study, "study"],
  [/^\/approach$/, approach, "approach"],
];

let me = null;
let cleanup = null;
let notice = null; // a message for the sign-in page, e.g. that the sign-in ended

function parse() {
  const raw = location.hash.replace(/^#/, "") || "/";
  const [path, search = ""] = raw.split("?");
  return { path, query: new URLSearchParams(search) };
}

function setNav(section) {
  for (const link of topbar.querySelectorAll("nav a")) {
    if (link.dataset.section === section) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
}

let generation = 0;

async function route() {
  const mine = ++generation;
  if (cleanup) {
    cleanup();
    cleanup = null;
  }
  // Each page draws into its own element: a page that finishes loading after the clinician
  // has moved on draws into a detached element and is cleaned up at once.
  const view = h("div", { class: "view" });
  main.replaceChildren(view);
  const { path, query } = parse();
  if (!me) {
    topbar.hidden = true;
    const next = path === "/sign-in" ? query.get("next") || "/" : path + (query.size ? `?${query}` : "");
    cleanup = signIn.render(view, { next, notice, onSignedIn });
    notice = null;
    return;
  }
  if (path === "/sign-in") {
    navigate(`#${query.get("next") || "/"}`);
    return;
  }
  topbar.hidden = false;
  const found = ROUTES.map(([pattern, page, section]) => [path.match(pattern), page, section]).find(
    ([match]) => match,
  );
  if (!found) {
    setNav(null);
    fill(
      view,
      h("h1", {}, "Page not found"),
      h("p", {}, "There is no page at this address. ", h("a", { href: "#/" }, "Go to the sessions overview"), "."),
    );
    return;
  }
  const [match, page, section] = found;
  setNav(section);
  main.setAttribute("aria-busy", "true");
  let done = null;
  try {
    done = (await page.render(view, { ...match.groups }, query)) || null;
  } catch (error) {
    fill(view, h("h1", {}, "This page could not be shown"), h("p", { class: "form-error", role: "alert" }, error.message));
  } finally {
    if (mine === generation) main.removeAttribute("aria-busy");
  }
  if (mine !== generation) {
    if (done) done();
    return;
  }
  cleanup = done;
  if (document.activeElement === document.body) main.focus({ preventScroll: true });
}

async function onSignedIn(account, next) {
  me = account;
  localStorage.setItem(SIGNED_IN_HINT, "1");
  who.textContent = `Signed in as ${account.username}`;
  navigate(`#${next || "/"}`);
}

async function signOut() {
  try {
    await api("POST", "/auth/logout");
  } catch {
    // Signed out already (expired) or the server is down: the page forgets the sign-in anyway.
  }
  ended("You are signed out.");
}

function ended(message) {
  me = null;
  forget();
  localStorage.removeItem(SIGNED_IN_HINT);
  notice = message;
  const { path } = parse();
  if (path === "/sign-in") route();
  else navigate(`#/sign-in?next=${encodeURIComponent(path)}`);
}

whenSignedOut(() => {
  if (me) ended("Your sign-in has ended; please sign in again.");
});

document.getElementById("sign-out").addEventListener("click", signOut);
document.querySelector(".skip").addEventListener("click", (event) => {
  event.preventDefault();
  main.focus();
});
window.addEventListener("hashchange", route);

async function boot() {
  // Only ask who is signed in if this browser signed in before: asking otherwise is a 401.
  if (localStorage.getItem(SIGNED_IN_HINT)) {
    try {
      me = await api("GET", "/auth/me");
      who.textContent = `Signed in as ${me.username}`;
    } catch {
      me = null;
      localStorage.removeItem(SIGNED_IN_HINT);
    }
  }
  route();
}

boot();
