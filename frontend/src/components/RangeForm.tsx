import { useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import type { RangeOfMotion } from "../api/types";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { floorDeg } from "../lib/units";
import { formatDate, formatTime } from "../lib/time";
import { useSubmit } from "../lib/useSubmit";
import { checkRange, LIMITS, ROM_METHODS, type RomMethod } from "../lib/validation";
import { Field, FormMessage, TextField } from "./Field";

/** Record a measured range of motion, typed in degrees (the API takes rad). */
export function RangeForm({
  patientId,
  current,
  onDone,
}: {
  patientId: number;
  current: RangeOfMotion | null | undefined;
  onDone: () => void;
}) {
  const init = (xs: number[] | undefined, fallback: string) =>
    FINGERS.map((_, i) => (xs && xs[i] !== undefined ? String(floorDeg(xs[i] as number)) : fallback));
  const [flex, setFlex] = useState(init(current?.flexion_rad, ""));
  const [ext, setExt] = useState(init(current?.extension_rad, "0"));
  const opened = new Date();
  const [method, setMethod] = useState<RomMethod>("goniometer, active");
  const [date, setDate] = useState(formatDate(opened));
  const [time, setTime] = useState(formatTime(opened.toISOString(), false));
  const form = useSubmit({
    field: (p) =>
      p.startsWith("flexion_rad") || p.startsWith("extension_rad") || p === "measured_at" ? p : p === "source" ? "method" : null,
  });
  const { errors } = form;

  const submit = async (e: Event) => {
    e.preventDefault();
    const checked = checkRange({ flexion_deg: flex, extension_deg: ext, method, date, time });
    if (form.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
    const sent = await form.send(() =>
      unwrap(
        api.POST("/api/v1/patients/{patient_id}/range-of-motion", {
          params: { path: { patient_id: patientId } },
          body: checked.value,
        }),
      ),
    );
    if (sent.ok) onDone();
  };

  return (
    <form class="form" onSubmit={submit} noValidate data-testid="rom-form">
      <div class="row">
        <Field id="rom-method" label="Method" error={errors.method}>
          {(aria) => (
            <select {...aria} value={method} onChange={(e) => setMethod((e.currentTarget as HTMLSelectElement).value as RomMethod)}>
              {ROM_METHODS.map((m) => (
                <option key={m} value={m}>
                  {m}
                </option>
              ))}
            </select>
          )}
        </Field>
        <TextField id="rom-date" label="Measured on" type="date" value={date} onInput={setDate} error={errors.measured_at} />
        <TextField id="rom-time" label="at" type="time" value={time} onInput={setTime} error={errors.measured_time} />
      </div>
      <table class="form-grid">
        <thead>
          <tr>
            <th scope="col">Finger</th>
            <th scope="col">Flexion (°, 0–{floorDeg(LIMITS.flexionRad.max).toFixed(1)})</th>
            <th scope="col">Extension (°, 0–{floorDeg(LIMITS.extensionRad.max).toFixed(1)})</th>
          </tr>
        </thead>
        <tbody>
          {FINGERS.map((f, i) => (
            <tr key={f}>
              <th scope="row">{FINGER_LABEL[f]}</th>
              <td>
                <TextField
                  id={`rom-flex-${f}`}
                  label={<span class="sr-only">{FINGER_LABEL[f]} flexion, degrees</span>}
                  value={flex[i] ?? ""}
                  inputMode="decimal"
                  size={6}
                  onInput={(v) => setFlex(flex.map((x, j) => (j === i ? v : x)))}
                  error={errors[`flexion_rad.${i}`]}
                />
              </td>
              <td>
                <TextField
                  id={`rom-ext-${f}`}
                  label={<span class="sr-only">{FINGER_LABEL[f]} extension, degrees</span>}
                  value={ext[i] ?? ""}
                  inputMode="decimal"
                  size={6}
                  onInput={(v) => setExt(ext.map((x, j) => (j === i ? v : x)))}
                  error={errors[`extension_rad.${i}`]}
                />
              </td>
            </tr>
          ))}
        </tbody>
      </table>
      <FormMessage message={form.message} rest={form.rest} />
      <button type="submit" class="primary">
        Record the range of motion
      </button>
    </form>
  );
}
