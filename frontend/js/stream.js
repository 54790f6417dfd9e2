// Following a session's log over Server-Sent Events; ids are sequence numbers, so a reconnect
// (the browser's, with Last-Event-ID, or ours, with ?after=) resumes where the stream stopped.

// Every type the log holds (docs/server.md, "The event log"): EventSource delivers named
// events only to listeners for that name.
export const EVENT_TYPES = [
  "created",
  "started",
  "exercise_counted",
  "clock",
  "paused",
  "resumed",
  "clinician_override",
  "override_cleared",
  "learning_frozen",
  "learning_unfrozen",
  "note",
  "survey",
  "scale_health",
  "exercise_held",
  "held_resolved",
  "pose_sampled",
  "stopped",
  "aborted",
  "behaviour_changed",
  "window_closed",
  "learner_iteration",
  "adaptation_gated",
  "finished",
  "message",
];

/**
 * follow(sessionId, {after, onEvent, onConnection}) -> stop().
 * onEvent(entry) for each log entry; onConnection("live" | "reconnecting") when that changes,
 * "live" also after every reconnect, so the page can catch up on anything it missed.
 */
export function follow(sessionId, { after = 0, onEvent, onConnection }) {
  let last = after;
  let source = null;
  let retry = null;
  let stopped = false;
  let delay = 1000;

  function open() {
    source = new EventSource(`/api/sessions/${sessionId}/stream?after=${last}`);
    source.addEventListener("open", () => {
      delay = 1000;
      onConnection("live");
    });
    const handle = (message) => {
      let entry;
      try {
        entry = JSON.parse(message.data);
      } catch {
        return;
      }
      if (typeof entry.seq === "number") {
        if (entry.seq <= last) return; // already seen before a reconnect
        last = entry.seq;
      }
      onEvent(entry);
    };
    for (const type of EVENT_TYPES) source.addEventListener(type, handle);
    source.addEventListener("error", () => {
      if (stopped) return;
      onConnection("reconnecting");
      // CONNECTING: the browser retries by itself, sending Last-Event-ID. CLOSED: it gave up
      // (e.g. the server answered with an error while restarting), so we open a new one.
      if (source.readyState === EventSource.CLOSED) {
        source.close();
        clearTimeout(retry);
        retry = setTimeout(open, delay);
        delay = Math.min(delay * 2, 15000);
      }
    });
  }

  open();
  return () => {
    stopped = true;
    clearTimeout(retry);
    if (source) source.close();
  };
}
