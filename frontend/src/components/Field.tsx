import type { ComponentChildren, JSX } from "preact";
import { CLOCK_FORMAT, DAY_FORMAT } from "../lib/time";

let nextId = 0;
export const uid = (prefix: string): string => `${prefix}-${++nextId}`;

interface FieldProps {
  id: string;
  label: ComponentChildren;
  error?: string | undefined;
  hint?: ComponentChildren;
  children: (aria: {
    id: string;
    "aria-invalid": boolean;
    "aria-describedby"?: string;
  }) => JSX.Element;
}

/** A labelled control with its hint and its error (ours or the server's) beside it. */
export function Field({ id, label, error, hint, children }: FieldProps) {
  const described = [hint ? `${id}-hint` : "", error ? `${id}-error` : ""].filter(Boolean).join(" ");
  return (
    <div class={`field${error ? " field--invalid" : ""}`}>
      <label for={id}>{label}</label>
      {children({ id, "aria-invalid": Boolean(error), ...(described ? { "aria-describedby": described } : {}) })}
      {hint ? (
        <small id={`${id}-hint`} class="hint">
          {hint}
        </small>
      ) : null}
      {error ? (
        <small id={`${id}-error`} class="error" role="alert" data-testid={`error-${id}`}>
          {error}
        </small>
      ) : null}
    </div>
  );
}

/**
 * A day's or a time's input: plain text in the dashboard's one format (docs/frontend.md,
 * "Dates and times"), never the browser's picker, whose format follows its locale.
 */
// No maxLength: "2:30 PM" cut to "2:30" would be a valid, wrong time; it is refused whole.
export const DAY_INPUT = { type: "text", placeholder: DAY_FORMAT, size: 11, autoComplete: "off" } as const;
export const CLOCK_INPUT = { type: "text", placeholder: CLOCK_FORMAT, size: 6, autoComplete: "off" } as const;

interface TextFieldProps {
  id: string;
  label: ComponentChildren;
  value: string;
  onInput: (value: string) => void;
  error?: string | undefined;
  hint?: ComponentChildren;
  /** "date" and "time": typed as text in the dashboard's format (DAY_INPUT, CLOCK_INPUT). */
  type?: "text" | "password" | "date" | "time" | "search";
  inputMode?: "decimal" | "numeric" | "text";
  autoComplete?: string;
  required?: boolean;
  maxLength?: number;
  size?: number;
  disabled?: boolean;
}

export function TextField(p: TextFieldProps) {
  const format = p.type === "date" ? DAY_INPUT : p.type === "time" ? CLOCK_INPUT : null;
  return (
    <Field id={p.id} label={p.label} error={p.error} hint={p.hint}>
      {(aria) => (
        <input
          {...aria}
          name={p.id}
          type={format?.type ?? p.type ?? "text"}
          placeholder={format?.placeholder}
          value={p.value}
          inputMode={p.inputMode}
          autoComplete={p.autoComplete ?? "off"}
          required={p.required}
          maxLength={p.maxLength}
          size={p.size ?? format?.size}
          disabled={p.disabled}
          onInput={(e) => p.onInput((e.currentTarget as HTMLInputElement).value)}
        />
      )}
    </Field>
  );
}

/** The form's messages that belong to no field (and the server's sentence). */
export function FormMessage({ message, rest }: { message?: string | undefined; rest?: string[] }) {
  if (!message && !(rest && rest.length)) return null;
  return (
    <div class="form-message" role="alert" data-testid="form-message">
      {message ? <p>{message}</p> : null}
      {rest && rest.length ? (
        <ul>
          {rest.map((r) => (
            <li key={r}>{r}</li>
          ))}
        </ul>
      ) : null}
    </div>
  );
}
