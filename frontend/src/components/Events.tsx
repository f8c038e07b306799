import { formatTime } from "../lib/time";
import { degreesInText } from "../lib/units";

export interface EventRow {
  at: string;
  alarm: string;
  priority: string;
  message: string;
  finger: string | null;
  latched: boolean;
}

/** Consecutive repeats of one event, shown as one row. */
export interface EventRun {
  first: EventRow;
  lastAt: string;
  count: number;
}

/**
 * Consecutive events of the same alarm, finger and message become one run with a count
 * and a time span (a finger held at its edge would otherwise fill the list: 40 rows in
 * 70 s). Oldest first, as given; a latching event is never merged into a non-latching run.
 */
export function coalesce(events: readonly EventRow[]): EventRun[] {
  const runs: EventRun[] = [];
  for (const e of events) {
    const last = runs[runs.length - 1];
    const f = last?.first;
    if (last && f && f.alarm === e.alarm && f.finger === e.finger && f.message === e.message && f.latched === e.latched) {
      last.count += 1;
      last.lastAt = e.at;
    } else {
      runs.push({ first: e, lastAt: e.at, count: 1 });
    }
  }
  return runs;
}

/** Safety events, newest first; a latching alarm stands out. Text only: never markup. */
export function EventsList({ events, testId }: { events: EventRow[]; testId?: string }) {
  if (events.length === 0) return <p class="muted">No safety events.</p>;
  const shown = coalesce(events).reverse();
  return (
    <ol class="events" data-testid={testId} aria-live="polite" aria-relevant="additions">
      {shown.map(({ first: e, lastAt, count }, i) => (
        <li key={`${e.at}-${e.alarm}-${i}`} class={`event event--${e.priority}${e.latched ? " event--latched" : ""}`}>
          <time dateTime={e.at}>
            {formatTime(e.at)}
            {count > 1 ? `–${formatTime(lastAt)}` : ""}
          </time>
          <strong class="event-alarm">{e.alarm.replaceAll("_", " ")}</strong>
          {e.finger ? <span class="event-finger">{e.finger}</span> : null}
          {e.latched ? <span class="badge badge--fault">latched</span> : null}
          <span class="event-message">{degreesInText(e.message)}</span>
          {count > 1 ? (
            <span class="badge event-count" data-testid="event-count">
              ×{count}
            </span>
          ) : null}
        </li>
      ))}
    </ol>
  );
}
