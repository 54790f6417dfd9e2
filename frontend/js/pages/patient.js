// One patient: their intake (record one, see the latest) and their sessions over time.

import { api } from "../api.js";
import { clock, day, fill, h, plural, statusBadge, timeZoneName, when } from "../dom.js";
import { historyChart, purge } from "../charts.js";
import { intakeForm, intakeResult } from "../intake.js";
import { listed } from "../session-list.js";
import { behaviourText, instruments as loadInstruments, protocols as loadProtocols, protocolShort, spaceOf } from "../store.js";

function historyTable(sessions) {
  if (!sessions.length) return h("p", { class: "empty" }, "No sessions yet.");
  const lastFinished = sessions.find((s) => s.status === "finished");
  return h(
    "div",
    { class: "table-wrap" },
    h(
      "table",
      {},
      h("caption", { class: "visually-hidden" }, "The patient's sessions, newest first"),
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          ["Session", `Date (${timeZoneName()})`, "Protocol", "Learner", "Status", "Exercises", "Time", "Where the robot ended", ""].map((t) =>
            h("th", { scope: "col", class: t === "Learner" || t === "Protocol" ? "wide-only" : null }, t || h("span", { class: "visually-hidden" }, "Actions")),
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
            h("td", {}, when(s.started_at || s.created_at)),
            h("td", { class: "wide-only" }, protocolShort(s.protocol)),
            h("td", { class: "wide-only" }, s.learner),
            h("td", {}, statusBadge(s.status)),
            h("td", { class: "num" }, s.exercise_total),
            h("td", { class: "num" }, clock(s.active_seconds)),
            h("td", {}, s.status === "created" ? "—" : behaviourText(s.behaviour)),
            h(
              "td",
              { class: "row-actions" },
              s.status === "finished"
                ? h(
                    "a",
                    {
                      class: s === lastFinished ? "button" : null,
                      href: `#/sessions/new?patient=${s.patient_id}&from=${s.id}`,
                      "aria-label": `Start from here: a new session from where session ${s.id} ended`,
                    },
                    "Start from here",
                  )
                : null,
            ),
          ),
        ),
      ),
    ),
  );
}

export async function render(view, { id }) {
  const [patient, intakes, instruments, sessions] = await Promise.all([
    api("GET", `/patients/${id}`),
    api("GET", `/patients/${id}/intakes`),
    loadInstruments(),
    listed({ patient_id: id }, 500).then((page) => page.items),
    loadProtocols(),
  ]);
  const instrumentOf = (name) => instruments.find((i) => i.name === name);
  const latest = h("div", { class: "latest-intake" });
  const formSlot = h("div");
  const personality = h("span");
  const newSession = h("div", { class: "head-actions" });

  function showLatest(intake, justRecorded = false) {
    fill(
      personality,
      intake
        ? h("span", { class: `badge personality-${intake.personality}` }, intake.personality)
        : h("span", { class: "badge" }, "no intake yet"),
    );
    fill(
      newSession,
      intake
        ? h("a", { class: "button primary", href: `#/sessions/new?patient=${patient.id}` }, "New session")
        : h("span", { class: "muted" }, "Record an intake before the first session."),
    );
    fill(
      latest,
      intake
        ? [
            h("h3", { tabindex: "-1" }, justRecorded ? "Intake recorded" : "Latest intake"),
            intakeResult(intake, instrumentOf(intake.instrument)),
          ]
        : h("p", {}, "No intake yet: the intake decides the robot's starting interaction style (extrovert or introvert)."),
    );
  }

  function showForm(open) {
    columns.classList.toggle("form-open", open);
    if (!open) {
      const toggle = h(
        "button",
        { type: "button", "aria-expanded": "false" },
        "Record another intake",
      );
      toggle.addEventListener("click", () => {
        showForm(true);
        formSlot.querySelector("select").focus();
      });
      fill(formSlot, toggle);
      return;
    }
    fill(
      formSlot,
      h("h3", {}, "Record an intake"),
      intakeForm(patient, instruments, (intake) => {
        // The result shows once, as the latest intake; the form closes so it cannot be saved twice.
        showLatest(intake, true);
        showForm(false);
        latest.querySelector("h3").focus();
      }),
    );
  }

  const columns = h("div", { class: "two-col" });
  showLatest(intakes[0]);
  showForm(!intakes.length);

  const chart = h("div", { class: "chart", id: "history-chart" });
  const ended = sessions.filter((s) => s.ended);
  view.append(
    h(
      "div",
      { class: "page-head" },
      h(
        "div",
        {},
        h("h1", {}, `Patient ${patient.code} `, personality),
        h(
          "p",
          { class: "muted" },
          `Born ${patient.birth_year ?? "—"} · registered ${day(patient.created_at)} · ${plural(sessions.length, "session")}`,
        ),
      ),
      newSession,
    ),
    columns,
    h("section", { class: "card", "aria-labelledby": "sessions-title" }, h("h2", { id: "sessions-title" }, "Sessions"), historyTable(sessions)),
  );
  fill(
    columns,
    h("section", { class: "card", "aria-labelledby": "intake-title" }, h("h2", { id: "intake-title" }, "Personality intake"), latest, formSlot),
    sessions.length
      ? h(
          "section",
          { class: "card", "aria-labelledby": "history-title" },
          h("h2", { id: "history-title" }, "Sessions over time"),
          ended.length
            ? [h("p", { class: "hint" }, "Exercises per finished session, and where the robot's behaviour ended each time."), chart]
            : h("p", { class: "empty" }, "The chart shows once a session has finished."),
        )
      : null,
  );
  if (ended.length) {
    historyChart(chart, sessions, await spaceOf(ended[0].protocol, ended[0].personality)).catch((error) =>
      fill(chart, h("p", { class: "form-error", role: "alert" }, error.message)),
    );
  }
  return () => purge(chart);
}
