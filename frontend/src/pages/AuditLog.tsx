/**
 * Administration: the audit log, newest first, filtered by who, whose data, what and
 * when; paged (pages stay put while new entries come in: reading the log is audited
 * too), and every match as CSV. Admins only; the server refuses everyone else (403).
 */
import { useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import type { components } from "../api/schema";
import { EntityPicker, patientName, userName } from "../components/EntityPicker";
import { DAY_INPUT, Field, FormMessage } from "../components/Field";
import { usePatients, useUsers } from "../lib/entities";
import { dayProblem, formatDateTime, parseDay } from "../lib/time";
import { degreesInText } from "../lib/units";
import { useAsync } from "../lib/useAsync";
import { useSubmit } from "../lib/useSubmit";

type Action = components["schemas"]["AuditEntryOut"]["action"];

const ACTIONS: { value: Action; label: string }[] = [
  { value: "read", label: "read" },
  { value: "create", label: "create" },
  { value: "update", label: "update" },
  { value: "delete", label: "delete" },
  { value: "denied", label: "denied (refused access)" },
  { value: "login", label: "login" },
];
const PAGE = 50;

interface AuditQuery {
  username?: string;
  patient_id?: number;
  action?: Action;
  since?: string;
  until?: string;
}

interface FilterForm {
  username: string;
  patient: string;
  action: string;
  from: string;
  to: string;
}

const NO_FILTER: FilterForm = { username: "", patient: "", action: "", from: "", to: "" };

/** The query of a filter form, or the error of its dates (local days, both included). */
export function auditQuery(f: FilterForm): { ok: true; query: AuditQuery } | { ok: false; errors: Record<string, string> } {
  const errors: Record<string, string> = {};
  const query: AuditQuery = {};
  if (f.username) query.username = f.username;
  if (f.patient) query.patient_id = Number(f.patient);
  if (f.action) query.action = f.action as Action;
  const from = f.from ? parseDay(f.from) : null;
  const to = f.to ? parseDay(f.to) : null;
  if (f.from && !from) errors.from = dayProblem(f.from);
  if (f.to && !to) errors.to = dayProblem(f.to);
  if (from && to && from > to) errors.to = "is before the first day";
  if (from) query.since = from.toISOString();
  if (to) query.until = new Date(to.getFullYear(), to.getMonth(), to.getDate() + 1).toISOString();
  return Object.keys(errors).length ? { ok: false, errors } : { ok: true, query };
}

export function AuditLogPage() {
  const users = useUsers();
  const patients = usePatients();
  const [form, setForm] = useState<FilterForm>(NO_FILTER);
  const filter = useSubmit({ invalidMessage: "Please correct the marked fields." });
  const { errors } = filter;
  const [query, setQuery] = useState<AuditQuery>({});
  // The before_id of each page shown so far: [] is the newest page.
  const [pages, setPages] = useState<number[]>([]);
  const before = pages[pages.length - 1];
  const asked = JSON.stringify({ query, before });
  const loaded = useAsync(
    () =>
      unwrap(api.GET("/api/v1/audit", { params: { query: { ...query, limit: PAGE, before_id: before } } })).then((page) => {
        if (typeof page === "string") throw new Error("the server sent CSV where a page was asked for");
        return { asked, page };
      }),
    [asked],
  );
  // Until the page asked for has come, the one before is not shown: its count would lie.
  const current = loaded.data?.asked === asked ? loaded.data.page : undefined;
  const log = { data: current, loading: current === undefined && !loaded.error, error: loaded.error };

  const apply = (e: Event) => {
    e.preventDefault();
    const checked = auditQuery(form);
    if (filter.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
    setQuery(checked.query);
    setPages([]);
  };
  const filtered = Object.keys(query).length > 0;
  const csv = `/api/v1/audit?${new URLSearchParams(
    Object.entries({ ...query, format: "csv" }).map(([k, v]) => [k, String(v)]),
  ).toString()}`;
  const first = pages.length * PAGE + 1;
  const set = (k: keyof FilterForm) => (e: Event) => setForm({ ...form, [k]: (e.currentTarget as HTMLInputElement).value });

  return (
    <div class="page">
      <div class="page-head">
        <h1>Audit log</h1>
      </div>
      <section class="card" aria-labelledby="audit-filter-title">
        <h2 id="audit-filter-title">Who read or changed what, and when</h2>
        <form class="form" onSubmit={apply} noValidate data-testid="audit-filter">
          <div class="row">
            <EntityPicker
              id="audit-user"
              label="Who"
              value={form.username}
              onChange={(username) => setForm({ ...form, username })}
              options={users.data}
              name={userName}
              optionValue={(u) => u.username}
              none="everyone"
            />
            <EntityPicker
              id="audit-patient"
              label="Whose data"
              value={form.patient}
              onChange={(patient) => setForm({ ...form, patient })}
              options={patients.data}
              name={patientName}
              none="any patient, or none"
            />
            <Field id="audit-action" label="What">
              {(aria) => (
                <select {...aria} value={form.action} onChange={set("action")}>
                  <option value="">every action</option>
                  {ACTIONS.map((a) => (
                    <option key={a.value} value={a.value}>
                      {a.label}
                    </option>
                  ))}
                </select>
              )}
            </Field>
            <Field id="audit-from" label="From (day)" error={errors.from}>
              {(aria) => <input {...aria} {...DAY_INPUT} value={form.from} onInput={set("from")} />}
            </Field>
            <Field id="audit-to" label="To (day, included)" error={errors.to}>
              {(aria) => <input {...aria} {...DAY_INPUT} value={form.to} onInput={set("to")} />}
            </Field>
          </div>
          <FormMessage message={filter.message} rest={filter.rest} />
          <div class="row">
            <button type="submit" class="primary" data-testid="audit-apply">
              Show
            </button>
            <button
              type="button"
              onClick={() => {
                setForm(NO_FILTER);
                filter.reset();
                setQuery({});
                setPages([]);
              }}
            >
              Clear the filters
            </button>
            <a class="button" href={csv} download="" data-testid="audit-csv">
              Export as CSV
            </a>
            <span class="muted small">every entry that matches, not only this page</span>
          </div>
        </form>
      </section>
      <section class="card" aria-labelledby="audit-entries-title">
        <h2 id="audit-entries-title">Entries</h2>
        {log.error ? <p class="error" role="alert">{log.error}</p> : null}
        {log.loading ? <p class="muted">Loading…</p> : null}
        {log.data && !log.loading && log.data.entries.length === 0 ? (
          <p class="muted" data-testid="audit-empty">
            {filtered
              ? "No entry matches these filters: widen the days, or choose everyone."
              : "The log is empty: nothing has been read or changed yet."}
          </p>
        ) : null}
        {log.data && !log.loading && log.data.entries.length > 0 ? (
          <>
            <p class="muted small" role="status" data-testid="audit-count">
              Entries {first}–{first + log.data.entries.length - 1} of {log.data.total}
              {filtered ? " that match" : ""}, newest first.
            </p>
            <table class="list" data-testid="audit-table">
              <thead>
                <tr>
                  <th scope="col">When</th>
                  <th scope="col">Who</th>
                  <th scope="col">Action</th>
                  <th scope="col">On</th>
                  <th scope="col">Patient</th>
                  <th scope="col">Detail</th>
                </tr>
              </thead>
              <tbody>
                {log.data.entries.map((e) => (
                  <tr key={e.id} data-entry={e.id}>
                    <td>{formatDateTime(e.at)}</td>
                    <td>{e.username}</td>
                    <td>
                      <span class={`badge badge--audit-${e.action}`}>{e.action}</span>
                    </td>
                    <td>{e.resource.replace(/_/g, " ")}</td>
                    <td>{e.patient_code ?? (e.patient_id !== null ? `deleted (#${e.patient_id})` : "—")}</td>
                    <td>{degreesInText(e.detail)}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          </>
        ) : null}
        <div class="row">
          <button type="button" disabled={log.loading || pages.length === 0} onClick={() => setPages(pages.slice(0, -1))} data-testid="audit-newer">
            Newer
          </button>
          <button
            type="button"
            disabled={log.loading || !log.data?.next_before_id}
            onClick={() => log.data?.next_before_id && setPages([...pages, log.data.next_before_id])}
            data-testid="audit-older"
          >
            Older
          </button>
        </div>
      </section>
    </div>
  );
}
