// Following a session's log over Server-Sent Events; ids are sequence numbers, so a reconnect
// (the browser's, with Last-Event-ID, or ours, with ?after=) resumes where the stream stopped.

import { api } from "./api.js";

let types = null;

/**
 * Every type the log holds, from the server's one definition (GET /api/event-types):
 * EventSource delivers named events only to listeners for that name.
 */
export function eventTypes() {
  if (!types) {
    types = api("GET", "/event-types").then(
      (answer) => answer.items.map((item) => item.type),
      (error) => {
        types = null;
        throw error;
      },
    );
  }
  return types;
}

/**
 * follow(sessionId, {after, onEvent, onConnection}) -> stop().
 * onEvent(entry) for each log entry; onConnection("live" | "reconnecting" | "unavailable") when
 * that changes, "live" also after every reconnect, so the page can catch up on anything it
 * missed; "unavailable": the list of event types could not be read, the page does not follow.
 */
export function follow(sessionId, { after = 0, onEvent, onConnection }) {
  let last = after;
  let source = null;
  let retry = null;
  let stopped = false;
  let delay = 1000;

  function open(names) {
    if (stopped) return;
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
    for (const type of names) source.addEventListener(type, handle);
    source.addEventListener("error", () => {
      if (stopped) return;
      onConnection("reconnecting");
      // CONNECTING: the browser retries by itself, sending Last-Event-ID. CLOSED: it gave up
      // (e.g. the server answered with an error while restarting), so we open a new one.
      if (source.readyState === EventSource.CLOSED) {
        source.close();
        clearTimeout(retry);
        retry = setTimeout(() => open(names), delay);
        delay = Math.min(delay * 2, 15000);
      }
    });
  }

  function start() {
    eventTypes().then(open, (error) => {
      if (stopped) return;
      if (error.status === 0) {
        // The server does not answer yet: ask again, as the stream itself would.
        onConnection("reconnecting");
        retry = setTimeout(start, delay);
        delay = Math.min(delay * 2, 15000);
        return;
      }
      // No guessed list instead: a page that silently missed a new type would show stale data.
      console.error(`Live updates are off: GET /api/event-types failed (${error.message})`);
      onConnection("unavailable");
    });
  }

  start();
  return () => {
    stopped = true;
    clearTimeout(retry);
    if (source) source.close();
  };
}
