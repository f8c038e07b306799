import { useMemo } from "preact/hooks";
import type uPlot from "uplot";
import type { Session } from "../api/types";
import { FINGERS, FINGER_LABEL, isFinger } from "../lib/fingers";
import {
  FUGL_MEYER_MAX,
  headline,
  MAS_GRADES,
  SCALE_LIMITS,
  SCALE_NAMES,
  SCALE_TITLE,
  type ScaleEntry,
  type ScaleName,
  scaleTrend,
} from "../lib/scales";
import { ascendingSeconds, formatDate, formatDateTime, parseIso } from "../lib/time";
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
  const t = ascendingSeconds(ended.map((s) => s.started_at));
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

const DAY_S = 86_400;

/** The x range of a trend: a single assessment gets a week around it (uPlot would pad
 * it with years). */
function oneWeekAround(xs: ArrayLike<number>, lo: number, hi: number): uPlot.Range.MinMax {
  const only = xs.length === 1 ? xs[0] : undefined;
  return only === undefined ? [lo, hi] : [only - 3 * DAY_S, only + 4 * DAY_S];
}

function scaleOptions(scale: ScaleName, labels: string[]): Omit<uPlot.Options, "width" | "height"> {
  const ordinal = scale === "modified-ashworth";
  const max = scale === "fugl-meyer" ? FUGL_MEYER_MAX.total : scale === "arat" ? SCALE_LIMITS.aratMax : null;
  return {
    scales: {
      // One assessment: a week around it, not the years uPlot would pad it with.
      x: { time: true, range: (u, lo, hi) => oneWeekAround(u.data[0], lo, hi) },
      y: { range: (_u, _lo, hi) => [0, ordinal ? MAS_GRADES.length - 1 : (max ?? Math.max(10, hi))] },
    },
    axes: [
      { space: 90, values: (_u, ticks) => ticks.map((v) => formatDate(new Date(v * 1000))) },
      ordinal
        ? { label: "grade", splits: () => MAS_GRADES.map((_, i) => i), values: (_u, ticks) => ticks.map((v) => MAS_GRADES[v] ?? "") }
        : { label: scale === "box-and-block" ? "blocks in 60 s" : "points" },
    ],
    series: [
      { label: "assessed", value: (_u: uPlot, v: number | null) => (v === null ? "—" : formatDateTime(new Date(v * 1000).toISOString())) },
      ...labels.map((label, i) => ({
        label,
        stroke: isFinger(label) ? COLORS.fingers[FINGERS.indexOf(label)] : COLORS.fingers[i],
        width: 2,
        points: { show: true, size: 6 },
        value: (_u: uPlot, v: number | null) => (v === null ? "—" : ordinal ? (MAS_GRADES[v] ?? "—") : String(v)),
      })),
    ],
  };
}

/** One scale's trend: a line per value (the Fugl-Meyer parts, each hand, each finger). */
function ScaleTrend({ entries, scale }: { entries: ScaleEntry[]; scale: ScaleName }) {
  const d = useMemo(() => scaleTrend(entries, scale), [entries, scale]);
  const labels = Object.keys(d.lines);
  const opts = useMemo(() => scaleOptions(scale, labels), [scale, labels.join()]);
  const own = entries.filter((e) => e.scale === scale);
  const first = own[0];
  const last = own[own.length - 1];
  if (!first || !last) return null;
  return (
    <div data-testid={`scale-trend-${scale}`}>
      <h4>{SCALE_TITLE[scale]}</h4>
      <Chart
        options={opts}
        data={[d.t, ...labels.map((l) => d.lines[l] ?? [])] as uPlot.AlignedData}
        label={`${SCALE_TITLE[scale]} across assessments`}
        height={160}
      />
      <p class="small" data-testid={`scale-trend-text-${scale}`}>
        {own.length === 1
          ? `One assessment (${formatDateTime(first.assessed_at)}): ${headline(first)}.`
          : `${own.length} assessments, ${formatDateTime(first.assessed_at)} to ${formatDateTime(last.assessed_at)}: ${headline(first)} → ${headline(last)}.`}
      </p>
    </div>
  );
}

/** The clinical scales across assessments, scale by scale. */
export function ScaleTrends({ entries }: { entries: ScaleEntry[] }) {
  const present = SCALE_NAMES.filter((s) => entries.some((e) => e.scale === s));
  if (present.length === 0) return <p class="muted">No clinical scales entered yet: their trends show here.</p>;
  return (
    <div class="progress" data-testid="scale-trends">
      {present.map((s) => (
        <ScaleTrend key={s} entries={entries} scale={s} />
      ))}
    </div>
  );
}
