/** A booking's time as the schedule's forms type it, its one-line description, its clash. */
import type { Booking } from "../../api/types";
import type { ApiErrorInfo } from "../../lib/errors";
import { formatDate, parseIso } from "../../lib/time";
import { formatDeg } from "../../lib/units";

export type View = "day" | "week";
export type By = "station" | "patient";

/** What a booking does, in a line (its mode and, for a passive one, its parameters). */
export function describe(b: Booking): string {
  const p = b.parameters as Record<string, unknown>;
  if (b.mode === "passive") {
    const peak = typeof p.peak_rad === "number" ? formatDeg(p.peak_rad) : "?";
    const fingers = Array.isArray(p.fingers) && p.fingers.length < 5 ? ` · ${p.fingers.join(", ")}` : "";
    return `passive · peak ${peak} · ${String(p.period_s)} s × ${String(p.repetitions)}${fingers}`;
  }
  return b.mode;
}

/** The slot fields of a booking, or of a new one on `day` (the next full hour, 8–17 h). */
export function slotFields(b?: Booking, day?: Date) {
  const s = b ? parseIso(b.starts_at) : null;
  const e = b ? parseIso(b.ends_at) : null;
  const start = s ?? (() => {
    const d = new Date(day ?? new Date());
    d.setHours(Math.min(Math.max(new Date().getHours() + 1, 8), 17), 0, 0, 0);
    return d;
  })();
  const minutes = s && e ? Math.round((e.getTime() - s.getTime()) / 60000) : 30;
  const two = (n: number) => String(n).padStart(2, "0");
  return { date: formatDate(start), time: `${two(start.getHours())}:${two(start.getMinutes())}`, duration_min: String(minutes) };
}

/** The slot form's field of a server path (a 422's `loc`), or null. */
export function slotField(path: string): string | null {
  if (path === "starts_at") return "time";
  if (path === "ends_at") return "duration_min";
  if (path === "station_id") return "station";
  return null;
}

/** The booking a refusal clashes with (the 409's context), if any. */
export function clashId(info: ApiErrorInfo): number | null {
  const clash = info.context.clashing_booking as { id?: number } | undefined;
  return clash?.id ?? null;
}
