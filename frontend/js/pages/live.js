// The live session: the robot's behaviour, exercises, adaptation, the scale, the charts and the
// clinician's controls, kept up to date from the session's event stream without reloading.

import { api, formError, showIn } from "../api.js";
import { clock, field, fill, h, keepFocus, statusBadge, timeOfDay, when } from "../dom.js";
import { activeSecondsAt, levelHistogram, loadPlotly, policyChart, purge } from "../charts.js";
import { changesHeld, heldPanel } from "../held.js";
import { valueInput, valueText } from "../parameters.js";
import { follow } from "../stream.js";
import { surveyForm, surveySummary } from "../survey.js";
import { patientsById, protocols as loadProtocols } from "../store.js";

// Where the learner started from (GET /api/sessions/{id}: prior).
const priorLine = (p) =>
  !p || p.source === "none"
    ? "nothing (a fresh start)"
    : p.source === "patient"
      ? `this patient's session${p.sessions.length > 1 ? "s" : ""} ${p.sessions.join(", ")}`
      : `the clinic's ${p.patients} other patients (an aggregate)`;

// The formats GET /api/sessions/{id}/report gives, as the clinician reads them.
const REPORT_FORMATS = [
  ["pdf", "PDF"],
  ["csv", "CSV tables (zip)"],
  ["json", "JSON (for import)"],
  ["fhir", "FHIR bundle"],
];

const REFRESH_DELAY_MS = 200; // gather a burst of events into one re-read
const LIVE_POLL_MS = 5000; // a live session's time moves on without events

const CONTROL_WORDS = {
  learner: "The learner decides the behaviour.",
  override: "Set by hand: the learner waits until you give control back.",
  frozen: "Learning frozen: the robot holds its behaviour.",
};

function behaviourTag(session) {
  if (session.status === "created") return ["Not started", "tag-idle"];
  if (session.status === "finished" || session.status === "aborted") return ["Where it ended", "tag-idle"];
  if (session.control === "override") return ["Set by hand", "tag-override"];
  if (session.control === "frozen") return ["Learning frozen", "tag-frozen"];
  if (session.trial) return ["Trial", "tag-trial"];
  return ["Holding", "tag-hold"];
}

function learnerLine(summary) {
  if (!summary) return "";
  if (summary.learner === "pgrl") {
    return `Iteration ${summary.iteration + 1}, trial ${Math.min(summary.trial, summary.trials_per_iteration)} of ${summary.trials_per_iteration}; ${summary.windows} windows learnt from.`;
  }
  return `${summary.windows} window${summary.windows === 1 ? "" : "s"} learnt from.`;
}

function healthView(health) {
  if (!health) return h("p", { class: "muted" }, "No report from the scale bridge yet.");
  const words = { ok: "Working", warning: "Warning", error: "Not working" };
  return [
    h("p", { class: "health-line" }, h("span", { class: `badge health-${health.status}` }, words[health.status] || health.status)),
    health.problems && health.problems.length
      ? h("ul", { class: "problems" }, health.problems.map((p) => h("li", {}, p)))
      : null,
    h(
      "dl",
      { class: "pairs small" },
      h("dt", {}, "Last reading"),
      h(
        "dd",
        {},
        health.last_reading_grams == null ? "—" : `${health.last_reading_grams} g`,
        health.seconds_since_reading == null ? "" : ` (${Math.round(health.seconds_since_reading)} s before the report)`,
      ),
      h("dt", {}, "Waiting to send"),
      h("dd", {}, `${health.spool} event${health.spool === 1 ? "" : "s"}`),
      health.held ? [h("dt", {}, "Not counted, held"), h("dd", {}, `${health.held} event${health.held === 1 ? "" : "s"}`)] : null,
      h("dt", {}, "Reported"),
      h("dd", {}, timeOfDay(health.at)),
    ),
  ];
}

export async function render(view, { id }) {
  const state = { session: null, timeline: null, command: null, commandVersion: null };
  loadPlotly().catch(() => {}); // start fetching the chart library while the data loads
  const [first, timeline, protocols, patients] = await Promise.all([
    api("GET", `/sessions/${id}`),
    api("GET", `/sessions/${id}/timeline`),
    loadProtocols(),
    patientsById(),
  ]);
  state.session = first;
  state.timeline = timeline;
  const patient = patients.get(first.patient_id);
  const protocol = protocols.find((p) => p.name === first.protocol);
  const parameters = timeline.parameters;
  let fetchedAt = Date.now();

  // --- the page's parts, built once, filled on every update -------------------------------
  const status = h("span");
  const connection = h("span", { class: "connection", role: "status" });
  const banner = h("p", { class: "notice warning", role: "alert", hidden: true });
  const surveySlot = h("section", { class: "card survey", hidden: true });
  const behaviourTitle = h("span", { class: "tag" });
  const behaviourList = h("dl", { class: "behaviour", "aria-live": "polite" });
  const sayLine = h("blockquote", { class: "say" });
  const total = h("p", { class: "big-number", id: "exercise-total" });
  const windowLine = h("p", {});
  const timeLine = h("p", { class: "muted" });
  const progress = h("progress", { max: 1, value: 0, "aria-label": "Session time" });
  const adaptState = h("p", { class: "adapt-state" });
  const gateLine = h("p", { class: "muted" });
  const learnerText = h("p", {});
  const controlText = h("p", { class: "muted" });
  const scale = h("div");
  const held = heldPanel(id);
  // The session's own controls sit in the page's head, where they are always in sight.
  const toolbar = h("div", { class: "button-row toolbar", role: "group", "aria-label": "Session controls" });
  const toolbarError = formError();
  const overrideSlot = h("div", { class: "override-slot" });
  const overrideError = formError();
  const noteSlot = h("div");
  const noteError = formError();
  const clockHint = h("p", { class: "hint" });
  const policy = h("div", { class: "chart", id: "policy-chart" });
  const histograms = parameters.map((p) => h("div", { class: "chart histogram", id: `hist-${p.name}`, dataset: { parameter: p.name } }));
  const histogramNote = h("p", { class: "hint" });
  const log = h("div", { class: "log-box", tabindex: 0, role: "region", "aria-label": "Log entries, newest first" });
  const report = h("div", { class: "report-link", hidden: true });

  view.append(
    h(
      "div",
      { class: "page-head live-head" },
      h(
        "div",
        {},
        h("h1", {}, `Session ${first.id} · `, patient ? h("a", { href: `#/patients/${patient.id}` }, patient.code) : `patient ${first.patient_id}`, " ", status, " ", connection),
        h(
          "p",
          { class: "muted" },
          `${protocol ? protocol.title : first.protocol} · ${first.personality} · learner ${first.learner} · ${first.clock} clock · created ${when(first.created_at)}`,
          ` · started from ${priorLine(first.prior)}`,
        ),
      ),
      h("div", { class: "head-controls" }, toolbar, toolbarError),
    ),
    clockHint,
    banner,
    surveySlot,
    h(
      "div",
      { class: "live-grid" },
      h(
        "section",
        { class: "card now", "aria-labelledby": "now-title" },
        h("div", { class: "card-head" }, h("h2", { id: "now-title" }, "The robot now"), behaviourTitle),
        behaviourList,
        sayLine,
        overrideSlot,
        overrideError,
      ),
      h("section", { class: "card", "aria-labelledby": "ex-title" }, h("h2", { id: "ex-title" }, "Exercises"), total, windowLine, progress, timeLine),
      h("section", { class: "card", "aria-labelledby": "ad-title" }, h("h2", { id: "ad-title" }, "Adaptation"), adaptState, gateLine, learnerText, controlText),
      h("section", { class: "card", "aria-labelledby": "scale-title" }, h("h2", { id: "scale-title" }, "Scale"), scale, held.panel),
      h("section", { class: "card notes", "aria-labelledby": "log-title" }, h("h2", { id: "log-title" }, "Clinician's log"), noteSlot, noteError, log),
    ),
    h("section", { class: "card", "aria-labelledby": "policy-title" }, h("h2", { id: "policy-title" }, "Policy evolution"), h("p", { class: "hint" }, "Each parameter's level over session time; shaded: the learner's trial (perturbed) windows. Bars: exercises per window; triangles: your actions and notes."), policy),
    h("section", { class: "card", "aria-labelledby": "hist-title" }, h("h2", { id: "hist-title" }, "Time per level"), histogramNote, h("div", { class: "histograms" }, histograms)),
    report,
  );

  // --- controls ----------------------------------------------------------------------------
  const simulated = first.clock === "simulated";
  const atNow = () => ({ at: new Date().toISOString() });
  const atClock = () => ({ at: state.session.clock_time || new Date().toISOString() });

  async function act(method, path, body, button, errorBox) {
    for (const box of [toolbarError, overrideError, noteError]) box.hidden = true;
    if (button) button.disabled = true;
    try {
      const updated = await api(method, `/sessions/${id}${path}`, body);
      if (updated && updated.id) state.session = updated;
      await refresh();
      return true;
    } catch (error) {
      showIn(errorBox, error);
      return false;
    } finally {
      if (button) button.disabled = false;
    }
  }

  const button = (label, key, onclick, cls = "") =>
    h("button", { type: "button", class: cls, dataset: { focusKey: key }, onclick: (e) => onclick(e.currentTarget) }, label);
  const control = (label, key, method, path, body, cls) =>
    button(label, key, (b) => act(method, path, typeof body === "function" ? body() : body, b, toolbarError), cls);

  let confirmingStop = false;
  let drawnControls = "";
  const overrideParam = h("select", { name: "override-parameter", dataset: { focusKey: "override-parameter" } });
  let overrideLevel = null;
  const overrideSlotLevel = h("div", { class: "override-level" });
  for (const p of parameters) overrideParam.append(h("option", { value: p.name }, p.title));
  function syncLevels() {
    // A level list for a parameter with levels, a number within bounds for a continuous one.
    const p = parameters.find((x) => x.name === overrideParam.value);
    const now = state.session.behaviour.find((b) => b.name === p.name) || {};
    overrideLevel = valueInput(p, { name: "override-level", current: now.level ?? now.value ?? null, required: true, dataset: { focusKey: "override-level" } });
    fill(overrideSlotLevel, field(p.entry.label, overrideLevel, { hint: p.entry.hint }));
  }
  overrideParam.addEventListener("change", syncLevels);
  syncLevels();
  const noteText = h("textarea", { name: "note", rows: 2, maxlength: 2000, dataset: { focusKey: "note" } });
  const overrideForm = h(
    "form",
    {
      class: "inline override",
      "aria-label": "Set a parameter by hand",
      onsubmit: async (e) => {
        e.preventDefault();
        const body = { parameters: { [overrideParam.value]: overrideLevel.readValue() } };
        await act("POST", "/override", body, e.submitter, overrideError);
      },
    },
    field("Set by hand", overrideParam),
    overrideSlotLevel,
    h("button", { type: "submit", dataset: { focusKey: "override" } }, "Set"),
  );
  const noteForm = h(
    "form",
    {
      class: "inline note",
      "aria-label": "Add a note",
      onsubmit: async (e) => {
        e.preventDefault();
        if (!noteText.value.trim()) {
          showIn(noteError, "Write the note first.");
          noteText.focus();
          return;
        }
        if (await act("POST", "/notes", { text: noteText.value.trim() }, e.submitter, noteError)) noteText.value = "";
      },
    },
    field("Note for the timeline", noteText),
    h("button", { type: "submit", dataset: { focusKey: "add-note" } }, "Add note"),
  );

  function drawControls() {
    const s = state.session;
    const key = `${s.status}|${s.control}|${confirmingStop}`;
    if (key === drawnControls) return;
    drawnControls = key;
    const live = s.status === "running" || s.status === "paused";
    const ended = s.status === "finished" || s.status === "aborted";
    const buttons = [];
    if (s.status === "created") buttons.push(control("Start session", "start", "POST", "/start", () => (simulated ? atNow() : undefined), "primary"));
    if (s.status === "running") buttons.push(control("Pause", "pause", "POST", "/pause", () => (simulated ? atClock() : undefined)));
    if (s.status === "paused") buttons.push(control("Resume", "resume", "POST", "/resume", () => (simulated ? atClock() : undefined), "primary"));
    if (live && s.control === "learner") buttons.push(control("Freeze learning", "freeze", "POST", "/freeze"));
    if (live && s.control === "frozen") buttons.push(control("Unfreeze learning", "unfreeze", "POST", "/unfreeze", undefined, "primary"));
    if (live && confirmingStop) {
      buttons.push(
        h(
          "span",
          { class: "confirm", role: "group", "aria-label": "Confirm stopping" },
          "Stop now? It cannot be resumed.",
          button("Yes, stop", "stop-yes", async (b) => {
            confirmingStop = false;
            await act("POST", "/stop", simulated ? atClock() : undefined, b, toolbarError);
            draw();
          }, "danger"),
          button("Keep going", "stop-no", () => {
            confirmingStop = false;
            draw();
            toolbar.querySelector('[data-focus-key="stop"]').focus();
          }),
        ),
      );
    } else if (live) {
      buttons.push(button("Stop session", "stop", () => {
        confirmingStop = true;
        draw();
        toolbar.querySelector('[data-focus-key="stop-yes"]').focus();
      }, "danger-outline"));
    }
    keepFocus(toolbar, () => fill(toolbar, buttons));
    keepFocus(overrideSlot, () =>
      fill(
        overrideSlot,
        live ? overrideForm : null,
        live && s.control === "override"
          ? button("Give control back to the learner", "clear-override", (b) => act("DELETE", "/override", undefined, b, overrideError), "primary")
          : null,
      ),
    );
    keepFocus(noteSlot, () => fill(noteSlot, s.status === "aborted" ? null : noteForm));
    clockHint.textContent =
      simulated && !ended
        ? "Simulated clock: a script or the demo moves this session's time; your controls act at the session's own clock" +
          (s.status === "created" ? " (starting takes the present time)." : ".")
        : "";
  }

  // --- drawing -----------------------------------------------------------------------------
  function elapsedNow() {
    const s = state.session;
    if (s.clock === "live" && s.status === "running") return s.active_seconds + (Date.now() - fetchedAt) / 1000;
    return s.active_seconds;
  }

  function drawTime() {
    const s = state.session;
    const elapsed = Math.min(elapsedNow(), s.session_seconds);
    progress.value = s.session_seconds ? elapsed / s.session_seconds : 0;
    timeLine.textContent = `Session time ${clock(elapsed)} of ${clock(s.session_seconds)}${s.status === "paused" ? " (paused)" : ""}`;
  }

  function drawBehaviour() {
    const s = state.session;
    const [words, cls] = behaviourTag(s);
    behaviourTitle.textContent = words;
    behaviourTitle.className = `tag ${cls}`;
    fill(
      behaviourList,
      s.behaviour.map((p) => {
        const title = (parameters.find((x) => x.name === p.name) || {}).title || p.name;
        return h("div", { class: "param", dataset: { parameter: p.name } }, h("dt", {}, title), h("dd", {}, p.label));
      }),
    );
    const lines = state.command ? state.command.script : [];
    const index = s.window ? s.window.index : s.windows.length;
    if (lines.length && s.status !== "created") fill(sayLine, `“${lines[index % lines.length]}”`);
    else if (lines.length) fill(sayLine, h("span", { class: "muted" }, `It will say, for example: “${lines[0]}”`));
    else fill(sayLine);
  }

  function drawNumbers() {
    const s = state.session;
    total.textContent = String(s.exercise_total);
    if (s.window) {
      windowLine.textContent = `This window: ${s.window.exercises} (window ${s.window.index + 1}, ${clock(s.window.start)}–${clock(s.window.end)})`;
    } else {
      const last = s.windows[s.windows.length - 1];
      windowLine.textContent = last ? `${s.windows.length} windows; the last one: ${last.exercises}` : "No window has run yet.";
    }
    drawTime();
    const ended = s.status === "finished" || s.status === "aborted";
    adaptState.textContent = ended ? "Session over" : s.adapting ? "Adapting" : "Holding";
    adaptState.className = `adapt-state ${ended ? "" : s.adapting ? "adapting" : "holding"}`;
    gateLine.textContent = s.gate_message;
    learnerText.textContent = `Learner ${s.learner}: ${learnerLine(s.learner_summary)}`;
    controlText.textContent = ended ? "" : CONTROL_WORDS[s.control] || "";
    fill(scale, healthView(s.scale_health));
  }

  function drawCharts() {
    const t = state.timeline;
    const s = state.session;
    const preferred = t.survey ? t.survey.preferred : null;
    const failed = (error) => {
      banner.textContent = error.message;
      banner.hidden = false;
    };
    policyChart(policy, t, s).catch(failed);
    parameters.forEach((p, i) =>
      levelHistogram(histograms[i], p, t.seconds_at_level[p.name], preferred ? preferred[p.name] : null).catch(failed),
    );
    histogramNote.textContent = preferred
      ? "Share of session time at each level (Tapus 2008 Fig. 6–9); the cross marks the level the patient said they preferred."
      : "Share of session time at each level (Tapus 2008 Fig. 6–9); after the survey, a cross marks the patient's stated preference.";
  }

  function drawLog() {
    const t = state.timeline;
    const words = {
      clinician_override: (d) => `Set by hand: ${Object.entries(d.parameters).map(([k, v]) => `${k} ${labelOf(k, v)}`).join(", ")}`,
      override_cleared: () => "Control given back to the learner",
      learning_frozen: () => "Learning frozen",
      learning_unfrozen: () => "Learning unfrozen",
      note: (d) => `Note: ${d.text}`,
      paused: () => "Paused",
      resumed: () => "Resumed",
      adaptation_gated: (d) => d.message.charAt(0).toUpperCase() + d.message.slice(1),
    };
    const marks = t.marks.filter((m) => words[m.type]).reverse(); // newest first
    fill(
      log,
      marks.length
        ? h(
            "ol",
            { class: "log", reversed: true },
            marks.map((m) =>
              h("li", { dataset: { type: m.type } }, h("span", { class: "log-time" }, clock(activeSecondsAt(m.at, state.session.started_at, t.marks))), " ", words[m.type](m.data)),
            ),
          )
        : h("p", { class: "muted" }, "Nothing yet: overrides, pauses and notes appear here."),
    );
  }

  function labelOf(name, value) {
    const p = parameters.find((x) => x.name === name);
    return p ? valueText(p, value) : value;
  }

  let surveyOpen = false;
  let drawnSurvey = "";
  function drawSurvey() {
    const s = state.session;
    const show = s.status === "finished";
    const key = `${show}|${JSON.stringify(s.survey)}|${surveyOpen}`;
    if (key === drawnSurvey) return;
    drawnSurvey = key;
    surveySlot.hidden = !show;
    report.hidden = !(s.status === "finished" || s.status === "aborted");
    const url = (format) => `/api/sessions/${s.id}/report?format=${format}`;
    fill(
      report,
      h("a", { href: url("html"), target: "_blank", rel: "noopener" }, "Open the session report"),
      h("span", { class: "hint" }, " (opens in a new tab) · download: "),
      ...REPORT_FORMATS.flatMap(([format, label], i) => [
        i ? " · " : "",
        h("a", { href: url(format), download: "", "data-format": format }, label),
      ]),
    );
    if (!show) return;
    if (!s.survey || surveyOpen) {
      fill(
        surveySlot,
        surveyForm(s, parameters, (updated) => {
          state.session = updated;
          surveyOpen = false;
          refresh();
        }),
      );
      return;
    }
    const change = h("button", { type: "button" }, "Change the survey");
    change.addEventListener("click", () => {
      surveyOpen = true;
      drawSurvey();
      surveySlot.querySelector("input").focus();
    });
    fill(
      surveySlot,
      h("h2", {}, "The patient's survey"),
      surveySummary(s.survey, parameters),
      h("p", { class: "hint" }, "The crosses on the time-per-level charts below mark these preferences."),
      change,
    );
  }

  function draw() {
    const s = state.session;
    fill(status, statusBadge(s.status));
    drawBehaviour();
    drawNumbers();
    drawControls();
    drawSurvey();
    drawLog();
    drawCharts();
  }

  // --- keeping up ---------------------------------------------------------------------------
  let pending = null;
  let inFlight = false;
  let again = false;

  async function refresh() {
    if (inFlight) {
      again = true;
      return;
    }
    inFlight = true;
    try {
      const [session, timeline] = await Promise.all([api("GET", `/sessions/${id}`), api("GET", `/sessions/${id}/timeline`)]);
      state.session = session;
      state.timeline = timeline;
      fetchedAt = Date.now();
      if (state.commandVersion !== session.behaviour_version) {
        state.command = await api("GET", `/sessions/${id}/robot-command`);
        state.commandVersion = state.command.version;
      }
      banner.hidden = true;
      draw();
    } catch (error) {
      if (error.status === 401) return;
      banner.textContent = `Could not update the page: ${error.message} It catches up by itself when the server answers again.`;
      banner.hidden = false;
    } finally {
      inFlight = false;
      if (again) {
        again = false;
        schedule();
      }
    }
  }

  function schedule() {
    if (pending) return;
    pending = setTimeout(() => {
      pending = null;
      refresh();
    }, REFRESH_DELAY_MS);
  }

  state.command = await api("GET", `/sessions/${id}/robot-command`);
  state.commandVersion = state.command.version;
  await held.update().catch(() => {}); // before the page is live: no redraw races a click
  draw();

  const stop = follow(id, {
    after: first.last_seq,
    onEvent(entry) {
      // The total is in the event itself: show it at once, the rest after the re-read.
      if (entry.type === "exercise_counted" && entry.data && entry.data.exercise_total != null) {
        total.textContent = String(entry.data.exercise_total);
      }
      if (changesHeld(entry)) held.update().catch(() => {});
      schedule();
    },
    onConnection(how) {
      connection.className = `connection ${how}`;
      connection.textContent = how === "live" ? "Live" : "Reconnecting…";
      // "live": catch up on anything missed while away; "reconnecting": a re-read says whether
      // the server is down (the banner tells) or the sign-in has ended (back to sign-in).
      schedule();
    },
  });
  connection.className = "connection reconnecting";
  connection.textContent = "Connecting…";

  const ticker = setInterval(drawTime, 1000);
  const poll = setInterval(() => {
    if (state.session.clock === "live" && state.session.status === "running") schedule();
  }, LIVE_POLL_MS);

  return () => {
    stop();
    clearInterval(ticker);
    clearInterval(poll);
    clearTimeout(pending);
    for (const el of [policy, ...histograms]) purge(el);
  };
}
