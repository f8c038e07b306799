import { TextField } from "../Field";
import type { MirrorForm } from "./form";

/** The mirror settings: smoothing and, for live sources, the healthy hand's full flexion. */
export function MirrorSettings({
  form,
  set,
  errors,
  healthySide,
}: {
  form: MirrorForm;
  set: (f: MirrorForm) => void;
  errors: Record<string, string>;
  healthySide: "left" | "right" | null;
}) {
  const fc = Number(form.cutoff_hz.replace(",", "."));
  const delayMs = Number.isFinite(fc) && fc > 0 ? 1000 / (2 * Math.PI * fc) : null;
  return (
    <details class="fold" open={Boolean(errors.cutoff_hz || errors.healthy_flexion_deg)}>
      <summary>Mirror settings</summary>
      {healthySide ? (
        <p class="muted small" data-testid="healthy-side">
          Healthy hand: {healthySide} (the patient's affected side is {healthySide === "left" ? "right" : "left"}).
        </p>
      ) : null}
      <div class="row">
        <TextField
          id="start-cutoff"
          label="Smoothing (Hz)"
          value={form.cutoff_hz}
          inputMode="decimal"
          size={5}
          onInput={(v) => set({ ...form, cutoff_hz: v })}
          error={errors.cutoff_hz}
          hint={`0.5–10 Hz; lower is smoother and later${delayMs !== null ? ` (delay ${delayMs.toFixed(0)} ms)` : ""}`}
        />
        {form.kind !== "take" ? (
          <TextField
            id="start-healthy-flexion"
            label="Healthy hand's full flexion (°)"
            value={form.healthy_flexion_deg}
            inputMode="decimal"
            size={6}
            onInput={(v) => set({ ...form, healthy_flexion_deg: v })}
            error={errors.healthy_flexion_deg}
            hint="scales its movement onto the affected hand's range; empty: a fist (143.2°)"
          />
        ) : (
          <p class="muted small">A take is scaled by its own range.</p>
        )}
      </div>
    </details>
  );
}
