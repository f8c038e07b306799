import { useEffect, useState } from "preact/hooks";
import { api, errorInfo, unwrap } from "../api/client";
import { formatDateTime } from "../lib/time";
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
  const [form, setForm] = useState<Form>({ notes: "", pain_before_nrs: "", pain_after_nrs: "" });
  const [saved, setSaved] = useState("");
  const [message, setMessage] = useState("");
  const [errors, setErrors] = useState<Record<string, string>>({});
  const [busy, setBusy] = useState(false);

  useEffect(() => {
    let alive = true;
    unwrap(api.GET("/api/v1/sessions/{run_id}/record", { params: { path: { run_id: runId } } })).then(
      (r) => {
        if (!alive) return;
        setForm({
          notes: r.notes ?? "",
          pain_before_nrs: r.pain_before_nrs === null || r.pain_before_nrs === undefined ? "" : String(r.pain_before_nrs),
          pain_after_nrs: r.pain_after_nrs === null || r.pain_after_nrs === undefined ? "" : String(r.pain_after_nrs),
        });
        if (r.updated_at) setSaved(`Saved ${formatDateTime(r.updated_at)}${r.updated_by ? ` by ${r.updated_by}` : ""}.`);
      },
      (e: unknown) => alive && setMessage(errorInfo(e).message),
    );
    return () => {
      alive = false;
    };
  }, [runId]);

  const submit = async (e: Event) => {
    e.preventDefault();
    setMessage("");
    if (form.notes.length > NOTES_MAX) {
      setErrors({ notes: `at most ${NOTES_MAX} characters (now ${form.notes.length})` });
      return;
    }
    setErrors({});
    setBusy(true);
    try {
      const r = await unwrap(
        api.PUT("/api/v1/sessions/{run_id}/record", {
          params: { path: { run_id: runId } },
          body: { notes: form.notes, pain_before_nrs: score(form.pain_before_nrs), pain_after_nrs: score(form.pain_after_nrs) },
        }),
      );
      setSaved(`Saved ${r.updated_at ? formatDateTime(r.updated_at) : ""}${r.updated_by ? ` by ${r.updated_by}` : ""}.`);
    } catch (err) {
      const info = errorInfo(err);
      setErrors(info.fields);
      setMessage(info.message);
    } finally {
      setBusy(false);
    }
  };

  const pain = (key: "pain_before_nrs" | "pain_after_nrs", label: string) => (
    <Field id={`record-${key}`} label={label} error={errors[key]} hint="0 no pain – 10 worst imaginable">
      {(aria) => (
        <select {...aria} value={form[key]} onChange={(e) => setForm({ ...form, [key]: (e.currentTarget as HTMLSelectElement).value })}>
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
        {phase === "ended" || form.pain_after_nrs ? pain("pain_after_nrs", "Pain after (0–10)") : null}
      </div>
      <Field id="record-notes" label="Notes" error={errors.notes} hint={`${form.notes.length} / ${NOTES_MAX}`}>
        {(aria) => (
          <textarea
            {...aria}
            rows={3}
            value={form.notes}
            onInput={(e) => setForm({ ...form, notes: (e.currentTarget as HTMLTextAreaElement).value })}
          />
        )}
      </Field>
      <FormMessage message={message} />
      <button type="submit" disabled={busy} data-testid="record-save">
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
