// Times of day in the clinic's time zone (GET /api/time: timezone), labelled with it, whatever
// the zone of the computer showing the page.

import { api } from "../api.js";

let zone = null;

/** The clinic's time zone, an IANA name, read once per page load. */
export function clinicZone() {
  if (!zone) {
    zone = api("GET", "/time").then(
      (answer) => {
        if (!answer.timezone) console.warn("GET /api/time has no timezone: times are shown in UTC");
        return answer.timezone || "UTC";
      },
      (error) => {
        zone = null;
        throw error;
      },
    );
  }
  return zone;
}

/** Formatters for one zone: ``when`` (date and time) and ``time`` (time of day), each labelled. */
export function clinicClock(timeZone) {
  const date = new Intl.DateTimeFormat(undefined, { dateStyle: "medium", timeStyle: "short", timeZone });
  const time = new Intl.DateTimeFormat(undefined, { timeStyle: "medium", timeZone });
  const label = (format) => (iso) => (iso ? `${format.format(new Date(iso))} (${timeZone})` : "—");
  return { when: label(date), time: label(time) };
}
