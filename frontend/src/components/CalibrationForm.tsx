import { useState } from "preact/hooks";
import { api, unwrap } from "../api/client";
import { FINGERS, FINGER_LABEL } from "../lib/fingers";
import { useSubmit } from "../lib/useSubmit";
import { checkCalibration } from "../lib/validation";
import { FormMessage, TextField } from "./Field";

/**
 * A two-point flex-sensor calibration per finger: the raw reading with the finger
 * straight and bent by a known angle give a line (hardware/calibration.py).
 */
export function CalibrationForm({ patientId, onDone }: { patientId: number; onDone: () => void }) {
  const [straight, setStraight] = useState(FINGERS.map(() => ""));
  const [bent, setBent] = useState(FINGERS.map(() => ""));
  const [deg, setDeg] = useState(FINGERS.map(() => "90"));
  const form = useSubmit({
    // fingers.2.… → that finger's bent reading (the line through both points).
    field: (p) => {
      const m = /^fingers\.(\d)/.exec(p);
      return m ? `raw_bent.${m[1]}` : null;
    },
  });
  const { errors } = form;

  const submit = async (e: Event) => {
    e.preventDefault();
    const checked = checkCalibration({ raw_straight: straight, raw_bent: bent, bent_deg: deg });
    if (form.rejected(checked.ok ? {} : checked.errors) || !checked.ok) return;
    const sent = await form.send(() =>
      unwrap(
        api.POST("/api/v1/patients/{patient_id}/calibrations", {
          params: { path: { patient_id: patientId } },
          body: checked.value,
        }),
      ),
    );
    if (sent.ok) onDone();
  };

  const col = (values: string[], set: (v: string[]) => void, key: string, f: string, i: number, label: string) => (
    <TextField
      id={`cal-${key}-${f}`}
      label={<span class="sr-only">{label}</span>}
      value={values[i] ?? ""}
      inputMode="decimal"
      size={7}
      onInput={(v) => set(values.map((x, j) => (j === i ? v : x)))}
      error={errors[`${key}.${i}`]}
    />
  );

  return (
    <form class="form" onSubmit={submit} noValidate data-testid="calibration-form">
      <table class="form-grid">
        <thead>
          <tr>
            <th scope="col">Finger</th>
            <th scope="col">Raw, straight</th>
            <th scope="col">Raw, bent</th>
            <th scope="col">Bent angle (°)</th>
          </tr>
        </thead>
        <tbody>
          {FINGERS.map((f, i) => (
            <tr key={f}>
              <th scope="row">{FINGER_LABEL[f]}</th>
              <td>{col(straight, setStraight, "raw_straight", f, i, `${FINGER_LABEL[f]} raw reading, straight`)}</td>
              <td>{col(bent, setBent, "raw_bent", f, i, `${FINGER_LABEL[f]} raw reading, bent`)}</td>
              <td>{col(deg, setDeg, "bent_deg", f, i, `${FINGER_LABEL[f]} bent angle, degrees`)}</td>
            </tr>
          ))}
        </tbody>
      </table>
      <FormMessage message={form.message} rest={form.rest} />
      <button type="submit" class="primary">
        Record the calibration
      </button>
    </form>
  );
}
