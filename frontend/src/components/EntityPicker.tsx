import type { ComponentChildren } from "preact";
import type { Patient, Station, User } from "../api/types";
import { Field } from "./Field";

/** How a kind of record is named in a picker. */
export const patientName = (p: Patient): string => p.code;
export const stationName = (s: Pick<Station, "name">): string => s.name;
export const userName = (u: User): string => `${u.full_name} (${u.username})`;

interface EntityPickerProps<T extends { id: number }> {
  id: string;
  label: ComponentChildren;
  error?: string | undefined;
  hint?: ComponentChildren;
  /** The chosen one's value ("" for none). */
  value: string;
  onChange: (value: string) => void;
  /** What can be chosen; undefined while it loads. */
  options: readonly T[] | undefined;
  name: (t: T) => string;
  /** The option's value; the id by default. */
  optionValue?: (t: T) => string;
  disabled?: (t: T) => boolean;
  /** The first option, for choosing none ("Choose…"); none when absent. */
  none?: string;
  /** Beside the select, in its row (a button to look again). */
  after?: ComponentChildren;
}

/** A labelled select of patients, stations, takes or accounts (the records' own lists). */
export function EntityPicker<T extends { id: number }>(p: EntityPickerProps<T>) {
  const optionValue = p.optionValue ?? ((t: T) => String(t.id));
  return (
    <Field id={p.id} label={p.label} error={p.error} hint={p.hint}>
      {(aria) => {
        const select = (
          <select {...aria} value={p.value} onChange={(e) => p.onChange((e.currentTarget as HTMLSelectElement).value)}>
            {p.none !== undefined ? <option value="">{p.none}</option> : null}
            {(p.options ?? []).map((t) => (
              <option key={t.id} value={optionValue(t)} disabled={p.disabled?.(t)}>
                {p.name(t)}
              </option>
            ))}
          </select>
        );
        return p.after ? (
          <span class="row">
            {select}
            {p.after}
          </span>
        ) : (
          select
        );
      }}
    </Field>
  );
}
