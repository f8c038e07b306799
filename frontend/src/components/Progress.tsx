import { useMemo } from "preact/hooks";
import type uPlot from "uplot";
import type { Session } from "../api/types";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { formatDate, formatDateTime, parseIso } from "../lib/time";
import { DEG_PER_RAD } from "../lib/units";
import { Chart, COLORS } from "./Chart";

/** Ended sessions with statistics, oldest first: the points of the progress charts. */
export function progressData(sessions: Session[]): {
  t: number[];
  rmseDeg: (number | null)[][];
  reachedDeg: (number | null)[][];
} {
  const ended = sessions
    .filter((s) => s.ended_at && s.statistics.length > 0 && s.mode === "passive")
    .sort((a, b) => (parseIso(a.started_at)?.getTime() ?? 0) - (parseIso(b.started_at)?.getTime() ?? 0));
  const t: number[] = [];
  let last = Number.NEGATIVE_INFINITY;
  for (const s of ended) {
    // uPlot wants strictly ascending x: two sessions in the same second get 1 s apart.
    let x = (parseIso(s.started_at)?.getTime() ?? 0) / 1000;
    if (x <= last) x = last + 1;
    t.push(x);
    last = x;
  }
  const col = (pick: (st: Session["statistics"][number]) => number | null | undefined) =>
    FINGERS.map((f) =>
      ended.map((s) => {
        const st = s.statistics.find((x) => x.finger === f);
        const v = st ? pick(st) : null;
        return v === null || v === undefined ? null : v * DEG_PER_RAD;
      }),
    );
  return {
    t,
    rmseDeg: col((st) => st.rmse_rad),
    reachedDeg: col((st) => st.reached_flexion_rad),
  };
}

function options(yLabel: string): Omit<uPlot.Options, "width" | "height"> {
  return {
    scales: { x: { time: true } },
    // Dates as everywhere else on the page (yyyy-mm-dd, 24 h), not uPlot's own format.
    axes: [
      { values: (_u, ticks) => ticks.map((v) => formatDate(new Date(v * 1000))) },
      { label: yLabel, values: (_u, ticks) => ticks.map((v) => `${v.toFixed(0)}°`) },
    ],
    series: [
      { label: "session", value: (_u: uPlot, v: number | null) => (v === null ? "—" : formatDateTime(new Date(v * 1000).toISOString())) },
      ...FINGERS.map((f, i) => ({
        label: FINGER_LABEL[f],
        stroke: COLORS.fingers[i],
        width: 2,
        points: { show: true, size: 6 },
        value: (_u: uPlot, v: number | null) => (v === null ? "—" : `${v.toFixed(1)}°`),
      })),
    ],
  };
}

/** Per patient and finger: tracking error and reached range of motion across sessions. */
export function ProgressCharts({ sessions }: { sessions: Session[] }) {
  const d = useMemo(() => progressData(sessions), [sessions]);
  const rmseOpts = useMemo(() => options("RMSE"), []);
  const reachedOpts = useMemo(() => options("reached flexion"), []);
  if (d.t.length === 0) {
    return <p class="muted">No finished passive sessions yet: progress shows after the first.</p>;
  }
  return (
    <div class="progress" data-testid="progress">
      <h3>Tracking error (RMSE) per finger, by session</h3>
      <Chart
        options={rmseOpts}
        data={[d.t, ...d.rmseDeg] as uPlot.AlignedData}
        label="Tracking error per finger across sessions, degrees"
        testId="progress-rmse"
      />
      <h3>Reached flexion per finger, by session</h3>
      <Chart
        options={reachedOpts}
        data={[d.t, ...d.reachedDeg] as uPlot.AlignedData}
        label="Reached flexion per finger across sessions, degrees"
        testId="progress-reached"
      />
      {d.t.length === 1 ? <p class="muted small">One session so far: a line needs two.</p> : null}
    </div>
  );
}
