import { useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import type { Patient } from "../api/types";
import { AssessmentCard } from "../components/Assessments";
import { CalibrationForm } from "../components/CalibrationForm";
import { DAY_INPUT } from "../components/Field";
import { PatientForm } from "../components/PatientForm";
import { PlansCard } from "../components/Plans";
import { loadScales, ScalesCard } from "../components/ClinicalScales";
import { ProgressCharts, ScaleTrends } from "../components/Progress";
import { RangeForm } from "../components/RangeForm";
import { RangeHistory } from "../components/RangeHistory";
import { TherapistAssignment } from "../components/TherapistAssignment";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { href } from "../lib/router";
import { addDays, dayProblem, formatDate, formatDateTime, parseDay, tzQuery } from "../lib/time";
import { formatDeg, formatNumber } from "../lib/units";
import { useAsync } from "../lib/useAsync";

export function PatientPage({ id }: { id: number }) {
  const patient = useAsync(
    () => unwrap(api.GET("/api/v1/patients/{patient_id}", { params: { path: { patient_id: id } } })),
    [id],
  );
  const ranges = useAsync(
    () =>
      unwrap(api.GET("/api/v1/patients/{patient_id}/range-of-motion", { params: { path: { patient_id: id } } })),
    [id],
  );
  const sessions = useAsync(
    () => unwrap(api.GET("/api/v1/sessions", { params: { query: { patient_id: id, limit: 500 } } })),
    [id],
  );
  const scales = useAsync(() => loadScales(id), [id]);
  const [editing, setEditing] = useState(false);
  const [recording, setRecording] = useState<"" | "rom" | "calibration">("");

  if (patient.error) return <p class="error page" role="alert">{patient.error}</p>;
  const p = patient.data;
  if (!p) return <p class="muted page">Loading…</p>;
  const reload = () => {
    patient.reload();
    ranges.reload();
    setRecording("");
  };
  // confirmed measurements before the one in use, newest first (unconfirmed: the assessments card)
  const earlier = (ranges.data ?? [])
    .filter((r) => r.confirmed_at !== null && r.id !== p.range_of_motion?.id)
    .reverse();

  return (
    <div class="page">
      <div class="page-head">
        <h1>
          Patient <span data-testid="patient-code">{p.code}</span>
        </h1>
        <a class="button primary" href={href(["console"], { patient: p.id })}>
          Start a session
        </a>
        <a class="button" href={href(["schedule"], { patient: p.id, by: "patient" })}>
          Schedule
        </a>
      </div>

      <section class="card" aria-labelledby="details-title">
        <div class="section-head">
          <h2 id="details-title">Details</h2>
          <button type="button" onClick={() => setEditing(!editing)} aria-expanded={editing}>
            {editing ? "Cancel" : "Edit"}
          </button>
        </div>
        {editing ? (
          <PatientForm
            patient={p}
            submitLabel="Save"
            submit={(body) =>
              unwrap(api.PATCH("/api/v1/patients/{patient_id}", { params: { path: { patient_id: p.id } }, body }))
            }
            onDone={() => {
              setEditing(false);
              patient.reload();
            }}
          />
        ) : (
          <Details p={p} />
        )}
      </section>

      <PlansCard patient={p} />

      <section class="card" aria-labelledby="therapists-title">
        <h2 id="therapists-title">Therapists</h2>
        <TherapistAssignment patient={p} onSaved={() => patient.reload()} />
      </section>

      <section class="card" aria-labelledby="rom-title">
        <div class="section-head">
          <h2 id="rom-title">Range of motion</h2>
          <button type="button" onClick={() => setRecording(recording === "rom" ? "" : "rom")} aria-expanded={recording === "rom"}>
            {recording === "rom" ? "Cancel" : "Record a measurement"}
          </button>
        </div>
        <p class="muted small">
          Sessions are limited to the newest confirmed measurement: a peak beyond a finger's flexion is refused.
        </p>
        {recording === "rom" ? <RangeForm patientId={p.id} current={p.range_of_motion} onDone={reload} /> : null}
        <table class="stats" data-testid="rom-table">
          <caption>
            {p.range_of_motion
              ? `Newest confirmed, ${formatDateTime(p.range_of_motion.measured_at)} (${p.range_of_motion.source})`
              : "Not measured: sessions use the paper's Table 2 range until it is."}
          </caption>
          <thead>
            <tr>
              <th scope="col">Finger</th>
              <th scope="col">Flexion</th>
              <th scope="col">Extension</th>
            </tr>
          </thead>
          <tbody>
            {FINGERS.map((f, i) => (
              <tr key={f}>
                <th scope="row">{FINGER_LABEL[f]}</th>
                <td>{formatDeg(p.range_of_motion?.flexion_rad[i])}</td>
                <td>{formatDeg(p.range_of_motion?.extension_rad[i])}</td>
              </tr>
            ))}
          </tbody>
        </table>
        {earlier.length > 0 ? (
          <details>
            <summary>Earlier measurements ({earlier.length})</summary>
            <RangeHistory ranges={earlier} />
          </details>
        ) : null}
      </section>

      <AssessmentCard patient={p} ranges={ranges.data ?? []} onChange={reload} />

      <section class="card" aria-labelledby="cal-title">
        <div class="section-head">
          <h2 id="cal-title">Flex-sensor calibration</h2>
          <button
            type="button"
            onClick={() => setRecording(recording === "calibration" ? "" : "calibration")}
            aria-expanded={recording === "calibration"}
          >
            {recording === "calibration" ? "Cancel" : "Record a calibration"}
          </button>
        </div>
        {recording === "calibration" ? <CalibrationForm patientId={p.id} onDone={reload} /> : null}
        {p.calibration ? (
          <table class="stats" data-testid="calibration-table">
            <caption>Newest, {formatDateTime(p.calibration.recorded_at)}: angle = Σ cₖ · rawᵏ</caption>
            <thead>
              <tr>
                <th scope="col">Finger</th>
                <th scope="col">Coefficients (rad)</th>
                <th scope="col">Raw range</th>
              </tr>
            </thead>
            <tbody>
              {FINGERS.map((f, i) => {
                const c = p.calibration?.calibration.fingers[i];
                return (
                  <tr key={f}>
                    <th scope="row">{FINGER_LABEL[f]}</th>
                    <td>{c ? c.coefficients.map((x) => x.toPrecision(4)).join(", ") : "—"}</td>
                    <td>{c ? `${formatNumber(c.raw_min, 0)} – ${formatNumber(c.raw_max, 0)}` : "—"}</td>
                  </tr>
                );
              })}
            </tbody>
          </table>
        ) : (
          <p class="muted">No calibration recorded: the glove's own (the simulated glove needs none).</p>
        )}
      </section>

      <ScalesCard patientId={p.id} entries={scales.data} error={scales.error} onChanged={() => scales.reload()} />

      <section class="card" aria-labelledby="history-title">
        <h2 id="history-title">Session history</h2>
        {sessions.error ? <p class="error">{sessions.error}</p> : null}
        {sessions.data && sessions.data.length === 0 ? <p class="muted">No sessions yet.</p> : null}
        {sessions.data && sessions.data.length > 0 ? (
          <table class="list" data-testid="history-table">
            <thead>
              <tr>
                <th scope="col">Started</th>
                <th scope="col">Mode</th>
                <th scope="col">Controller</th>
                <th scope="col">Status</th>
                <th scope="col">Mean RMSE</th>
                <th scope="col" />
              </tr>
            </thead>
            <tbody>
              {sessions.data.map((s) => {
                const r = s.statistics.map((x) => x.rmse_rad).filter((x): x is number => typeof x === "number");
                return (
                  <tr key={s.id}>
                    <td>{formatDateTime(s.started_at)}</td>
                    <td>{s.mode}</td>
                    <td>{s.controller}</td>
                    <td>
                      <span class={`badge badge--${s.status}`}>{s.status}</span>
                    </td>
                    <td>{r.length ? formatDeg(r.reduce((a, b) => a + b, 0) / r.length, 2) : "—"}</td>
                    <td>
                      <a href={href(["sessions", s.id])}>Summary</a>
                    </td>
                  </tr>
                );
              })}
            </tbody>
          </table>
        ) : null}
      </section>

      <section class="card" aria-labelledby="progress-title">
        <h2 id="progress-title">Progress</h2>
        {sessions.data ? <ProgressCharts sessions={sessions.data} /> : null}
        <h3>Clinical scales</h3>
        {scales.data ? <ScaleTrends entries={scales.data} /> : null}
      </section>

      <Exports patientId={p.id} />
    </div>
  );
}

function Details({ p }: { p: Patient }) {
  return (
    <dl class="details">
      <div>
        <dt>Affected side</dt>
        <dd>{p.affected_side}</dd>
      </div>
      <div>
        <dt>Finger lengths</dt>
        <dd>
          {FINGERS.map((f, i) => `${FINGER_LABEL[f]} ${formatNumber(p.finger_lengths_mm[i], 0)} mm`).join(" · ")}
        </dd>
      </div>
      <div>
        <dt>Notes</dt>
        <dd class="notes">{p.notes || <span class="muted">none</span>}</dd>
      </div>
      <div>
        <dt>Added</dt>
        <dd>{formatDateTime(p.created_at)}</dd>
      </div>
    </dl>
  );
}

/** The patient's downloads: the progress report over a window of days, the statistics, FHIR. */
function Exports({ patientId }: { patientId: number }) {
  const today = new Date();
  const [start, setStart] = useState(formatDate(addDays(today, -30)));
  const [end, setEnd] = useState(formatDate(today));
  const s = parseDay(start);
  const e = parseDay(end);
  const startProblem = dayProblem(start);
  const endProblem = dayProblem(end);
  const problem = startProblem
    ? `From: ${startProblem}.`
    : endProblem
      ? `To: ${endProblem}.`
      : s && e && s > e
        ? "The first day is after the last."
        : "";
  const base = `/api/v1/patients/${patientId}`;
  const pdf = s && e ? `${base}/report.pdf?start=${formatDate(s)}&end=${formatDate(e)}${tzQuery("&")}` : "";
  return (
    <section class="card" aria-labelledby="exports-title" data-testid="patient-exports">
      <h2 id="exports-title">Reports and exports</h2>
      <div class="row">
        <label>
          From <input {...DAY_INPUT} value={start} aria-invalid={Boolean(startProblem)} onInput={(ev) => setStart(ev.currentTarget.value)} data-testid="report-start" />
        </label>
        <label>
          to <input {...DAY_INPUT} value={end} aria-invalid={Boolean(endProblem)} onInput={(ev) => setEnd(ev.currentTarget.value)} data-testid="report-end" />
        </label>
        {problem ? (
          <span class="error" role="alert">
            {problem}
          </span>
        ) : (
          <a class="button primary" href={pdf} download="" data-testid="patient-report-pdf">
            Progress report (PDF)
          </a>
        )}
      </div>
      <ul class="exports">
        <li>
          <a class="button" href={`${base}/statistics?format=csv`} download="" data-testid="patient-statistics-csv">
            Statistics (CSV)
          </a>{" "}
          <span class="muted">one row per session and finger, radians</span>
        </li>
        <li>
          <a class="button" href={`${base}/fhir`} download="" data-testid="patient-fhir">
            FHIR R4 bundle (JSON)
          </a>{" "}
          <span class="muted">for the hospital record</span>
        </li>
      </ul>
    </section>
  );
}
