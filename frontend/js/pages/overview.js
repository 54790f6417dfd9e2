// The sessions overview: what is running now (one click to watch it) and every session so far.

import { api } from "../api.js";
import { clock, fill, h, keepFocus, statusBadge, when } from "../dom.js";
import { behaviourText, patientsById, protocolShort } from "../store.js";

const REFRESH_MS = 3000;

function runningCard(session, patient) {
  const code = patient ? patient.code : `patient ${session.patient_id}`;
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
      `${session.exercise_total} exercises · ${clock(session.active_seconds)} of ${clock(session.session_seconds)}`,
    ),
    h("a", { class: "button primary", href: `#/sessions/${session.id}` }, "Open live session"),
  );
}

function table(sessions, patients) {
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
      h("caption", { class: "visually-hidden" }, "All sessions, newest first"),
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          ["Session", "Patient", "Created", "Protocol", "Learner", "Status", "Exercises", "Time", "The robot's behaviour"].map(
            (t) => h("th", { scope: "col", class: t === "Learner" ? "wide-only" : null }, t),
          ),
        ),
      ),
      h(
        "tbody",
        {},
        sessions.map((s) => {
          const p = patients.get(s.patient_id);
          return h(
            "tr",
            {},
            h("td", {}, h("a", { href: `#/sessions/${s.id}` }, `Session ${s.id}`)),
            h("td", {}, p ? h("a", { href: `#/patients/${p.id}` }, p.code) : s.patient_id),
            h("td", {}, when(s.created_at)),
            h("td", {}, protocolShort(s.protocol)),
            h("td", { class: "wide-only" }, s.learner),
            h("td", {}, statusBadge(s.status)),
            h("td", { class: "num" }, s.exercise_total),
            h("td", { class: "num" }, clock(s.active_seconds)),
            h("td", {}, s.status === "created" ? "—" : behaviourText(s.behaviour)),
          );
        }),
      ),
    ),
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
  const patients = await patientsById();

  let shown = "";
  async function draw() {
    const sessions = await api("GET", "/sessions");
    const key = JSON.stringify(sessions);
    if (key === shown) return;
    shown = key;
    keepFocus(view, () => paint(sessions));
  }

  function paint(sessions) {
    const active = sessions.filter((s) => s.status === "running" || s.status === "paused");
    fill(
      running,
      h("h2", { id: "running-title" }, "Running now"),
      active.length
        ? h("div", { class: "running-grid" }, active.map((s) => runningCard(s, patients.get(s.patient_id))))
        : h("p", { class: "empty" }, "No session is running."),
    );
    fill(all, h("h2", { id: "all-title" }, "All sessions"), table(sessions, patients));
  }

  await draw();
  const timer = setInterval(() => draw().catch(() => {}), REFRESH_MS);
  return () => clearInterval(timer);
}
