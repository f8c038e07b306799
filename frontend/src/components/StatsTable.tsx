import { FINGERS, FINGER_LABEL, type Finger } from "../lib/fingers";
import { formatDeg } from "../lib/units";

export interface StatRow {
  finger: Finger;
  samples: number;
  maxErrorRad: number | null;
  meanErrorRad: number | null;
  rmseRad: number | null;
  reachedFlexionRad?: number | null;
  repetitions?: number | null;
}

/**
 * Tracking statistics per finger in the format of the paper's Table 3 (maximum, mean
 * and root-mean-square absolute error), in degrees; with reached flexion and, after a
 * session, the repetitions the finger really made.
 */
export function StatsTable({
  rows,
  caption,
  driven,
  plannedPeakRad,
  testId,
}: {
  rows: StatRow[];
  caption: string;
  driven?: Finger[];
  /** A passive session's peak per finger moved, rad: shown beside the reached flexion. */
  plannedPeakRad?: Partial<Record<Finger, number>>;
  testId?: string;
}) {
  const byFinger = new Map(rows.map((r) => [r.finger, r]));
  const withReps = rows.some((r) => r.repetitions !== undefined && r.repetitions !== null);
  return (
    <table class="stats" data-testid={testId}>
      <caption>{caption}</caption>
      <thead>
        <tr>
          <th scope="col">Finger</th>
          <th scope="col">Max error</th>
          <th scope="col">Mean error</th>
          <th scope="col">RMSE</th>
          {plannedPeakRad ? <th scope="col">Planned peak</th> : null}
          <th scope="col">Reached flexion</th>
          {withReps ? <th scope="col">Repetitions</th> : null}
        </tr>
      </thead>
      <tbody>
        {FINGERS.map((f) => {
          const r = byFinger.get(f);
          const rest = driven !== undefined && !driven.includes(f);
          return (
            <tr key={f} class={rest ? "muted" : ""} data-finger={f}>
              <th scope="row">
                {FINGER_LABEL[f]}
                {rest ? <span class="sr-only"> (not driven)</span> : null}
              </th>
              <td data-col="max">{formatDeg(r?.maxErrorRad, 2)}</td>
              <td data-col="mean">{formatDeg(r?.meanErrorRad, 2)}</td>
              <td data-col="rmse">{formatDeg(r?.rmseRad, 2)}</td>
              {plannedPeakRad ? <td data-col="planned">{formatDeg(plannedPeakRad[f], 1)}</td> : null}
              <td data-col="reached">{formatDeg(r?.reachedFlexionRad, 1)}</td>
              {withReps ? <td data-col="reps">{r?.repetitions ?? "—"}</td> : null}
            </tr>
          );
        })}
      </tbody>
    </table>
  );
}
