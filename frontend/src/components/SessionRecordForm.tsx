import { useEffect, useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import { formatDateTime } from "../lib/time";
import { useSubmit } from "../lib/useSubmit";
import { Field, FormMessage } from "./Field";

const NOTES_MAX = 4000;
const SCALE = Array.from({ length: 11 }, (_, i) => i);

interface Form {
  notes: string;
  pain_before_nrs: string;
  pain_after_nrs: string;
}

const score = (v: string): number | null => (v === "" ? null : Number(v));

/**
 * What the therapist records about the session: the patient's pain on the 0–10
 * numeric rating scale before and after, and notes. Kept by the server with who
 * saved it and when (`PUT /sessions/{id}/record`); what is typed stays on a refusal.
 */
export function SessionRecordForm({ runId, phase }: { runId: number; phase: "live" | "ended" }) {
  const [record, setRecord] = useState<Form>({ notes: "", pain_before_nrs: "", pain_after_nrs: "" });
  const [saved, setSaved] = useState("");
  const [loadError, setLoadError] = useState("");
  const form = useSubmit();
  const { errors } = form;

  useEffect(() => {
    let alive = true;
    unwrap(api.GET("/api/v1/sessions/{run_id}/record", { params: { path: { run_id: runId } } })).then(
      (r) => {
        if (!alive) return;
        setRecord({
          notes: r.notes ?? "",
          pain_before_nrs: r.pain_before_nrs === null || r.pain_before_nrs === undefined ? "" : String(r.pain_before_nrs),
          pain_after_nrs: r.pain_after_nrs === null || r.pain_after_nrs === undefined ? "" : String(r.pain_after_nrs),
        });
        if (r.updated_at) setSaved(`Saved ${formatDateTime(r.updated_at)}${r.updated_by ? ` by ${r.updated_by}` : ""}.`);
      },
      (e: unknown) => alive && setLoadError(errorInfo(e).message),
    );
    return () => {
      alive = false;
    };
  }, [runId]);

  const submit = async (e: Event) => {
    e.preventDefault();
    setLoadError("");
    const tooLong = record.notes.length > NOTES_MAX;
    if (form.rejected(tooLong ? { notes: `at most ${NOTES_MAX} characters (now ${record.notes.length})` } : {})) return;
    const sent = await form.send(() =>
      unwrap(
        api.PUT("/api/v1/sessions/{run_id}/record", {
          params: { path: { run_id: runId } },
          body: { notes: record.notes, pain_before_nrs: score(record.pain_before_nrs), pain_after_nrs: score(record.pain_after_nrs) },
        }),
      ),
    );
    if (!sent.ok) return;
    const r = sent.value;
    setSaved(`Saved ${r.updated_at ? formatDateTime(r.updated_at) : ""}${r.updated_by ? ` by ${r.updated_by}` : ""}.`);
  };

  const pain = (key: "pain_before_nrs" | "pain_after_nrs", label: string) => (
    <Field id={`record-${key}`} label={label} error={errors[key]} hint="0 no pain – 10 worst imaginable">
      {(aria) => (
        <select {...aria} value={record[key]} onChange={(e) => setRecord({ ...record, [key]: (e.currentTarget as HTMLSelectElement).value })}>
          <option value="">not asked</option>
          {SCALE.map((n) => (
            <option key={n} value={String(n)}>
              {n}
            </option>
          ))}
        </select>
      )}
    </Field>
  );

  return (
    <form class="form" onSubmit={submit} noValidate data-testid="session-record">
      <div class="row">
        {pain("pain_before_nrs", "Pain before (0–10)")}
        {phase === "ended" || record.pain_after_nrs ? pain("pain_after_nrs", "Pain after (0–10)") : null}
      </div>
      <Field id="record-notes" label="Notes" error={errors.notes} hint={`${record.notes.length} / ${NOTES_MAX}`}>
        {(aria) => (
          <textarea
            {...aria}
            rows={3}
            value={record.notes}
            onInput={(e) => setRecord({ ...record, notes: (e.currentTarget as HTMLTextAreaElement).value })}
          />
        )}
      </Field>
      <FormMessage message={form.message || loadError} />
      <button type="submit" disabled={form.busy} data-testid="record-save">
        Save the record
      </button>{" "}
      {saved ? (
        <span class="muted small" role="status" data-testid="record-saved">
          {saved}
        </span>
      ) : null}
    </form>
  );
}
