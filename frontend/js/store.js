// Reference data the pages share: protocols, learners and instruments change only with a deploy.

import { api } from "./api.js";

const cache = new Map();

function once(path) {
  if (!cache.has(path)) {
    const request = api("GET", path).catch((error) => {
      cache.delete(path);
      throw error;
    });
    cache.set(path, request);
  }
  return cache.get(path);
}

let knownProtocols = [];
export const protocols = () =>
  once("/protocols").then((list) => {
    knownProtocols = list;
    return list;
  });
export const learners = () => once("/learners");
export const instruments = () => once("/instruments");

/** Forget everything (on sign-out: another clinician sees other patients). */
export function forget() {
  cache.clear();
  knownProtocols = [];
}

/** {patient_id: patient} of the signed-in clinician's patients. */
export async function patientsById() {
  const patients = await api("GET", "/patients");
  return new Map(patients.map((p) => [p.id, p]));
}

/** The parameters (name, title, labels) a protocol has for a personality. */
export async function spaceOf(protocolName, personality) {
  const protocol = (await protocols()).find((p) => p.name === protocolName);
  if (!protocol) return [];
  return protocol.spaces[personality] || [];
}

/** A protocol's name where a table has little room, from /api/protocols (await protocols()
 * first): the source its title cites, "Tapus 2008, Experiment 1", or else the whole title. */
export function protocolShort(name) {
  const protocol = knownProtocols.find((p) => p.name === name);
  if (!protocol) return name;
  const cited = protocol.title.match(/\(([^()]+)\)$/);
  return cited ? cited[1] : protocol.title;
}

/** The survey's Likert items (app/sessions/schemas.py SURVEY_RATINGS; the API does not list them). */
export const SURVEY_RATINGS = [
  "friendly",
  "energetic",
  "talkative",
  "assertive",
  "calm",
  "caring",
  "helpful",
  "annoying",
];

/** "Coach-like, 0.7 m, 0.1 m/s" from a session's behaviour list. */
export function behaviourText(behaviour) {
  return (behaviour || []).map((p) => p.label).join(", ");
}
