// The dashboard's shell: who is signed in, the navigation, and which page the address shows.

import { api, whenSignedOut } from "./api.js";
import { fill, h, setTimeZone } from "./dom.js";
import { homeOf, mayOpen, navigate } from "./nav.js";
import { forget } from "./store.js";
import * as signIn from "./pages/sign-in.js";
import * as overview from "./pages/overview.js";
import * as patients from "./pages/patients.js";
import * as patient from "./pages/patient.js";
import * as newSession from "./pages/new-session.js";
import * as live from "./pages/live.js";
import * as study from "./pages/study.js";
import * as approach from "./pages/approach.js";
import * as account from "./pages/account.js";
import * as audit from "./pages/audit.js";

const SIGNED_IN_HINT = "attune.signedIn";
const RETRY_MS = 5000; // while the server cannot be reached
const main = document.getElementById("main");
const topbar = document.getElementById("topbar");
const who = document.getElementById("who");

// Routes: "#/patients/3" -> patient.render(main, {id: "3"}, query); the title until the page
// names itself (its <h1>, or document.title set by the page).
const ROUTES = [
  [/^\/?$/, overview, "sessions", "Sessions"],
  [/^\/sessions\/new$/, newSession, "new", "New session"],
  [/^\/sessions\/(?<id>\d+)$/, live, "sessions", "Session"],
  [/^\/patients$/, patients, "patients", "Patients"],
  [/^\/patients\/(?<id>\d+)$/, patient, "patients", "Patient"],
  [/^\/study$/, study, "study", "Study"],
  [/^\/approach$/, approach, "approach", "Approach"],
  [/^\/account$/, account, "account", "Your account"],
  [/^\/audit$/, audit, "audit", "Audit log"],
];

/** "Patients · Attune": the tab and the screen reader say which page this is. */
function setTitle(name) {
  document.title = `${name} · Attune`;
}

/** The page's own name: its heading's text, without badges such as the personality. */
function headingOf(view) {
  const heading = view.querySelector("h1");
  if (!heading) return null;
  const copy = heading.cloneNode(true);
  for (const badge of copy.querySelectorAll(".badge, .connection, .visually-hidden")) badge.remove();
  return copy.textContent.replace(/\s+/g, " ").trim() || null;
}

let me = null;
let cleanup = null;
let notice = null; // a message for the sign-in page, e.g. that the sign-in ended

function parse() {
  const raw = location.hash.replace(/^#/, "") || "/";
  const [path, search = ""] = raw.split("?");
  return { path, query: new URLSearchParams(search) };
}

function setNav(section) {
  // Only the pages this account may open are offered; the brand goes to its home page.
  topbar.querySelector(".brand").setAttribute("href", homeOf(me.role));
  for (const link of topbar.querySelectorAll("nav a")) {
    link.hidden = !mayOpen(me.role, link.dataset.section);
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
    setTitle("Sign in");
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
    setTitle("Page not found");
    fill(
      view,
      h("h1", {}, "Page not found"),
      h("p", {}, "There is no page at this address. ", h("a", { href: homeOf(me.role) }, me.role === "researcher" ? "Go to the study" : "Go to the sessions overview"), "."),
    );
    return;
  }
  const [match, page, section, name] = found;
  if (!mayOpen(me.role, section)) {
    navigate(homeOf(me.role)); // e.g. a researcher at "#/": their home is the study page
    return;
  }
  setNav(section);
  setTitle(name);
  const titled = document.title;
  main.setAttribute("aria-busy", "true");
  let done = null;
  try {
    done = (await page.render(view, { ...match.groups }, query)) || null;
  } catch (error) {
    fill(view, h("h1", {}, "This page could not be shown"), h("p", { class: "form-error", role: "alert" }, error.message));
    setTitle("This page could not be shown");
  } finally {
    if (mine === generation) main.removeAttribute("aria-busy");
  }
  if (mine !== generation) {
    if (done) done();
    return;
  }
  cleanup = done;
  const own = headingOf(view);
  if (document.title === titled && own) setTitle(own);
  if (document.activeElement === document.body) main.focus({ preventScroll: true });
}

/** Who is signed in, and the links only an admin may follow (the server checks too). */
function showWho(account) {
  who.textContent = `Signed in as ${account.username}`;
  for (const link of topbar.querySelectorAll("[data-admin]")) link.hidden = account.role !== "admin";
}

async function onSignedIn(account, next) {
  me = account;
  localStorage.setItem(SIGNED_IN_HINT, "1");
  showWho(account);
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

let wake = null; // ends the current wait for the server early ("Try again now")

/** Said instead of a blank sign-in form while the server does not answer; waits a while. The
 * notice is drawn once, so a screen reader announces it once, not at every try. */
function waitForServer(error) {
  topbar.hidden = true;
  setTitle("Server unreachable");
  if (!main.querySelector(".unreachable")) {
    main.replaceChildren(
      h(
        "section",
        { class: "card unreachable", role: "alert" },
        h("h1", {}, "The server cannot be reached"),
        h("p", { class: "unreachable-why" }),
        h(
          "p",
          { class: "muted" },
          `The Attune server at ${location.host} may be restarting, or this device may be off the clinic's network. `,
          "This page tries again every few seconds and opens as soon as the server answers.",
        ),
        h("div", { class: "actions" }, h("button", { type: "button", class: "primary", onclick: () => wake() }, "Try again now")),
      ),
    );
  }
  main.querySelector(".unreachable-why").textContent = error.message;
  return new Promise((resolve) => {
    const timer = setTimeout(resolve, RETRY_MS);
    wake = () => {
      clearTimeout(timer);
      resolve();
    };
  });
}

/** Ask the server for the clinic's time zone and who is signed in, until it answers. */
async function boot() {
  for (;;) {
    try {
      setTimeZone((await api("GET", "/time")).timezone);
      // Only ask who is signed in if this browser signed in before: asking otherwise is a 401.
      if (localStorage.getItem(SIGNED_IN_HINT)) {
        me = await api("GET", "/auth/me");
        showWho(me);
      }
      break;
    } catch (error) {
      if (error.status === 401) {
        me = null;
        localStorage.removeItem(SIGNED_IN_HINT);
        break;
      }
      // Down or failing (0, 5xx): the sign-in may well still be valid; keep it and wait.
      if (error.status !== 0 && error.status < 500) break;
      await waitForServer(error);
    }
  }
  route();
}

boot();
