import { useEffect, useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import { PatientForm } from "../components/PatientForm";
import { href, navigate } from "../lib/router";
import { formatDateTime } from "../lib/time";
import { formatDeg } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { useStore } from "../lib/store";
import { auth } from "../state/auth";

export function PatientsPage({ query }: { query: URLSearchParams }) {
  const session = useStore(auth);
  const me = session.kind === "user" ? session.user : null;
  const q = query.get("q") ?? "";
  const [search, setSearch] = useState(q);
  const [adding, setAdding] = useState(query.get("new") === "1");
  const list = useAsync(
    () => unwrap(api.GET("/api/v1/patients", { params: { query: q ? { q } : {} } })),
    [q],
  );

  useEffect(() => setSearch(q), [q]);

  const onSearch = (e: Event) => {
    e.preventDefault();
    // Only what the server accepts (part of a code, ≤ 32 characters).
    const term = search.trim().slice(0, 32);
    navigate(["patients"], term ? { q: term } : undefined);
  };

  return (
    <div class="page">
      <div class="page-head">
        <h1>Patients</h1>
        <button type="button" class="primary" onClick={() => setAdding(!adding)} aria-expanded={adding}>
          {adding ? "Close the form" : "Add a patient"}
        </button>
      </div>
      {adding ? (
        <section class="card" aria-labelledby="new-patient-title">
          <h2 id="new-patient-title">New patient</h2>
          <PatientForm
            submitLabel="Add the patient"
            submit={(body) => unwrap(api.POST("/api/v1/patients", { body }))}
            onDone={(p) => navigate(["patients", p.id])}
          />
        </section>
      ) : null}
      <form class="search" role="search" onSubmit={onSearch}>
        <label for="patient-search">Search by code</label>
        <input
          id="patient-search"
          type="search"
          value={search}
          maxLength={32}
          onInput={(e) => setSearch((e.currentTarget as HTMLInputElement).value)}
        />
        <button type="submit">Search</button>
        {q ? (
          <a href={href(["patients"])} class="small">
            Show all
          </a>
        ) : null}
      </form>
      {list.error ? <p class="error" role="alert">{list.error}</p> : null}
      {list.loading && !list.data ? <p class="muted">Loading…</p> : null}
      {list.data && list.data.length === 0 ? (
        <p class="muted" data-testid="patients-empty">
          {q
            ? `No patient's code contains “${q}”.`
            : me?.role === "therapist"
              ? "No patients are assigned to you yet. Add one here, or ask an administrator to assign you theirs."
              : "No patients yet."}
        </p>
      ) : null}
      {list.data && list.data.length > 0 ? (
        <table class="list" data-testid="patients-table">
          <thead>
            <tr>
              <th scope="col">Code</th>
              <th scope="col">Affected side</th>
              <th scope="col">Flexion range (index)</th>
              <th scope="col">Calibrated</th>
              <th scope="col">Added</th>
            </tr>
          </thead>
          <tbody>
            {list.data.map((p) => (
              <tr key={p.id}>
                <th scope="row">
                  <a href={href(["patients", p.id])}>{p.code}</a>
                </th>
                <td>{p.affected_side}</td>
                <td>{p.range_of_motion ? formatDeg(p.range_of_motion.flexion_rad[1]) : "not measured"}</td>
                <td>{p.calibration ? formatDateTime(p.calibration.recorded_at) : "no"}</td>
                <td>{formatDateTime(p.created_at)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      ) : null}
    </div>
  );
}
