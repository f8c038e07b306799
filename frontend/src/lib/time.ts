/**
 * Dates for people: local time, ISO days (2026-12-17) and the 24-hour clock (14:30), shown
 * and typed alike whatever the browser's locale; the API's are ISO 8601 with a zone.
 */

/** How a day is typed (and shown). */
export const DAY_FORMAT = "YYYY-MM-DD";
/** How a time of day is typed (and shown), on the 24-hour clock. */
export const CLOCK_FORMAT = "HH:MM";

const two = (n: number) => String(n).padStart(2, "0");

export function parseIso(iso: string | null | undefined): Date | null {
  if (!iso) return null;
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? null : d;
}

export function formatTime(iso: string | null | undefined, seconds = true): string {
  const d = parseIso(iso);
  if (!d) return "—";
  return `${two(d.getHours())}:${two(d.getMinutes())}${seconds ? `:${two(d.getSeconds())}` : ""}`;
}

export function formatDate(d: Date): string {
  return `${d.getFullYear()}-${two(d.getMonth() + 1)}-${two(d.getDate())}`;
}

export function formatDateTime(iso: string | null | undefined): string {
  const d = parseIso(iso);
  return d ? `${formatDate(d)} ${formatTime(iso, false)}` : "—";
}

/** "yyyy-mm-dd" (local) → local midnight, or null. */
export function parseDay(text: string | null | undefined): Date | null {
  const t = (text ?? "").trim();
  const m = /^(\d{4})-(\d{2})-(\d{2})$/.exec(t);
  if (!m) return null;
  const d = new Date(Number(m[1]), Number(m[2]) - 1, Number(m[3]));
  return formatDate(d) === t ? d : null;
}

/** What is wrong with a typed day, for its field ("" when it is one). */
export function dayProblem(text: string): string {
  const t = text.trim();
  if (!t) return `enter a date (${DAY_FORMAT})`;
  if (!/^\d{4}-\d{2}-\d{2}$/.test(t)) return `write the date as ${DAY_FORMAT}, e.g. 2026-12-17 (not "${t}")`;
  return parseDay(t) ? "" : `${t} is not a day of the calendar`;
}

/** What is wrong with a typed time of day, for its field ("" when it is one). */
export function clockProblem(text: string): string {
  const t = text.trim();
  if (!t) return `enter a time (${CLOCK_FORMAT}, 24-hour)`;
  const m = /^(\d{1,2}):(\d{2})$/.exec(t);
  if (!m) return `write the time as ${CLOCK_FORMAT} on the 24-hour clock, e.g. 14:30 (not "${t}")`;
  return Number(m[1]) > 23 || Number(m[2]) > 59 ? `${t} is not a time of day (00:00 to 23:59)` : "";
}

export function addDays(d: Date, n: number): Date {
  const out = new Date(d);
  out.setDate(out.getDate() + n);
  return out;
}

/** Monday of the week of `d` (ISO weeks), local midnight. */
export function weekStart(d: Date): Date {
  const day = new Date(d.getFullYear(), d.getMonth(), d.getDate());
  const offset = (day.getDay() + 6) % 7;
  return addDays(day, -offset);
}

export const WEEKDAYS = ["Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun"];

export function weekdayName(d: Date): string {
  return WEEKDAYS[(d.getDay() + 6) % 7] as string;
}

export function durationText(seconds: number): string {
  const s = Math.max(0, Math.round(seconds));
  const m = Math.floor(s / 60);
  return m > 0 ? `${m} min ${two(s % 60)} s` : `${s} s`;
}

/**
 * `tz=<the browser's IANA zone>` for the report endpoints (they count days and show
 * times in it), after `sep` ("?" or "&"); empty when the browser does not say.
 */
export function tzQuery(sep: "?" | "&"): string {
  let zone = "";
  try {
    zone = Intl.DateTimeFormat().resolvedOptions().timeZone ?? "";
  } catch {
    zone = "";
  }
  return zone ? `${sep}tz=${encodeURIComponent(zone)}` : "";
}

/** Times as chart x values, s since 1970, strictly ascending as uPlot wants: two in the
 * same second get 1 s apart. The times must be in order already. */
export function ascendingSeconds(isos: readonly string[]): number[] {
  const t: number[] = [];
  let last = Number.NEGATIVE_INFINITY;
  for (const iso of isos) {
    let x = (parseIso(iso)?.getTime() ?? 0) / 1000;
    if (x <= last) x = last + 1;
    t.push(x);
    last = x;
  }
  return t;
}
