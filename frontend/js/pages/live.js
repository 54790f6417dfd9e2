// The live (and, after it, the finished) session page: its parts (frontend/js/live/) kept up to
// date from the session's event stream without reloading. Offline, it says so, marks what is
// stale, stops the clock and disables the controls until the stream is back.

import { api, showIn } from "../api.js";
import { h, zonedTime } from "../dom.js";
import { loadPlotly } from "../charts/plotly.js";
import { changesHeld, heldPanel } from "../held.js";
import { follow } from "../stream.js";
import { patientsById, protocols as loadProtocols } from "../store.js";
import { controlsPart } from "../live/controls.js";
import { devicesPart } from "../live/devices.js";
import { deviceTokensPart } from "../live/tokens.js";
import { headerPart } from "../live/header.js";
import { notesPart } from "../live/notes.js";
import { adaptationPart, exercisesPart } from "../live/progress.js";
import { printableCharts } from "../live/print.js";
import { reportMenuPart } from "../live/report-menu.js";
import { robotNowPart } from "../live/robot-now.js";
import { hasEnded } from "../live/session-state.js";
import { surveyPart } from "../live/survey-slot.js";
import { timelinePart } from "../live/timeline.js";

const REFRESH_DELAY_MS = 200; // gather a burst of events into one re-read
const POLL_MS = 5000; // time moves on without events: a live clock, a device falling silent

export async function render(root, { id }) {
  const title = document.title;
  loadPlotly().catch(() => {}); // start fetching the chart library while the data loads
  const [first, timeline, protocols, patients, command] = await Promise.all([
    api("GET", `/sessions/${id}`),
    api("GET", `/sessions/${id}/timeline`),
    loadProtocols(),
    patientsById(),
    api("GET", `/sessions/${id}/robot-command`),
  ]);
  const view = { session: first, timeline, command, connection: "connecting", fetchedAt: Date.now(), lostAt: null };
  const banner = h("p", { class: "notice warning", role: "alert", hidden: true });
  const ctx = {
    id,
    first,
    root,
    parameters: timeline.parameters,
    patient: patients.get(first.patient_id),
    protocol: protocols.find((p) => p.name === first.protocol),
    act,
  };

  const held = heldPanel(id, () => hasEnded(view.session));
  const controls = controlsPart(ctx);
  const header = headerPart(ctx, controls.el);
  const survey = surveyPart(ctx, (updated) => {
    view.session = updated;
    refresh();
  });
  const robotNow = robotNowPart(ctx);
  const exercises = exercisesPart(ctx);
  const adaptation = adaptationPart(ctx);
  const devices = devicesPart(ctx, held, deviceTokensPart(ctx));
  const notes = notesPart(ctx);
  const charts = timelinePart(ctx, (error) => {
    banner.textContent = error.message;
    banner.hidden = false;
  });
  const report = reportMenuPart(ctx);
  const parts = [header, controls, survey, robotNow, exercises, adaptation, devices, notes, charts, report];
  const errors = [controls.error, robotNow.error, notes.error];
  const clockHint = h("p", { class: "hint clock-hint" });

  root.classList.add("live-page");
  root.append(
    header.el,
    clockHint,
    banner,
    survey.el,
    h("div", { class: "live-grid" }, robotNow.el, exercises.el, adaptation.el, devices.el, notes.el),
    ...charts.el,
    report.el,
  );

  function draw() {
    root.dataset.connection = view.connection;
    const s = view.session;
    clockHint.textContent =
      s.clock === "simulated" && !hasEnded(s)
        ? "Simulated clock: a script or the demo moves this session's time; your controls act at the session's own clock" +
          (s.status === "created" ? " (starting takes the present time)." : ".")
        : "";
    for (const part of parts) part.update(view);
  }

  // --- acting and keeping up ---------------------------------------------------------------
  // One control at a time, in the order pressed: a press while another is on its way waits
  // for it (a stop confirmed while the resume before it is still re-read is not lost). The
  // same request pressed again meanwhile is dropped, and so is a control that the answer
  // before it took off the page (a second "Pause" once it reads "Resume").
  let acting = Promise.resolve();
  const inFlight = new Set(); // "POST /pause": the requests pressed and not yet answered

  // Only when the focus is still where the press left it (or was dropped by a redraw): a
  // keyboard user who has moved on meanwhile, e.g. into the stop's reason, keeps their place.
  function moveFocus(selector, key, pressed) {
    const now = document.activeElement;
    if (now && now !== pressed && now !== document.body && now.isConnected) return;
    const target = (selector && root.querySelector(selector)) || (key && root.querySelector(`[data-focus-key="${key}"]`));
    if (target && now !== target) target.focus();
  }

  /** Post a control, re-read, and put focus on ``focus`` (a selector) or back where it was. */
  function act(method, path, body, { button, errorBox, focus }) {
    const request = `${method} ${path}`;
    if (inFlight.has(request)) return Promise.resolve(false);
    inFlight.add(request);
    const pressed = document.activeElement;
    const key = pressed && pressed.dataset ? pressed.dataset.focusKey : null;
    // aria-disabled, not disabled: a disabled button would drop the keyboard focus to <body>.
    if (button) button.setAttribute("aria-disabled", "true");
    const run = acting.then(async () => {
      try {
        if (button && !button.isConnected) return false;
        for (const box of errors) box.hidden = true;
        const updated = await api(method, `/sessions/${id}${path}`, body);
        if (updated && updated.id) view.session = updated;
        await refresh();
        moveFocus(focus, key, pressed);
        return true;
      } catch (error) {
        showIn(errorBox, error);
        moveFocus(null, key, pressed);
        return false;
      } finally {
        inFlight.delete(request);
        if (button) button.removeAttribute("aria-disabled");
      }
    });
    acting = run.catch(() => false);
    return run;
  }

  // A read sent before the connection was lost and answered after (a stopping server finishes
  // what it took) says nothing of the connection now: only one sent since brings the page back.
  let losses = 0;
  // why: "network" (no answer) or "database" (the server answers 503: its database is away).
  function setConnection(how, why = "network") {
    if (how === view.connection && (how !== "lost" || why === view.lostWhy)) return;
    const was = view.connection;
    view.connection = how;
    if (how === "lost") {
      if (was !== "lost") {
        losses += 1;
        view.lostAt = Date.now();
      }
      view.lostWhy = why;
      const asOf = zonedTime(new Date(view.fetchedAt).toISOString());
      banner.textContent =
        why === "database"
          ? `Database unavailable, retrying: the server answers but cannot reach its database. The figures below are from ${asOf} and the controls are off; the scale keeps its pencils and nothing is lost. The page catches up by itself when the database is back.`
          : `Connection lost: the figures below are from ${asOf} and the controls are off. The page catches up by itself when the server answers again.`;
      banner.hidden = false;
    }
    draw();
  }

  async function read() {
    const sentAfter = losses;
    try {
      const [session, timeline] = await Promise.all([api("GET", `/sessions/${id}`), api("GET", `/sessions/${id}/timeline`)]);
      if (sentAfter !== losses) return;
      if (view.command.version !== session.behaviour_version) view.command = await api("GET", `/sessions/${id}/robot-command`);
      Object.assign(view, { session, timeline, fetchedAt: Date.now() });
      if (view.connection === "lost") view.connection = "live";
      banner.hidden = true;
      draw();
    } catch (error) {
      if (error.status === 401) return;
      if (error.status === 0) return setConnection("lost");
      if (error.status === 503) return setConnection("lost", "database");
      banner.textContent = `Could not update the page: ${error.message} It catches up by itself when the server answers again.`;
      banner.hidden = false;
    }
  }

  // One re-read at a time; a request while one waits to start joins it.
  let chain = Promise.resolve();
  let queued = null;
  function refresh() {
    if (!queued) {
      queued = chain.then(() => {
        queued = null;
        return read();
      });
      chain = queued;
    }
    return queued;
  }

  let pending = null;
  function schedule() {
    if (pending) return;
    pending = setTimeout(() => {
      pending = null;
      refresh();
    }, REFRESH_DELAY_MS);
  }

  await held.update().catch(() => {}); // before the page is live: no redraw races a click
  draw();

  const stop = follow(id, {
    after: first.last_seq,
    onEvent(entry) {
      // The total is in the event itself: show it at once, the rest after the re-read.
      if (entry.type === "exercise_counted" && entry.data && entry.data.exercise_total != null) exercises.showTotal(entry.data.exercise_total);
      if (changesHeld(entry)) held.update().catch(() => {});
      schedule();
    },
    onConnection(how) {
      if (how === "unavailable") {
        banner.textContent = "Live updates are off (the server did not list its event types): the page re-reads every few seconds instead.";
        banner.hidden = false;
        return;
      }
      // "live": catch up on anything missed while away (that re-read marks the page live).
      if (how === "live") {
        view.connection = view.connection === "connecting" ? "live" : view.connection;
        draw();
        schedule();
      } else {
        // Keep what is known of why; a re-read tells a dead server from an absent database.
        setConnection("lost", view.connection === "lost" ? view.lostWhy : "network");
        schedule();
      }
    },
  });

  const ticker = setInterval(() => exercises.tick(view), 1000);
  const poll = setInterval(() => {
    if (!hasEnded(view.session)) schedule();
  }, POLL_MS);
  const unprint = printableCharts(root);

  return () => {
    stop();
    clearInterval(ticker);
    clearInterval(poll);
    clearTimeout(pending);
    unprint();
    charts.close();
    document.title = title;
  };
}
