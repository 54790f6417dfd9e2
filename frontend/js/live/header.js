// The page's head: which session, its one state badge, what it is, and (behind "Advanced") the
// researcher's details; the browser tab names the page and the session.

import { h, zoned } from "../dom.js";
import { stateBadge } from "./session-state.js";

// Where the learner started from (GET /api/sessions/{id}: prior).
const priorLine = (p) =>
  !p || p.source === "none"
    ? "nothing (a fresh start)"
    : p.source === "patient"
      ? `this patient's session${p.sessions.length > 1 ? "s" : ""} ${p.sessions.join(", ")}`
      : `the clinic's ${p.patients} other patients (an aggregate)`;

function advanced(session, protocol) {
  const settings = session.settings || {};
  const rows = [
    ["Protocol", protocol ? `${protocol.title} (${session.protocol})` : session.protocol],
    ["Learner", session.learner],
    ["Clock", session.clock === "simulated" ? "simulated (a script moves the session's time)" : "live (the server's time)"],
    ["Window", settings.window_seconds ? `${settings.window_seconds} s` : "—"],
    ["Seed", settings.seed ?? "—"],
    ["Learner started from", priorLine(session.prior)],
  ];
  return h(
    "details",
    { class: "advanced" },
    h("summary", {}, "Advanced: the learner and its settings"),
    h("dl", { class: "pairs small" }, rows.map(([k, v]) => [h("dt", {}, k), h("dd", {}, String(v))])),
  );
}

/** The head; ``controls`` sits in it, always in sight. update(view) keeps badge and title current. */
export function headerPart({ first, patient, protocol }, controls) {
  const badge = h("span", { class: "badge state-badge", role: "status" });
  const code = patient ? patient.code : `patient ${first.patient_id}`;
  const el = h(
    "div",
    { class: "page-head live-head" },
    h(
      "div",
      {},
      h("h1", {}, `Session ${first.id} · `, patient ? h("a", { href: `#/patients/${patient.id}` }, code) : code, " ", badge),
      h(
        "p",
        { class: "muted" },
        `${protocol ? protocol.title : first.protocol} · ${first.personality} patient · created ${zoned(first.created_at)}`,
      ),
      advanced(first, protocol),
    ),
    controls,
  );
  let drawn = "";
  function update({ session, connection, lostWhy }) {
    const [words, cls] = stateBadge(session, connection, lostWhy);
    badge.dataset.connection = connection;
    if (drawn === words) return; // role=status: say it once per change
    drawn = words;
    badge.textContent = words;
    badge.className = `badge state-badge ${cls}`;
    document.title = `Session ${session.id} · ${code} · ${words} · Attune`;
  }
  return { el, update };
}
