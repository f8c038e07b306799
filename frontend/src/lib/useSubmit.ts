/**
 * One way for every form to send: its own checks first, then the request, busy while it
 * runs; a refusal shown where it belongs. A 422's `detail[].loc` goes beside the fields
 * it names (`field` maps the server's path to the form's field), what names no field and
 * a 409's or any other sentence go to the form's message.
 */
import { useRef, useState } from "preact/hooks";
import { errorInfo } from "../api/client";
import { type ApiErrorInfo, splitFieldErrors } from "./errors";
import type { FieldErrors } from "./validation";

export interface FormState {
  /** the form's field name → its message (the form's checks, or the server's 422) */
  errors: FieldErrors;
  /** the sentence for the whole form */
  message: string;
  /** the server's field messages that belong to no field of the form, "path: message" */
  rest: string[];
  /** a 409's context: the clashing booking… */
  context: Record<string, unknown>;
  /** true while the request runs */
  busy: boolean;
  /** what is under way, in words (given to `send`), while busy */
  note: string;
}

export const IDLE_FORM: FormState = { errors: {}, message: "", rest: [], context: {}, busy: false, note: "" };

export interface SubmitOptions {
  /** The form's field for a server path (`parameters.peak_rad`), or null for the form's
   * message. Without it, the server's paths are the form's field names. */
  field?: (path: string) => string | null;
  /** The form's sentence for a refusal; without it, the server's. */
  message?: (info: ApiErrorInfo) => string;
  /** A refusal that belongs beside one field (a taken code's 409): that field, or null. */
  conflictField?: (info: ApiErrorInfo) => string | null;
  /** The form's sentence when its own checks fail; without it, none (the fields say it). */
  invalidMessage?: string;
}

/** What `send` ends with: the request's value, or the server's refusal. */
export type Sent<T> = { ok: true; value: T } | { ok: false; info: ApiErrorInfo };

/** What a refusal shows in the form (the state's error parts). */
export function refusal(info: ApiErrorInfo, options: SubmitOptions): Pick<FormState, "errors" | "message" | "rest" | "context"> {
  const split = splitFieldErrors(info.fields, options.field ?? ((path) => path));
  const beside = options.conflictField?.(info) ?? null;
  if (beside !== null) return { errors: { [beside]: info.message }, message: "", rest: split.rest, context: info.context };
  return { errors: split.byField, message: options.message ? options.message(info) : info.message, rest: split.rest, context: info.context };
}

/** The submission's rules, apart from Preact: every change of state goes to `update`. */
export class FormSubmission {
  constructor(
    private readonly options: () => SubmitOptions,
    private readonly update: (change: Partial<FormState>) => void,
  ) {}

  /** The form's own checks: true (and the errors shown) when a field is wrong. */
  rejected(errors: FieldErrors): boolean {
    const bad = Object.keys(errors).length > 0;
    this.update({ errors, message: bad ? (this.options().invalidMessage ?? "") : "", rest: [], context: {} });
    return bad;
  }

  /** Run the request, busy meanwhile; a refusal is shown, and returned to the caller. */
  async send<T>(request: () => Promise<T>, note = ""): Promise<Sent<T>> {
    this.update({ errors: {}, message: "", rest: [], context: {}, busy: true, note });
    try {
      const value = await request();
      this.update({ busy: false, note: "" });
      return { ok: true, value };
    } catch (e) {
      const info = errorInfo(e);
      this.update({ ...refusal(info, this.options()), busy: false, note: "" });
      return { ok: false, info };
    }
  }
}

export interface SubmitForm extends FormState {
  rejected: (errors: FieldErrors) => boolean;
  send: <T>(request: () => Promise<T>, note?: string) => Promise<Sent<T>>;
  /** Back to nothing shown (a form cleared). */
  reset: () => void;
}

/** A form's submission state and its two steps, `rejected` (its checks) and `send`. */
export function useSubmit(options: SubmitOptions = {}): SubmitForm {
  const [state, setState] = useState<FormState>(IDLE_FORM);
  const latest = useRef(options);
  latest.current = options; // the field map may depend on the form's values (the console's mode)
  const [submission] = useState(
    () => new FormSubmission(() => latest.current, (change) => setState((s) => ({ ...s, ...change }))),
  );
  return {
    ...state,
    rejected: (errors) => submission.rejected(errors),
    send: (request, note) => submission.send(request, note),
    reset: () => setState(IDLE_FORM),
  };
}
