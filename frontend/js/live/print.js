// Printing the session page (frontend/css/print.css hides what is not for paper): the charts
// are drawn at the paper's width while printing, so none is cropped, and their tables open.

import { paperWidth } from "../charts/plotly.js";

/** Fit the charts in ``root`` to paper around each print; returns a function that stops it. */
export function printableCharts(root) {
  const charts = () => [...root.querySelectorAll(".js-plotly-plot")];
  let closed = [];
  const before = () => {
    // The charts' tables are their figures in words: on paper they are shown open.
    closed = [...root.querySelectorAll("details.chart-table:not([open])")];
    for (const details of closed) details.open = true;
    if (!window.Plotly) return;
    for (const el of charts()) window.Plotly.relayout(el, { width: paperWidth(el) });
  };
  const after = () => {
    for (const details of closed) details.open = false;
    closed = [];
    if (!window.Plotly) return;
    for (const el of charts()) window.Plotly.relayout(el, { width: null, autosize: true });
  };
  const media = window.matchMedia("print");
  const change = (event) => (event.matches ? before() : after());
  window.addEventListener("beforeprint", before);
  window.addEventListener("afterprint", after);
  media.addEventListener("change", change);
  return () => {
    window.removeEventListener("beforeprint", before);
    window.removeEventListener("afterprint", after);
    media.removeEventListener("change", change);
  };
}
