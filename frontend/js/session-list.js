// The list of sessions (GET /api/sessions), followed page by page through its cursor.

import { api } from "./api.js";

/** Sessions matching ``query`` (URL parameters), newest first, up to ``count`` of them:
 * {items, total, cursor}; cursor is null when there are no more. */
export async function listed(query, count) {
  let items = [];
  let cursor = null;
  let total = 0;
  do {
    const params = new URLSearchParams(query);
    params.set("limit", String(Math.min(500, count - items.length)));
    if (cursor) params.set("cursor", cursor);
    const page = await api("GET", `/sessions?${params}`);
    items = items.concat(page.items);
    cursor = page.next_cursor;
    total = page.total;
  } while (cursor && items.length < count);
  return { items, total, cursor };
}

/** One page of the list: {items, next_cursor, total}; ``cursor`` null for the first page. */
export function page(query, cursor, limit) {
  const params = new URLSearchParams(query);
  params.set("limit", String(limit));
  if (cursor) params.set("cursor", cursor);
  return api("GET", `/sessions?${params}`);
}
