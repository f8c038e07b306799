import { TextField } from "../../components/Field";
import type { FieldErrors, SlotForm } from "../../lib/validation";

/** A booking's slot: its day, start and duration (`prefix-date`, `-time`, `-duration`). */
export function SlotFields({
  prefix,
  slot,
  set,
  errors,
  durationSize,
  durationHint,
}: {
  prefix: string;
  slot: SlotForm;
  set: (slot: SlotForm) => void;
  errors: FieldErrors;
  durationSize: number;
  durationHint?: string;
}) {
  return (
    <>
      <TextField id={`${prefix}-date`} label="Date" type="date" value={slot.date} onInput={(v) => set({ ...slot, date: v })} error={errors.date} />
      <TextField id={`${prefix}-time`} label="Start" type="time" value={slot.time} onInput={(v) => set({ ...slot, time: v })} error={errors.time} />
      <TextField
        id={`${prefix}-duration`}
        label="Duration (min)"
        value={slot.duration_min}
        inputMode="numeric"
        size={durationSize}
        onInput={(v) => set({ ...slot, duration_min: v })}
        error={errors.duration_min}
        hint={durationHint}
      />
    </>
  );
}
