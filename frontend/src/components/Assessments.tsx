import { useEffect, useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import type { Patient, Session } from "../api/types";
import { LIVE_STATUSES } from "../api/types";
import type { components } from "../api/schema";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { formatDateTime } from "../lib/time";
import { formatNumber } from "../lib/units";
import { useStationList } from "../lib/entities";
import { useAsync } from "../lib/useAsync";
import { EntityPicker, stationName } from "./EntityPicker";
import { RangeHistory } from "./RangeHistory";

type Test = NonNullable<components["schemas"]["AssessmentParameters"]["tests"]>[number];
type MeasuredRange = components["schemas"]["MeasuredRangeOut"];
const TESTS: { key: Test; label: string }[] = [
  { key: "active_range", label: "Active range of motion (the patient moves, glove vented)" },
  { key: "passive_range", label: "Passive range of motion (the glove moves the relaxed hand)" },
  { key: "resistance", label: "Resistance index (slow and fast stretch)" },
];

/** The API's sentence, with what it says of each refused field (the finger without a range). */
function explain(e: unknown): string {
  const info = errorInfo(e);
  const fields = Object.values(info.fields);
  return fields.length > 0 ? fields.join(" ") : info.message;
}

/**
 * Glove assessments (docs/assessments.md): start one on a station, follow its progress, and
 * confirm the ranges it measured (sessions use only confirmed ones); the newest resistance
 * index per finger, which is not a Modified Ashworth score.
 */
export function AssessmentCard({
  patient,
  ranges,
  onChange,
}: {
  patient: Patient;
  ranges: MeasuredRange[];
  onChange: () => void;
}) {
  const stations = useStationList();
  const resistance = useAsync(
    () =>
      unwrap(api.GET("/api/v1/patients/{patient_id}/resistance", { params: { path: { patient_id: patient.id } } })),
    [patient.id],
  );
  const [stationId, setStationId] = useState<number | null>(null);
  const [chosen, setChosen] = useState<Record<Test, boolean>>({
    active_range: true,
    passive_range: true,
    resistance: true,
  });
  const [run, setRun] = useState<Session | null>(null);
  const [message, setMessage] = useState("");
  const [starting, setStarting] = useState(false);
  const station = stationId ?? stations.data?.find((s) => s.active)?.id ?? null;
  const live = run !== null && LIVE_STATUSES.includes(run.status);

  useEffect(() => {
    if (!run || !live) return;
    const timer = window.setInterval(() => {
      unwrap(api.GET("/api/v1/sessions/{run_id}", { params: { path: { run_id: run.id } } })).then(
        (now) => {
          setRun(now);
          if (!LIVE_STATUSES.includes(now.status)) {
            resistance.reload();
            onChange();
          }
        },
        (e: unknown) => setMessage(explain(e)),
      );
    }, 1000);
    return () => window.clearInterval(timer);
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [run?.id, live]);

  const start = async () => {
    setMessage("");
    const tests = TESTS.filter((t) => chosen[t.key]).map((t) => t.key);
    if (tests.length === 0 || station === null) {
      setMessage(tests.length === 0 ? "Choose at least one test." : "Choose a station.");
      return;
    }
    setStarting(true);
    try {
      setRun(
        await unwrap(
          api.POST("/api/v1/sessions", {
            body: { patient_id: patient.id, station_id: station, parameters: { mode: "assessment", tests } },
          }),
        ),
      );
    } catch (e) {
      setMessage(explain(e));
    } finally {
      setStarting(false);
    }
  };

  const confirm = async (record: MeasuredRange) => {
    setMessage("");
    try {
      await unwrap(
        api.POST("/api/v1/patients/{patient_id}/range-of-motion/{record_id}/confirm", {
          params: { path: { patient_id: patient.id, record_id: record.id } },
        }),
      );
      onChange();
    } catch (e) {
      setMessage(explain(e));
    }
  };

  const waiting = ranges.filter((r) => r.confirmed_at === null);
  const newest = new Map<string, components["schemas"]["ResistanceOut"]>();
  for (const r of resistance.data ?? []) newest.set(r.finger, r);

  return (
    <section class="card" aria-labelledby="assess-title" data-testid="assessments">
      <h2 id="assess-title">Glove assessments</h2>
      <fieldset disabled={live || starting}>
        <legend>Tests (about a minute for all three, five fingers at once)</legend>
        {TESTS.map((t) => (
          <label key={t.key} class="check">
            <input
              type="checkbox"
              checked={chosen[t.key]}
              onChange={(e) => setChosen({ ...chosen, [t.key]: (e.target as HTMLInputElement).checked })}
            />{" "}
            {t.label}
          </label>
        ))}
        <EntityPicker
          id="assess-station"
          label="Station"
          value={station === null ? "" : String(station)}
          onChange={(v) => setStationId(Number(v))}
          options={stations.data}
          name={stationName}
          disabled={(s) => !s.active}
        />
        <button
          type="button"
          class="primary"
          disabled={stations.loading || starting}
          title={stations.loading ? "Loading the stations…" : undefined}
          onClick={() => void start()}
        >
          Start the assessment
        </button>
      </fieldset>
      <p class="muted small">
        The passive test and the resistance index stay within the confirmed range plus 0.1 rad (5.7°), and
        need one. Ask the patient to flex, then extend, as far as they can when the active test asks.
      </p>
      {starting ? (
        <p role="status" data-testid="assessment-status">
          Starting the glove's control loop (a few seconds)…
        </p>
      ) : null}
      {run && !starting ? (
        <p role="status" data-testid="assessment-status">
          Assessment {run.id}: {run.status}
          {run.progress_percent !== null && run.progress_percent !== undefined
            ? `, ${formatNumber(run.progress_percent, 0)} %`
            : ""}
          {run.end_reason ? ` (${run.end_reason})` : ""}
        </p>
      ) : null}
      {message ? (
        <p class="error" role="alert">
          {message}
        </p>
      ) : null}

      <h3>Measured ranges waiting for confirmation</h3>
      {waiting.length === 0 ? (
        <p class="muted">None. Sessions are limited to the newest confirmed range.</p>
      ) : (
        <RangeHistory
          ranges={waiting}
          testId="unconfirmed-ranges"
          action={(r) => (
            <button type="button" onClick={() => void confirm(r)}>
              Confirm as the patient's range
            </button>
          )}
        />
      )}

      <h3>Resistance index, newest per finger</h3>
      <p class="muted small">Measured by the glove; not a Modified Ashworth score.</p>
      {newest.size === 0 ? (
        <p class="muted">Not measured yet.</p>
      ) : (
        <table class="stats" data-testid="resistance-table">
          <thead>
            <tr>
              <th scope="col">Finger</th>
              <th scope="col">Measured</th>
              <th scope="col">Stiffness (N·m/rad)</th>
              <th scope="col">Velocity-dependent (N·m·s/rad)</th>
              <th scope="col">Extra pressure, slow / fast (kPa)</th>
            </tr>
          </thead>
          <tbody>
            {FINGERS.filter((f) => newest.has(f)).map((f) => {
              const r = newest.get(f)!;
              return (
                <tr key={f}>
                  <th scope="row">{FINGER_LABEL[f]}</th>
                  <td>{formatDateTime(r.measured_at)}</td>
                  <td>{formatNumber(r.stiffness_n_m_rad, 4)}</td>
                  <td>{formatNumber(r.velocity_n_m_s_rad, 4)}</td>
                  <td>
                    {formatNumber(r.slow_kpa, 1)} / {formatNumber(r.fast_kpa, 1)}
                  </td>
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
    </section>
  );
}
