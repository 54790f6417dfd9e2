// The exercises so far (or, scored by motion capture, the behaviours and their rewards) and the
// session's time; whether the learner adapts. Offline, the figures say they are from the last
// update and the clock stops.

import { clock, h, zonedTime } from "../dom.js";
import { adaptationWords, CONTROL_WORDS, hasEnded, isScored, scoreText, scoredByPose } from "./session-state.js";

/** Session seconds now: a live running session's time moves on between reads, and stops where
 * it was when the connection was lost. */
export function elapsedNow({ session: s, fetchedAt, connection, lostAt }) {
  if (s.clock !== "live" || s.status !== "running") return s.active_seconds;
  const until = connection === "lost" ? lostAt : Date.now();
  return Math.min(s.active_seconds + (until - fetchedAt) / 1000, s.session_seconds);
}

/** What the card says of the windows so far: exercises counted, or behaviours scored. */
function windowsLine(s, byPose) {
  const last = s.windows[s.windows.length - 1];
  if (byPose) {
    const n = s.windows.filter(isScored).length;
    const running = s.window ? ` Behaviour ${s.window.index + 1} runs (${clock(s.window.start)}–${clock(s.window.end)}).` : "";
    return (last ? `${n} behaviour${n === 1 ? "" : "s"} scored; the last: ${scoreText(last)}.` : "No behaviour has been scored yet.") + running;
  }
  if (s.window) return `This window: ${s.window.exercises} (window ${s.window.index + 1}, ${clock(s.window.start)}–${clock(s.window.end)})`;
  return last ? `${s.windows.length} windows; the last one: ${last.exercises}` : "No window has run yet.";
}

export function exercisesPart({ protocol }) {
  const byPose = scoredByPose(protocol);
  // A motion-capture session counts no exercises: its card tells the behaviours' rewards.
  const total = h("p", { class: "big-number", id: "exercise-total", hidden: byPose });
  const windowLine = h("p", {});
  const progress = h("progress", { max: 1, value: 0, "aria-label": "Session time" });
  const timeLine = h("p", { class: "muted" });
  const stale = h("p", { class: "stale-note", hidden: true });
  const el = h("section", { class: "card exercises", "aria-labelledby": "ex-title" }, h("h2", { id: "ex-title" }, byPose ? "Behaviours" : "Exercises"), total, windowLine, progress, timeLine, stale);

  function tick(view) {
    const s = view.session;
    const elapsed = elapsedNow(view);
    progress.value = s.session_seconds ? elapsed / s.session_seconds : 0;
    timeLine.textContent = `Session time ${clock(elapsed)} of ${clock(s.session_seconds)}${s.status === "paused" ? " (paused)" : ""}`;
  }

  function update(view) {
    const s = view.session;
    total.textContent = String(s.exercise_total);
    windowLine.textContent = windowsLine(s, byPose);
    const offline = view.connection === "lost" && !hasEnded(s);
    el.classList.toggle("stale", offline);
    stale.hidden = !offline;
    stale.textContent = offline ? `As of ${zonedTime(new Date(view.fetchedAt).toISOString())}: not updated while the connection is lost.` : "";
    tick(view);
  }

  /** The exercise total from an event, before the page re-reads the rest. */
  function showTotal(n) {
    total.textContent = String(n);
  }
  return { el, update, tick, showTotal };
}

function learnerLine(summary) {
  if (!summary) return "";
  if (summary.learner === "pgrl") {
    return `Iteration ${summary.iteration + 1}, trial ${Math.min(summary.trial, summary.trials_per_iteration)} of ${summary.trials_per_iteration}.`;
  }
  return "";
}

export function adaptationPart({ protocol }) {
  const unit = scoredByPose(protocol) ? "behaviour" : "window";
  const state = h("p", { class: "adapt-state" });
  const learnt = h("p", {});
  const control = h("p", { class: "muted" });
  const gate = h("p", { class: "muted" });
  const engine = h("p", { class: "muted" });
  const el = h(
    "section",
    { class: "card adaptation", "aria-labelledby": "ad-title" },
    h("h2", { id: "ad-title" }, "Adaptation"),
    state,
    learnt,
    control,
    h("details", { class: "advanced" }, h("summary", {}, "Advanced: the learner's state"), gate, engine),
  );
  function update({ session: s }) {
    const [words, cls] = adaptationWords(s);
    state.textContent = words;
    state.className = `adapt-state ${cls}`;
    const n = s.learner_summary ? s.learner_summary.windows : s.windows.length;
    learnt.textContent = `${n} ${unit}${n === 1 ? "" : "s"} learnt from.`;
    control.textContent = hasEnded(s) || s.status === "created" ? "" : CONTROL_WORDS[s.control] || "";
    gate.textContent = s.gate_message ? `Gate: ${s.gate_message}` : "";
    engine.textContent = `Learner ${s.learner}. ${learnerLine(s.learner_summary)}`;
  }
  return { el, update };
}
