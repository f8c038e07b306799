/**
 * After a session: the server's statistics (every stored sample), the plots of the
 * whole session per finger, the safety events; the report (PDF) and the samples (CSV).
 */
import { useMemo } from "preact/hooks";
import type uPlot from "uplot";
import { api, unwrap } from "../api/client";
import { Chart, COLORS } from "../components/Chart";
import { EventsList } from "../components/Events";
import { HandModelTable } from "../components/HandModel";
import { SessionRecordForm } from "../components/SessionRecordForm";
import { StatsTable } from "../components/StatsTable";
import { FINGERS, FINGER_LABEL, type Finger, isFinger } from "../lib/fingers";
import { href } from "../lib/router";
import { durationText, formatDateTime, parseIso, tzQuery } from "../lib/time";
import { DEG_PER_RAD, formatDeg, degreesInText } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { meanAssistance, repetitionsFromRows } from "../live/session";

/** Above this many stored samples (about 33 min at 100 Hz) the plots are not loaded. */
const MAX_PLOTTED_SAMPLES = 200_000;
/** Points drawn per series: every n-th sample, enough for a chart's width. */
const PLOT_POINTS = 3000;

interface Samples {
  t_s: number[];
  desired_rad: (number | null)[][];
  measured_rad: (number | null)[][];
}

function isSamples(x: unknown): x is Samples {
  const o = x as Samples;
  return (
    typeof o === "object" && o !== null && Array.isArray(o.t_s) && Array.isArray(o.desired_rad) && Array.isArray(o.measured_rad)
  );
}

function decimate(s: Samples, finger: number): uPlot.AlignedData {
  const n = s.t_s.length;
  const step = Math.max(1, Math.ceil(n / PLOT_POINTS));
  const t: number[] = [];
  const d: (number | null)[] = [];
  const m: (number | null)[] = [];
  const deg = (v: number | null | undefined) => (typeof v === "number" ? v * DEG_PER_RAD : null);
  for (let i = 0; i < n; i += step) {
    t.push(s.t_s[i] as number);
    d.push(deg(s.desired_rad[i]?.[finger]));
    m.push(deg(s.measured_rad[i]?.[finger]));
  }
  return [t, d, m];
}

const SUMMARY_OPTIONS: Omit<uPlot.Options, "width" | "height"> = {
  scales: { x: { time: false } },
  // The legend names the lines only: with live values it read "t (s): — desired: —"
  // until the cursor was over the plot; the axes carry the units.
  legend: { live: false },
  axes: [
    { values: (_u, ticks) => ticks.map((v) => `${v.toFixed(0)} s`) },
    { values: (_u, ticks) => ticks.map((v) => `${v.toFixed(0)}°`) },
  ],
  series: [
    { label: "t (s)", value: (_u, v) => (v === null ? "—" : `${v.toFixed(2)} s`) },
    { label: "desired", stroke: COLORS.desired, dash: [6, 4], width: 1.5, value: (_u, v) => (v === null ? "—" : `${v.toFixed(1)}°`) },
    { label: "measured", stroke: COLORS.measured, width: 2, value: (_u, v) => (v === null ? "—" : `${v.toFixed(1)}°`) },
  ],
};

export function SessionSummaryPage({ id }: { id: number }) {
  const path = { params: { path: { run_id: id } } };
  const run = useAsync(() => unwrap(api.GET("/api/v1/sessions/{run_id}", path)), [id]);
  const events = useAsync(() => unwrap(api.GET("/api/v1/sessions/{run_id}/events", path)), [id]);
  const reps = useAsync(
    async () =>
      run.data?.mode === "active"
        ? repetitionsFromRows(await unwrap(api.GET("/api/v1/sessions/{run_id}/repetitions", path)))
        : null,
    [id, run.data?.mode, run.data?.ended_at],
  );
  const estimated = useMemo(() => {
    const r = run.data;
    if (!r) return 0;
    return Math.max(0, ...r.statistics.map((s) => s.samples));
  }, [run.data]);
  const samples = useAsync(async () => {
    if (!run.data || !run.data.ended_at || estimated > MAX_PLOTTED_SAMPLES) return null;
    const body: unknown = await unwrap(api.GET("/api/v1/sessions/{run_id}/samples", path));
    return isSamples(body) ? body : null;
  }, [run.data?.id, run.data?.ended_at, estimated]);
  const patient = useAsync(
    () =>
      run.data?.patient_id
        ? unwrap(api.GET("/api/v1/patients/{patient_id}", { params: { path: { patient_id: run.data.patient_id } } }))
        : Promise.resolve(null),
    [run.data?.patient_id],
  );

  if (run.error) return <p class="page error" role="alert">{run.error}</p>;
  const r = run.data;
  if (!r) return <p class="page muted">Loading…</p>;
  const params = (r.settings?.parameters ?? {}) as Record<string, unknown>;
  const driven: Finger[] = Array.isArray(params.fingers) ? params.fingers.filter(isFinger) : [...FINGERS];
  const planned = plannedPeaks(params, driven);
  const started = parseIso(r.started_at);
  const ended = parseIso(r.ended_at);
  const rows = r.statistics.map((s) => ({
    finger: s.finger,
    samples: s.samples,
    maxErrorRad: s.max_error_rad ?? null,
    meanErrorRad: s.mean_error_rad ?? null,
    rmseRad: s.rmse_rad ?? null,
    reachedFlexionRad: s.reached_flexion_rad ?? null,
    repetitions: s.repetitions,
  }));

  return (
    <div class="page" data-testid="summary">
      <div class="page-head">
        <h1>
          Session {r.id} <span class={`badge badge--${r.status}`} data-testid="summary-status">{r.status}</span>
        </h1>
        {patient.data ? (
          <a class="button" href={href(["patients", patient.data.id])}>
            Patient {patient.data.code}
          </a>
        ) : null}
      </div>
      <section class="card">
        <dl class="details">
          <div>
            <dt>Started</dt>
            <dd>{formatDateTime(r.started_at)}</dd>
          </div>
          <div>
            <dt>Ended</dt>
            <dd>
              {r.ended_at ? formatDateTime(r.ended_at) : "still live"}
              {started && ended ? ` (${durationText((ended.getTime() - started.getTime()) / 1000)})` : ""}
            </dd>
          </div>
          <div>
            <dt>Why it ended</dt>
            <dd>{r.end_reason ? degreesInText(r.end_reason) : "—"}</dd>
          </div>
          <div>
            <dt>Mode</dt>
            <dd>
              {r.mode}
              {typeof params.peak_rad === "number" ? ` · peak ${formatDeg(params.peak_rad)}` : ""}
              {planned && new Set(Object.values(planned)).size > 1 ? " (a peak per finger: see the statistics)" : ""}
              {typeof params.period_s === "number" ? ` · ${params.period_s} s × ${String(params.repetitions)}` : ""}
              {` · ${driven.length === 5 ? "whole hand" : driven.join(", ")}`}
            </dd>
          </div>
          <div>
            <dt>Controller</dt>
            <dd>{r.controller}</dd>
          </div>
        </dl>
        {!r.ended_at ? (
          <p class="notice">
            This session is still live: <a href={href(["console", r.station_id ?? ""])}>open the console</a>.
          </p>
        ) : null}
      </section>

      <section class="card" aria-labelledby="sum-record">
        <h2 id="sum-record">Clinical record</h2>
        <SessionRecordForm runId={id} phase={r.ended_at ? "ended" : "live"} />
      </section>
      <section class="card" aria-labelledby="sum-stats">
        <h2 id="sum-stats">Tracking statistics</h2>
        {rows.length ? (
          <StatsTable rows={rows} driven={driven} plannedPeakRad={planned} caption="Every stored sample (100 Hz), Table 3's format" testId="summary-stats" />
        ) : (
          <p class="muted">Statistics come when the session ends.</p>
        )}
      </section>

      <section class="card" aria-labelledby="sum-hand">
        <h2 id="sum-hand">Patient's hand</h2>
        <HandModelTable hand={r.hand_model} />
      </section>

      {reps.data?.length ? (
        <section class="card" aria-labelledby="sum-active" data-testid="summary-active">
          <h2 id="sum-active">Active training: assistance per repetition</h2>
          <p>
            {reps.data.filter((m) => m.success.every(Boolean)).length} of {reps.data.length} repetitions reached the
            target with every finger; the glove started {reps.data.filter((m) => m.initiated_by === "glove").length}{" "}
            of them (no intention within the wait).
          </p>
          <table class="stats">
            <thead>
              <tr>
                <th scope="col">Repetition</th>
                <th scope="col">Assistance (mean over the fingers)</th>
                <th scope="col">Reached the target</th>
                <th scope="col">Started by</th>
              </tr>
            </thead>
            <tbody>
              {reps.data.map((m) => (
                <tr key={m.repetition}>
                  <td>{m.repetition}</td>
                  <td>{Math.round((meanAssistance(m) ?? 0) * 100)} %</td>
                  <td>{m.success.every(Boolean) ? "yes" : "no"}</td>
                  <td>{m.initiated_by}</td>
                </tr>
              ))}
            </tbody>
          </table>
        </section>
      ) : null}

      <section class="card" aria-labelledby="sum-plots">
        <h2 id="sum-plots">Desired and measured angle per finger</h2>
        {estimated > MAX_PLOTTED_SAMPLES ? (
          <p class="muted">
            This session has {estimated} samples per finger: too many to plot here until the server can send fewer
            (the CSV below has them all).
          </p>
        ) : null}
        {samples.loading ? <p class="muted">Loading the samples…</p> : null}
        {samples.error ? <p class="error">{samples.error}</p> : null}
        {samples.data ? (
          <div class="summary-plots">
            {FINGERS.map((f, i) => (
              <figure key={f}>
                <figcaption>{FINGER_LABEL[f]}</figcaption>
                <Chart
                  options={SUMMARY_OPTIONS}
                  data={decimate(samples.data as Samples, i)}
                  height={160}
                  label={`${FINGER_LABEL[f]}: desired and measured angle over the session, degrees`}
                  testId={`summary-plot-${f}`}
                />
              </figure>
            ))}
          </div>
        ) : null}
        <p>
          <a href={`/api/v1/sessions/${r.id}/samples?format=csv`} download="">
            Download every sample (CSV, radians and kPa)
          </a>
        </p>
      </section>

      <section class="card" aria-labelledby="sum-events">
        <h2 id="sum-events">Safety events</h2>
        {events.data ? <EventsList events={events.data.map((e) => ({ ...e, finger: e.finger ?? null }))} testId="summary-events" /> : null}
      </section>

      <section class="card" aria-labelledby="sum-report" data-testid="session-exports">
        <h2 id="sum-report">Report and exports</h2>
        <ul class="exports">
          <li>
            <a class="button" href={`/api/v1/sessions/${r.id}/report.pdf${tzQuery("?")}`} download="" data-testid="session-report-pdf">
              Session report (PDF)
            </a>{" "}
            <span class="muted">statistics in Table 3's format, plots, safety events; angles in degrees</span>
          </li>
          <li>
            <a class="button" href={`/api/v1/sessions/${r.id}/samples?format=csv`} download="" data-testid="session-samples-csv">
              Every sample (CSV)
            </a>{" "}
            <span class="muted">radians and kPa, one column per channel and finger</span>
          </li>
        </ul>
      </section>
    </div>
  );
}

/** A passive session's peak per finger moved (its own, else the common one), rad. */
function plannedPeaks(params: Record<string, unknown>, driven: Finger[]): Partial<Record<Finger, number>> | undefined {
  const common = params.peak_rad;
  if (typeof common !== "number") return undefined;
  const own = (params.finger_peaks_rad ?? {}) as Record<string, unknown>;
  const out: Partial<Record<Finger, number>> = {};
  for (const f of driven) {
    const v = own[f];
    out[f] = typeof v === "number" ? v : common;
  }
  return out;
}
