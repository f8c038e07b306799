/**
 * The server's errors (docs/api.md, "Errors") as one shape the forms can show:
 * a sentence, and for a 422 the messages by field.
 *
 * 422 bodies are FastAPI's list: `{loc: ["body", "parameters", "passive", "peak_rad"],
 * msg}`; our own refusals put the path in one string (`["body", "parameters.peak_rad"]`).
 * Both become the field path "parameters.peak_rad" (the union's tag dropped).
 */

import { degreesInText } from "./units";

export interface ApiErrorInfo {
  status: number;
  message: string;
  /** field path → message, for a 422 */
  fields: Record<string, string>;
  /** the 409's context: the clashing booking, the session's status… */
  context: Record<string, unknown>;
  retryAfterS: number | null;
}

const UNION_TAGS = new Set(["passive", "mirror", "identification", "assessment"]);

export function fieldPath(loc: unknown): string {
  if (!Array.isArray(loc)) return "";
  const parts = loc
    .map((p) => (typeof p === "number" ? String(p) : typeof p === "string" ? p : ""))
    .filter((p) => p !== "");
  if (parts[0] === "body" || parts[0] === "query" || parts[0] === "path") parts.shift();
  const flat = parts.join(".").split(".");
  return flat.filter((p, i) => !(i > 0 && flat[i - 1] === "parameters" && UNION_TAGS.has(p))).join(".");
}

function text(x: unknown): string {
  return typeof x === "string" ? x : "";
}

/** Trim pydantic's "Value error, " prefix (the field's label already says what); angles
 * in degrees, as every angle a person reads. */
function cleanMessage(msg: string): string {
  return degreesInText(msg.replace(/^Value error, /, ""));
}

export function parseApiError(
  status: number,
  body: unknown,
  retryAfter: string | null = null,
): ApiErrorInfo {
  const info: ApiErrorInfo = {
    status,
    message: "",
    fields: {},
    context: {},
    retryAfterS: null,
  };
  const detail = body !== null && typeof body === "object" ? (body as { detail?: unknown }).detail : undefined;
  if (Array.isArray(detail)) {
    for (const item of detail) {
      if (item === null || typeof item !== "object") continue;
      const path = fieldPath((item as { loc?: unknown }).loc) || "request";
      const msg = cleanMessage(text((item as { msg?: unknown }).msg)) || "is not valid";
      info.fields[path] = info.fields[path] ? `${info.fields[path]}; ${msg}` : msg;
    }
    info.message = "Some values were refused; see the marked fields.";
  } else if (typeof detail === "string") {
    info.message = degreesInText(detail);
  } else if (detail !== null && typeof detail === "object") {
    const { message, ...rest } = detail as { message?: unknown };
    info.message = degreesInText(text(message));
    info.context = rest;
  }
  if (status === 429 && retryAfter !== null) {
    const s = Number(retryAfter);
    info.retryAfterS = Number.isFinite(s) ? s : null;
  }
  if (!info.message) info.message = defaultMessage(status);
  return info;
}

export function defaultMessage(status: number): string {
  if (status === 0) return "The server cannot be reached.";
  if (status === 401) return "Not logged in, or logged off after being idle.";
  if (status === 403) return "You may not do this.";
  if (status === 404) return "Not found.";
  if (status === 409) return "Not possible in the current state.";
  if (status === 422) return "Some values were refused.";
  if (status === 429) return "Too many attempts; wait and try again.";
  if (status >= 500) return "The server had an error; it has been logged.";
  return `The request failed (${status}).`;
}

/**
 * Route server field paths to a form's fields: `map(path)` gives the form's field name
 * or null; whatever has no field goes to the form's general message.
 */
export function splitFieldErrors(
  fields: Record<string, string>,
  map: (path: string) => string | null,
): { byField: Record<string, string>; rest: string[] } {
  const byField: Record<string, string> = {};
  const rest: string[] = [];
  for (const [path, msg] of Object.entries(fields)) {
    const name = map(path);
    if (name === null) rest.push(`${path}: ${msg}`);
    else byField[name] = byField[name] ? `${byField[name]}; ${msg}` : msg;
  }
  return { byField, rest };
}
