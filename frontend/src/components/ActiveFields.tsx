import { FINGERS, FINGER_LABEL, type Finger } from "../lib/fingers";
import type { ActiveForm, FieldErrors } from "../lib/validation";
import { Field, TextField } from "./Field";

/** Active training's parameters: target, repetitions, time to reach it, how the patient
 * starts a movement (moving the finger, or EMG over LSL) (docs/active.md). */
export function ActiveFields({
  form,
  set,
  errors,
}: {
  form: ActiveForm;
  set: (f: ActiveForm) => void;
  errors: FieldErrors;
}) {
  const toggle = (f: Finger, on: boolean) =>
    set({ ...form, fingers: FINGERS.filter((x) => (x === f ? on : form.fingers.includes(x))) });
  return (
    <>
      <div class="row">
        <TextField id="active-target" label="Target flexion (°)" value={form.target_deg} inputMode="decimal" size={6}
          onInput={(v) => set({ ...form, target_deg: v })} error={errors.target_deg}
          hint="Within the patient's measured range" />
        <TextField id="active-reps" label="Repetitions" value={form.repetitions} inputMode="numeric" size={5}
          onInput={(v) => set({ ...form, repetitions: v })} error={errors.repetitions} hint="1–500" />
        <TextField id="active-movement" label="Time to reach it (s)" value={form.movement_s} inputMode="decimal"
          size={5} onInput={(v) => set({ ...form, movement_s: v })} error={errors.movement_s} hint="2–10 s" />
        <TextField id="active-hold" label="Hold the grasp (s)" value={form.hold_s} inputMode="decimal" size={5}
          onInput={(v) => set({ ...form, hold_s: v })} error={errors.hold_s} hint="0–60 s; EMG: at most" />
      </div>
      <Field id="active-fingers" label="Fingers" error={errors.fingers}>
        {(aria) => (
          <div class="checks" role="group" id={aria.id} aria-invalid={aria["aria-invalid"]}>
            {FINGERS.map((f) => (
              <label class="check" key={f}>
                <input type="checkbox" checked={form.fingers.includes(f)}
                  onChange={(e) => toggle(f, (e.currentTarget as HTMLInputElement).checked)} />
                {FINGER_LABEL[f]}
              </label>
            ))}
          </div>
        )}
      </Field>
      <Field id="active-intent" label="The patient starts a movement by" error={errors.intent}>
        {(aria) => (
          <div class="segmented" role="radiogroup" id={aria.id} aria-invalid={aria["aria-invalid"]}>
            <label class="check">
              <input type="radio" name="intent" checked={form.intent === "flex"} onChange={() => set({ ...form, intent: "flex" })} />
              moving the finger
            </label>
            <label class="check">
              <input type="radio" name="intent" checked={form.intent === "emg"} onChange={() => set({ ...form, intent: "emg" })} />
              EMG (LSL stream)
            </label>
          </div>
        )}
      </Field>
      {form.intent === "emg" ? (
        <div class="row">
          <TextField id="active-emg-name" label="EMG stream name" value={form.emg_name} size={18}
            onInput={(v) => set({ ...form, emg_name: v })} error={errors.emg_name}
            hint="Type EMG, at least 1000 Hz; 3 s of rest are recorded first" />
          <TextField id="active-emg-channels" label="Channels" value={form.emg_channels} inputMode="numeric" size={3}
            onInput={(v) => set({ ...form, emg_channels: v })} error={errors.emg_channels} hint="1–16" />
        </div>
      ) : null}
    </>
  );
}
