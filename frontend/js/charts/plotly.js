// plotly.js (served by the app at /vendor/plotly.min.js), the charts' shared look, and a
// placeholder in each chart until the library has loaded.

// Okabe-Ito hues, darkened where needed so every one has at least 3:1 contrast on white, and
// still told apart by people with colour-vision deficiencies.
export const PALETTE = ["#0072B2", "#B06F00", "#007A5A", "#D55E00", "#2C86BF", "#A8527F", "#8C7A00"];
const INK = "#1f2937";
export const GRID = "#e5e7eb";
export const CROSS = { symbol: "x", size: 17, color: "#111827", line: { color: "#ffffff", width: 1.5 } };
const CONFIG = { displayModeBar: false, responsive: true };
const FONT = { family: "system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif", size: 13, color: INK };

let loading = null;

/** plotly.js (3.5 MB), loaded the first time a page draws a chart rather than on every page. */
export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!loading) {
    loading = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = "/vendor/plotly.min.js";
      script.onload = () => resolve(window.Plotly);
      script.onerror = () => {
        loading = null;
        script.remove();
        reject(new Error("The chart library (/vendor/plotly.min.js) did not load; reload the page to try again."));
      };
      document.head.append(script);
    });
  }
  return loading;
}

/** Forget a chart (when its page closes). */
export function purge(el) {
  if (window.Plotly) window.Plotly.purge(el);
}

/** Say in the chart's place that it is on its way (or could not come), until plotly draws. */
function placeholder(el, words) {
  let note = el.querySelector(":scope > .chart-placeholder");
  if (!note) {
    note = document.createElement("p");
    note.className = "chart-placeholder";
    el.prepend(note);
  }
  note.textContent = words;
}

const PAPER_PX = 680; // A4 or Letter portrait inside the print margins, at 96 px per inch

/** The width a chart has on paper: a histogram half the page, any other the whole. */
export const paperWidth = (el) => (el.classList.contains("histogram") ? PAPER_PX / 2 : PAPER_PX);

const printWidth = (el) => (window.matchMedia("print").matches ? paperWidth(el) : null);

export async function draw(el, data, layout, summary) {
  el.setAttribute("role", "img");
  el.setAttribute("aria-label", summary);
  if (!window.Plotly) placeholder(el, "Loading the chart…");
  let Plotly;
  try {
    Plotly = await loadPlotly();
  } catch (error) {
    placeholder(el, "The chart could not be drawn; its table has the same figures.");
    throw error;
  }
  if (!el.isConnected) return null; // the page moved on while plotly.js loaded
  el.querySelector(":scope > .chart-placeholder")?.remove();
  const width = printWidth(el); // a redraw while printing keeps the paper's width
  return Plotly.react(el, data, { font: FONT, paper_bgcolor: "#ffffff", plot_bgcolor: "#ffffff", ...layout, ...(width ? { width } : {}) }, CONFIG);
}

export const minutes = (seconds) => seconds / 60;

/** A label broken into lines of about ``width`` characters (plotly breaks lines at <br>). */
export function wrap(label, width) {
  const lines = [];
  let line = "";
  for (const word of String(label).split(/(?<=[\s-])/)) {
    if (line && (line + word).trim().length > width) {
      lines.push(line.trim());
      line = "";
    }
    line += word;
  }
  if (line.trim()) lines.push(line.trim());
  return lines.join("<br>");
}
