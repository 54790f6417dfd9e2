// The sessions overview: what is running now (one click to watch it) and every session so far,
// a page at a time from the list's summaries (GET /api/sessions: its time does not grow with history).

import { clock, fill, h, keepFocus, statusBadge, when } from "../dom.js";
import { listed } from "../session-list.js";
import { behaviourText, protocolShort } from "../store.js";

const REFRESH_MS = 3000;
const PAGE = 50;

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

function table(sessions, total, more) {
  if (!sessions.length) {
    return h(
      "p",
      { class: "empty" },
      "No sessions yet. ",
      h("a", { href: "#/patients" }, "Add a patient and record their intake"),
      ", then start a session.",
    );
  }
  return h(
    "div",
    { class: "table-wrap" },
    h(
      "table",
      {},
      h("caption", { class: "visually-hidden" }, `All ${total} sessions, newest first`),
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          ["Session", "Patient", "Created", "Protocol", "Learner", "Status", "Exercises", "Windows", "The robot's behaviour"].map(
            (t) => h("th", { scope: "col", class: t === "Learner" ? "wide-only" : null }, t),
          ),
        ),
      ),
      h(
        "tbody",
        {},
        sessions.map((s) =>
          h(
            "tr",
            {},
            h("td", {}, h("a", { href: `#/sessions/${s.id}` }, `Session ${s.id}`)),
            h("td", {}, h("a", { href: `#/patients/${s.patient_id}` }, s.patient_code)),
            h("td", {}, when(s.created_at)),
            h("td", {}, protocolShort(s.protocol)),
            h("td", { class: "wide-only" }, s.learner),
            h("td", {}, statusBadge(s.status)),
            h("td", { class: "num" }, s.exercise_total),
            h("td", { class: "num" }, s.windows_closed),
            h("td", {}, s.behaviour ? behaviourText(s.behaviour) : "—"),
          ),
        ),
      ),
    ),
    more,
  );
}

export async function render(view) {
  const running = h("section", { "aria-labelledby": "running-title" });
  const all = h("section", { "aria-labelledby": "all-title" });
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

  let wanted = PAGE; // grows by a page with each "Show more"
  let shown = "";
  async function draw() {
    const [active, everything] = await Promise.all([
      listed("status=running&status=paused", 500),
      listed("", wanted),
    ]);
    const key = JSON.stringify([active.items, everything.items, everything.total]);
    if (key === shown) return;
    shown = key;
    keepFocus(view, () => paint(active.items, everything));
  }

  function paint(active, everything) {
    fill(
      running,
      h("h2", { id: "running-title" }, "Running now"),
      active.length
        ? h("div", { class: "running-grid" }, active.map((s) => runningCard(s)))
        : h("p", { class: "empty" }, "No session is running."),
    );
    const more = everything.cursor
      ? h(
          "div",
          { class: "button-row" },
          h(
            "button",
            {
              type: "button",
              onclick: () => {
                wanted += PAGE;
                draw().catch(() => {});
              },
            },
            `Show ${Math.min(PAGE, everything.total - everything.items.length)} more of ${everything.total}`,
          ),
        )
      : null;
    fill(all, h("h2", { id: "all-title" }, "All sessions"), table(everything.items, everything.total, more));
  }

  await draw();
  const timer = setInterval(() => draw().catch(() => {}), REFRESH_MS);
  return () => clearInterval(timer);
}
