import { FINGERS, FINGER_LABEL, type Finger, isFinger } from "../lib/fingers";
import { floorDeg } from "../lib/units";
import { type FieldErrors, fingerPeakField, LIMITS, ownPeakFingers, type PassiveForm } from "../lib/validation";
import { Field, TextField } from "./Field";

/** The passive mode's parameters: peak per finger within the range, period, repetitions. */
export function PassiveFields({
  prefix,
  form,
  set,
  errors,
  flexionRad,
}: {
  prefix: string;
  form: PassiveForm;
  set: (f: PassiveForm) => void;
  errors: FieldErrors;
  flexionRad: number[] | null;
}) {
  const own = ownPeakFingers(form);
  const limitDeg = (f: Finger) => Math.min(floorDeg(LIMITS.peakRad.max), flexionRad ? floorDeg(flexionRad[FINGERS.indexOf(f)] ?? 0) : Infinity);
  const maxDeg = Math.min(
    floorDeg(LIMITS.peakRad.max),
    ...form.fingers.filter((f) => !own.includes(f)).map(limitDeg),
  );
  const setOwn = (f: Finger, v: string) => set({ ...form, finger_peaks_deg: { ...form.finger_peaks_deg, [f]: v } });
  const ownErrors = form.fingers.some((f) => errors[fingerPeakField(f)]);
  const whole = form.fingers.length === FINGERS.length;
  const toggle = (f: Finger, on: boolean) =>
    set({ ...form, fingers: FINGERS.filter((x) => (x === f ? on : form.fingers.includes(x))) });
  return (
    <>
      <div class="row">
        <TextField
          id={`${prefix}-peak`}
          label="Peak flexion (°)"
          value={form.peak_deg}
          inputMode="decimal"
          size={6}
          onInput={(v) => set({ ...form, peak_deg: v })}
          error={errors.peak_deg}
          hint={
            (flexionRad
              ? `At most ${maxDeg.toFixed(1)}°: the patient's measured range for the chosen fingers`
              : `At most ${maxDeg.toFixed(1)}°`) + (own.length ? " without a peak of their own" : "")
          }
        />
        <TextField
          id={`${prefix}-period`}
          label="Cycle period (s)"
          value={form.period_s}
          inputMode="decimal"
          size={6}
          onInput={(v) => set({ ...form, period_s: v })}
          error={errors.period_s}
          hint="4–120 s for one flexion and extension"
        />
        <TextField
          id={`${prefix}-reps`}
          label="Repetitions"
          value={form.repetitions}
          inputMode="numeric"
          size={5}
          onInput={(v) => set({ ...form, repetitions: v })}
          error={errors.repetitions}
          hint="1–500"
        />
      </div>
      <Field id={`${prefix}-fingers`} label="Fingers" error={errors.fingers}>
        {(aria) => (
          <div class="checks" role="group" aria-labelledby={`${prefix}-fingers-label`} id={aria.id} aria-invalid={aria["aria-invalid"]}>
            <span id={`${prefix}-fingers-label`} class="sr-only">
              Fingers to move
            </span>
            <label class="check">
              <input
                type="checkbox"
                checked={whole}
                onChange={(e) =>
                  set({ ...form, fingers: (e.currentTarget as HTMLInputElement).checked ? [...FINGERS] : [] })
                }
              />
              Whole hand
            </label>
            {FINGERS.map((f) => (
              <label class="check" key={f}>
                <input
                  type="checkbox"
                  name={`${prefix}-finger-${f}`}
                  checked={form.fingers.includes(f)}
                  onChange={(e) => toggle(f, (e.currentTarget as HTMLInputElement).checked)}
                />
                {FINGER_LABEL[f]}
                {flexionRad ? <span class="muted small"> ≤ {floorDeg(flexionRad[FINGERS.indexOf(f)] ?? 0).toFixed(1)}°</span> : null}
              </label>
            ))}
          </div>
        )}
      </Field>
      <details class="fold" open={own.length > 0 || ownErrors} data-testid={`${prefix}-finger-peaks`}>
        <summary>A peak per finger{own.length ? ` (${own.length} set)` : ""}</summary>
        <p class="muted small">Empty: the finger goes to the peak above. A stiff finger need not hold back the others.</p>
        <div class="row">
          {form.fingers.map((f) => (
            <TextField
              key={f}
              id={`${prefix}-peak-${f}`}
              label={`${FINGER_LABEL[f]} peak (°)`}
              value={form.finger_peaks_deg?.[f] ?? ""}
              inputMode="decimal"
              size={6}
              onInput={(v) => setOwn(f, v)}
              error={errors[fingerPeakField(f)]}
              hint={`≤ ${limitDeg(f).toFixed(1)}°`}
            />
          ))}
        </div>
      </details>
      <details class="fold">
        <summary>Holds at peak and rest</summary>
        <div class="row">
          <TextField
            id={`${prefix}-hold-peak`}
            label="Hold at peak (s)"
            value={form.hold_peak_s}
            inputMode="decimal"
            size={5}
            onInput={(v) => set({ ...form, hold_peak_s: v })}
            error={errors.hold_peak_s}
            hint="0–30 s"
          />
          <TextField
            id={`${prefix}-hold-rest`}
            label="Hold at rest (s)"
            value={form.hold_rest_s}
            inputMode="decimal"
            size={5}
            onInput={(v) => set({ ...form, hold_rest_s: v })}
            error={errors.hold_rest_s}
            hint="0–30 s"
          />
        </div>
      </details>
    </>
  );
}

export const DEFAULT_PASSIVE: PassiveForm = {
  peak_deg: "45",
  finger_peaks_deg: {},
  period_s: "10",
  repetitions: "5",
  fingers: [...FINGERS],
  hold_peak_s: "0",
  hold_rest_s: "0",
};

/** The form's fields of a server path under "parameters". */
export function passiveField(path: string): string | null {
  const map: Record<string, string> = {
    "parameters.peak_rad": "peak_deg",
    "parameters.period_s": "period_s",
    "parameters.repetitions": "repetitions",
    "parameters.fingers": "fingers",
    "parameters.hold_peak_s": "hold_peak_s",
    "parameters.hold_rest_s": "hold_rest_s",
  };
  if (map[path]) return map[path] as string;
  if (path.startsWith("parameters.fingers.")) return "fingers";
  const own = /^parameters\.finger_peaks_rad\.(\w+)$/.exec(path)?.[1];
  if (own !== undefined && isFinger(own)) return fingerPeakField(own);
  if (path === "parameters.finger_peaks_rad" || path === "parameters.passive") return "peak_deg";
  return null;
}
