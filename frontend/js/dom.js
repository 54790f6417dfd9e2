// Building the page from data without innerHTML: text from the API is always text, never markup.

/** h("button", {class: "primary", onclick: fn}, "Start") -> an element. */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2), value);
    } else if (key === "class") {
      el.className = value;
    } else if (key === "dataset") {
      Object.assign(el.dataset, value);
    } else if (key === "value" || key === "checked" || key === "selected") {
      el[key] = value;
    } else if (value === true) {
      el.setAttribute(key, "");
    } else {
      el.setAttribute(key, String(value));
    }
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
}

/** Replace everything inside ``el`` with ``children``. */
export function fill(el, ...children) {
  el.replaceChildren();
  append(el, children);
  return el;
}

let counter = 0;
/** A unique id for tying labels, hints and errors to their inputs. */
export function uid(prefix = "f") {
  counter += 1;
  return `${prefix}-${counter}`;
}

/** A labelled field: label, the input, an optional hint and a slot for its error. */
export function field(label, input, { hint, apiField } = {}) {
  if (!input.id) input.id = uid("in");
  const error = h("p", { class: "field-error", id: `${input.id}-error`, hidden: true, role: "alert" });
  const describedBy = [error.id];
  let hintEl = null;
  if (hint) {
    hintEl = h("p", { class: "hint", id: `${input.id}-hint` }, hint);
    describedBy.unshift(hintEl.id);
  }
  input.setAttribute("aria-describedby", describedBy.join(" "));
  if (apiField) input.dataset.apiField = apiField;
  return h("div", { class: "field" }, h("label", { for: input.id }, label), input, hintEl, error);
}

/** Minutes:seconds of a duration in seconds, e.g. 754 -> "12:34". */
export function clock(seconds) {
  const s = Math.max(0, Math.floor(seconds || 0));
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, "0")}`;
}

// Times show in the clinic's time zone (GET /api/time's timezone), the same on every computer.
let zone = null; // null until the server names it: this browser's own zone
let formats = formatsIn(undefined);

function formatsIn(timeZone) {
  return {
    date: new Intl.DateTimeFormat(undefined, { dateStyle: "medium", timeStyle: "short", timeZone }),
    day: new Intl.DateTimeFormat(undefined, { dateStyle: "medium", timeZone }),
    time: new Intl.DateTimeFormat(undefined, { timeStyle: "medium", timeZone }),
  };
}

/** Show every time from now on in ``name`` (an IANA zone); an unknown name keeps the browser's. */
export function setTimeZone(name) {
  try {
    formats = formatsIn(name || undefined);
    zone = name || null;
  } catch {
    // RangeError: this browser does not know the zone; its own zone, labelled as such, is honest.
    formats = formatsIn(undefined);
    zone = null;
  }
}

/** The zone times are shown in, for labels: "Europe/Paris". */
export function timeZoneName() {
  return zone || formats.date.resolvedOptions().timeZone;
}

export function when(iso) {
  return iso ? formats.date.format(new Date(iso)) : "—";
}

/** A moment with its zone, where no column header says it: "16 Dec 2026, 14:05 (Europe/Paris)". */
export function zoned(iso) {
  return iso ? `${when(iso)} (${timeZoneName()})` : "—";
}

export function day(iso) {
  return iso ? formats.day.format(new Date(iso)) : "—";
}

export function timeOfDay(iso) {
  return iso ? formats.time.format(new Date(iso)) : "—";
}

/** A time of day with its zone, where no column header says it: "14:05:09 (Europe/Paris)". */
export function zonedTime(iso) {
  return iso ? `${timeOfDay(iso)} (${timeZoneName()})` : "—";
}

/** Call ``fn`` at most once per ``ms``, always with the latest call coming through at the end. */
export function debounce(fn, ms) {
  let timer = null;
  return (...args) => {
    clearTimeout(timer);
    timer = setTimeout(() => fn(...args), ms);
  };
}

/** Copy text to the clipboard; falls back to selecting it where the Clipboard API is missing. */
export async function copyText(text, fallbackInput) {
  try {
    await navigator.clipboard.writeText(text);
    return true;
  } catch {
    if (fallbackInput) {
      fallbackInput.focus();
      fallbackInput.select();
      try {
        return document.execCommand("copy");
      } catch {
        return false;
      }
    }
    return false;
  }
}

export function statusBadge(status) {
  const words = {
    created: "Not started",
    running: "Running",
    paused: "Paused",
    finished: "Finished",
    aborted: "Aborted",
  };
  return h("span", { class: `badge status-${status}` }, words[status] || status);
}

/** Redraw ``container`` with ``draw()`` keeping keyboard focus on the same link or control. */
export function keepFocus(container, draw) {
  const active = document.activeElement;
  const key =
    active && container.contains(active)
      ? active.getAttribute("href") || active.id || active.dataset.focusKey
      : null;
  draw();
  if (!key) return;
  for (const el of container.querySelectorAll("a, button, input, select, textarea")) {
    if ((el.getAttribute("href") || el.id || el.dataset.focusKey) === key) {
      el.focus({ preventScroll: true });
      return;
    }
  }
}

/** "1 session", "2 sessions", "3 batches". */
export const plural = (n, word) => `${n} ${word}${n === 1 ? "" : word.endsWith("h") ? "es" : "s"}`;
