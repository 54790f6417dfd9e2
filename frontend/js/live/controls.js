// The session's own controls: start, pause, resume, freeze, stop and abort (each ending asks
// for a reason and a confirmation). Focus stays on the control pressed, or moves to the one
// that replaced it, so a keyboard user never lands on <body>.

import { formError } from "../api.js";
import { fill, h, keepFocus } from "../dom.js";
import { hasEnded } from "./session-state.js";
import { missingDevices } from "./readiness.js";

const REASON_MAX = 500; // POST .../stop and .../abort: {"reason"} up to 500 characters

const button = (label, key, onclick, cls = "") =>
  h("button", { type: "button", class: cls, dataset: { focusKey: key }, onclick: (e) => onclick(e.currentTarget) }, label);

const byKey = (key) => `[data-focus-key="${key}"]`;

/** A confirmation step: the question, an optional reason, "yes" and "keep going". */
function confirmStep({ name, question, reasonLabel, yes, yesKey, onYes, onNo }) {
  const reason = reasonLabel ? h("input", { type: "text", name: `${name}-reason`, maxlength: REASON_MAX, dataset: { focusKey: `${name}-reason` } }) : null;
  return h(
    "span",
    { class: "confirm", role: "group", "aria-label": question },
    h("span", {}, question),
    reason ? h("label", { class: "reason" }, h("span", {}, reasonLabel), reason) : null,
    button(yes, yesKey, (b) => onYes(b, reason ? reason.value.trim() || null : undefined), "danger"),
    button("Keep going", `${name}-no`, onNo),
  );
}

/** The toolbar and its error line; ``act`` (from the page) posts a control and redraws. */
export function controlsPart({ first, act, root }) {
  const toolbar = h("div", { class: "button-row toolbar", role: "group", "aria-label": "Session controls" });
  const error = formError();
  const el = h("div", { class: "head-controls" }, toolbar, error);
  const simulated = first.clock === "simulated";
  let view = null;
  let asking = null; // the confirmation open: "start" | "stop" | "abort"
  let drawn = "";

  // Controls go without a time: the server places them at the session's clock (a time read
  // here may be stale by then, and refused). Only a simulated session's start needs one.
  const post = (path, body, b, focus) => act("POST", path, Object.keys(body).length ? body : undefined, { button: b, errorBox: error, focus });
  const control = (label, key, path, focus, cls) => button(label, key, (b) => post(path, {}, b, byKey(focus)), cls);
  const start = (b) => post("/start", simulated ? { at: new Date().toISOString() } : {}, b, byKey("pause"));

  function ask(which, focus) {
    asking = which;
    draw();
    root.querySelector(byKey(focus)).focus();
  }
  const back = (key) => () => {
    asking = null;
    draw();
    root.querySelector(byKey(key)).focus();
  };
  // After an ending, the survey (or the report) is what comes next.
  const afterEnd = `.survey input, .report-link a`;
  const end = (path) => async (b, reason) => {
    if (await post(path, reason ? { reason } : {}, b, afterEnd)) asking = null;
    draw();
  };

  function buttons() {
    const s = view.session;
    const live = s.status === "running" || s.status === "paused";
    const list = [];
    if (s.status === "created" && asking === "start") {
      const missing = missingDevices(s);
      list.push(
        h(
          "span",
          { class: "confirm warn", role: "group", "aria-label": "Start without every device?" },
          h("span", {}, `Not connected: ${missing.join(" and ")}. Start anyway?`),
          button("Start anyway", "start-anyway", (b) => {
            asking = null;
            start(b);
          }, "primary"),
          button("Wait", "start-wait", back("start")),
        ),
      );
    } else if (s.status === "created") {
      list.push(
        button("Start session", "start", (b) => {
          if (missingDevices(view.session).length) return ask("start", "start-anyway");
          return start(b);
        }, "primary"),
      );
    }
    if (s.status === "running") list.push(control("Pause", "pause", "/pause", "resume"));
    if (s.status === "paused") list.push(control("Resume", "resume", "/resume", "pause", "primary"));
    if (live && s.control === "learner") list.push(control("Freeze learning", "freeze", "/freeze", "unfreeze"));
    if (live && s.control === "frozen") list.push(control("Unfreeze learning", "unfreeze", "/unfreeze", "freeze", "primary"));
    if (live && asking === "stop") {
      list.push(confirmStep({ name: "stop", question: "Stop now? It cannot be resumed.", reasonLabel: "Reason for stopping (optional)", yes: "Yes, stop", yesKey: "stop-yes", onYes: end("/stop"), onNo: back("stop") }));
    } else if (live) {
      list.push(button("Stop session", "stop", () => ask("stop", "stop-reason"), "danger-outline"));
    }
    if (!hasEnded(s) && asking === "abort") {
      list.push(confirmStep({ name: "abort", question: "Abort the session? It ends now and does not count as finished.", reasonLabel: "Reason for aborting", yes: "Yes, abort", yesKey: "abort-yes", onYes: end("/abort"), onNo: back("abort") }));
    } else if (!hasEnded(s) && asking !== "stop") {
      list.push(button("Abort session", "abort", () => ask("abort", "abort-reason"), "quiet-danger"));
    }
    return list;
  }

  function draw() {
    const s = view.session;
    const key = `${s.status}|${s.control}|${asking}|${missingDevices(s).join()}`;
    if (key !== drawn) {
      drawn = key;
      keepFocus(toolbar, () => fill(toolbar, buttons()));
    }
    const offline = view.connection === "lost";
    for (const control of toolbar.querySelectorAll("button, input")) control.disabled = offline;
  }

  function update(next) {
    view = next;
    if (hasEnded(view.session)) asking = null;
    draw();
  }
  return { el, error, update };
}
