import { useState } from "preact/hooks";
import type { Patient } from "../api/types";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { useSubmit } from "../lib/useSubmit";
import { checkPatient, type PatientBody } from "../lib/validation";
import { Field, FormMessage, TextField } from "./Field";

const DEFAULT_LENGTHS = ["60", "75", "80", "75", "60"];

/** Add a patient, or change one: client checks first, then the server's 422s per field. */
export function PatientForm({
  patient,
  submit,
  onDone,
  submitLabel,
}: {
  patient?: Patient;
  submit: (body: PatientBody) => Promise<Patient>;
  onDone: (p: Patient) => void;
  submitLabel: string;
}) {
  const [code, setCode] = useState(patient?.code ?? "");
  const [side, setSide] = useState<string>(patient?.affected_side ?? "");
  const [lengths, setLengths] = useState<string[]>(
    patient ? patient.finger_lengths_mm.map((x) => String(x)) : DEFAULT_LENGTHS,
  );
  const [notes, setNotes] = useState(patient?.notes ?? "");
  const form = useSubmit({
    field: (p) => (["code", "affected_side", "notes"].includes(p) || p.startsWith("finger_lengths_mm") ? p : null),
    // A taken code is a 409: it belongs beside the code.
    conflictField: (info) => (info.status === 409 && /code/.test(info.message) ? "code" : null),
    invalidMessage: "Please correct the marked fields.",
  });
  const { errors } = form;
  const prefix = patient ? `patient-${patient.id}` : "new-patient";

  const onSubmit = async (e: Event) => {
    e.preventDefault();
    const checked = checkPatient({ code, affected_side: side, finger_lengths_mm: lengths, notes });
    if (form.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
    const sent = await form.send(() => submit(checked.value));
    if (sent.ok) onDone(sent.value);
  };

  return (
    <form class="form" onSubmit={onSubmit} noValidate data-testid="patient-form">
      <div class="row">
        <TextField
          id={`${prefix}-code`}
          label="Patient code"
          value={code}
          onInput={setCode}
          error={errors.code}
          hint="Pseudonymous: 3–32 letters, digits, - or _. Never a name."
          maxLength={32}
        />
        <Field id={`${prefix}-side`} label="Affected side" error={errors.affected_side}>
          {(aria) => (
            <select {...aria} value={side} onChange={(e) => setSide((e.currentTarget as HTMLSelectElement).value)}>
              <option value="">Choose…</option>
              <option value="right">Right hand</option>
              <option value="left">Left hand</option>
            </select>
          )}
        </Field>
      </div>
      <fieldset>
        <legend>Finger lengths (mm, 20–150)</legend>
        <div class="row row--fingers">
          {FINGERS.map((f, i) => (
            <TextField
              key={f}
              id={`${prefix}-length-${f}`}
              label={FINGER_LABEL[f]}
              value={lengths[i] ?? ""}
              inputMode="decimal"
              size={5}
              onInput={(v) => setLengths(lengths.map((x, j) => (j === i ? v : x)))}
              error={errors[`finger_lengths_mm.${i}`]}
            />
          ))}
        </div>
      </fieldset>
      <Field id={`${prefix}-notes`} label="Notes" error={errors.notes} hint="At most 2000 characters. No names.">
        {(aria) => (
          <textarea
            {...aria}
            rows={2}
            value={notes}
            maxLength={2000}
            onInput={(e) => setNotes((e.currentTarget as HTMLTextAreaElement).value)}
          />
        )}
      </Field>
      <FormMessage message={form.message} rest={form.rest} />
      <button type="submit" class="primary" disabled={form.busy}>
        {form.busy ? "Saving…" : submitLabel}
      </button>
    </form>
  );
}
