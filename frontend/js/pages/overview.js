// The sessions overview: what is running now (one click to watch it), then every session a page
// at a time, narrowed by patient, status, date and code; finished or unused ones can be archived.

import { api, showIn } from "../api.js";
import { clock, debounce, field, fill, h, keepFocus, statusBadge, timeZoneName, when } from "../dom.js";
import { listed, page } from "../session-list.js";
import { behaviourText, protocols as loadProtocols, protocolShort } from "../store.js";

const REFRESH_MS = 3000;
const PAGE = 25;
const STATUSES = [
  ["", "Any status"],
  ["created", "Not started"],
  ["running", "Running"],
  ["paused", "Paused"],
  ["finished", "Finished"],
  ["aborted", "Aborted"],
];
const SHOWN = [
  ["false", "Current sessions"],
  ["true", "Archived sessions"],
  ["all", "Current and archived"],
];
// The list's filters as the address keeps them (#/?status=finished&patient_id=3), so a reload
// or a shared link shows the same list.
// Left out on a tablet so the table, its actions included, fits the screen.
const NARROW_HIDES = ["Protocol", "Learner", "Windows"];
const FILTERS = ["patient_id", "status", "created_from", "created_to", "q", "archived"];

function runningCard(session) {
  const code = session.patient_code;
  return h(
    "article",
    { class: "card running-card" },
    h(
      "div",
      { class: "running-head" },
      h("h3", {}, `${code} · session ${session.id}`),
      statusBadge(session.status),
    ),
    h("p", { class: "behaviour-line" }, behaviourText(session.behaviour)),
    h(
      "p",
      { class: "muted" },
      `${protocolShort(session.protocol)} · ${session.learner} · ${session.clock} clock · `,
      `${session.exercise_total} exercises · ${session.windows_closed} windows closed · `,
      `${clock(session.session_seconds)} session`,
    ),
    h("a", { class: "button primary", href: `#/sessions/${session.id}` }, "Open live session"),
  );
}

function select(name, options, value) {
  return h("select", { name }, options.map(([v, label]) => h("option", { value: v, selected: v === value }, label)));
}

/** A running or paused session stays in view: it cannot be archived until it has ended. */
const archivable = (s) => s.status !== "running" && s.status !== "paused";

function archiveButton(s, act) {
  const [word, path] = s.archived ? ["Unarchive", "unarchive"] : ["Archive", "archive"];
  return h(
    "button",
    {
      type: "button",
      class: "small",
      "aria-label": `${word} session ${s.id}`,
      dataset: { focusKey: `${path}-${s.id}` },
      onclick: () => act(s, path),
    },
    word,
  );
}

function table(sessions, filtered, act) {
  if (!sessions.length) {
    return filtered
      ? h("p", { class: "empty" }, "No session matches these filters.")
      : h(
          "p",
          { class: "empty" },
          "No sessions yet. ",
          h("a", { href: "#/patients" }, "Add a patient and record their intake"),
          ", then start a session.",
        );
  }
  const headers = ["Session", "Patient", `Created (${timeZoneName()})`, "Protocol", "Learner", "Status", "Exercises", "Windows", "The robot's behaviour", ""];
  return h(
    "div",
    { class: "table-wrap" },
    h(
      "table",
      {},
      h("caption", { class: "visually-hidden" }, "Sessions, newest first"),
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          headers.map((t) =>
            h("th", { scope: "col", class: NARROW_HIDES.includes(t) ? "wide-only" : null }, t || h("span", { class: "visually-hidden" }, "Actions")),
          ),
        ),
      ),
      h(
        "tbody",
        {},
        sessions.map((s) =>
          h(
            "tr",
            { class: s.archived ? "archived" : null },
            h("td", {}, h("a", { href: `#/sessions/${s.id}` }, `Session ${s.id}`)),
            h("td", {}, h("a", { href: `#/patients/${s.patient_id}` }, s.patient_code)),
            h("td", {}, when(s.created_at)),
            h("td", { class: "wide-only" }, protocolShort(s.protocol)),
            h("td", { class: "wide-only" }, s.learner),
            h("td", {}, statusBadge(s.status), s.archived ? [" ", h("span", { class: "badge" }, "Archived")] : null),
            h("td", { class: "num" }, s.exercise_total),
            h("td", { class: "num wide-only" }, s.windows_closed),
            h("td", {}, s.behaviour ? behaviourText(s.behaviour) : "—"),
            h("td", { class: "row-actions" }, archivable(s) ? archiveButton(s, act) : null),
          ),
        ),
      ),
    ),
  );
}

export async function render(view, _params, query) {
  const [patients] = await Promise.all([api("GET", "/patients"), loadProtocols()]);
  const running = h("section", { "aria-labelledby": "running-title" });
  const all = h("section", { class: "card", "aria-labelledby": "all-title" });
  const inputs = {
    patient_id: select("patient_id", [["", "All patients"], ...patients.map((p) => [String(p.id), p.code])], query.get("patient_id") || ""),
    status: select("status", STATUSES, query.get("status") || ""),
    created_from: h("input", { type: "date", name: "created_from", value: query.get("created_from") || "" }),
    created_to: h("input", { type: "date", name: "created_to", value: query.get("created_to") || "" }),
    q: h("input", { type: "search", name: "q", maxlength: 32, autocomplete: "off", value: query.get("q") || "" }),
    archived: select("archived", SHOWN, query.get("archived") || "false"),
  };
  const filters = h(
    "form",
    { class: "filters", role: "search", "aria-label": "Filter the sessions", onsubmit: (e) => e.preventDefault() },
    field("Patient", inputs.patient_id),
    field("Status", inputs.status),
    field("Created from", inputs.created_from),
    field("Created to", inputs.created_to),
    field("Patient code contains", inputs.q),
    field("Show", inputs.archived),
  );
  const said = h("p", { class: "notice", role: "status", hidden: true });
  const problem = h("p", { class: "form-error", role: "alert", hidden: true });
  const list = h("div");
  const pager = h("div", { class: "pager" });
  all.append(h("h2", { id: "all-title" }, "All sessions"), filters, said, problem, list, pager);
  view.append(
    h(
      "div",
      { class: "page-head" },
      h("h1", {}, "Sessions"),
      h("a", { class: "button primary", href: "#/sessions/new" }, "New session"),
    ),
    running,
    all,
  );

  let cursors = [null]; // the cursor of each page so far: the last is the page shown
  let shown = "";

  function asked() {
    const params = new URLSearchParams();
    for (const name of FILTERS) {
      const value = inputs[name].value.trim();
      if (value && !(name === "archived" && value === "false")) params.set(name, value);
    }
    return params;
  }

  async function draw() {
    const params = asked();
    const [active, current] = await Promise.all([
      listed("status=running&status=paused", 500),
      page(params, cursors.at(-1), PAGE),
    ]);
    const key = JSON.stringify([active.items, current, [...params]]);
    if (key === shown) return;
    shown = key;
    keepFocus(view, () => paint(active.items, current, params));
  }

  async function act(session, path) {
    problem.hidden = true;
    try {
      await api("POST", `/sessions/${session.id}/${path}`);
    } catch (error) {
      showIn(problem, error);
      return;
    }
    const undo = path === "archive" ? "unarchive" : "archive";
    fill(
      said,
      `Session ${session.id} ${path === "archive" ? "archived: it is hidden from the current sessions" : "is back among the current sessions"}. `,
      h("button", { type: "button", class: "small", onclick: () => act(session, undo) }, "Undo"),
    );
    said.hidden = false;
    await draw();
    said.querySelector("button").focus();
  }

  async function move(cursor) {
    if (cursor === undefined) cursors.pop();
    else cursors.push(cursor);
    try {
      await draw();
    } catch (error) {
      showIn(problem, error);
    }
    // The button pressed may be gone (the first or the last page): the count says where we are.
    if (document.activeElement === document.body) document.getElementById("page-says")?.focus();
  }

  function paint(active, current, params) {
    fill(
      running,
      h("h2", { id: "running-title" }, "Running now"),
      active.length
        ? h("div", { class: "running-grid" }, active.map((s) => runningCard(s)))
        : h("p", { class: "empty" }, "No session is running."),
    );
    const filtered = [...params.keys()].length > 0;
    fill(list, table(current.items, filtered, act));
    const first = (cursors.length - 1) * PAGE + 1;
    fill(
      pager,
      current.total
        ? h("p", { class: "muted", id: "page-says", tabindex: "-1" }, `Sessions ${first}–${first + current.items.length - 1} of ${current.total}`)
        : null,
      cursors.length > 1 ? h("button", { type: "button", id: "page-previous", onclick: () => move(undefined) }, "Previous page") : null,
      current.next_cursor ? h("button", { type: "button", id: "page-next", onclick: () => move(current.next_cursor) }, "Next page") : null,
    );
  }

  function refilter() {
    cursors = [null];
    said.hidden = true;
    const params = asked();
    // The address follows the filters without a new page (which would take the focus away).
    history.replaceState(null, "", `#/${params.size ? `?${params}` : ""}`);
    draw().catch((error) => showIn(problem, error));
  }
  for (const [name, input] of Object.entries(inputs)) {
    input.addEventListener(name === "q" ? "input" : "change", name === "q" ? debounce(refilter, 250) : refilter);
  }

  await draw();
  const timer = setInterval(() => draw().catch(() => {}), REFRESH_MS);
  return () => clearInterval(timer);
}
