/**
 * The typed API client: openapi-fetch over the paths generated from the server's
 * OpenAPI schema, so a call that does not match the server does not compile.
 *
 * Logged in by the HttpOnly cookie (docs/api.md); every request that changes
 * something carries the login's CSRF token. A 401 means the login is gone (idle
 * logoff, logout elsewhere): the app returns to the login page. A request that cannot
 * reach the server at all marks the connection as lost (the banner), until /health
 * answers again.
 */
import createClient, { type Middleware } from "openapi-fetch";
import { type ApiErrorInfo, defaultMessage, parseApiError } from "../lib/errors";
import { Store } from "../lib/store";
import type { paths } from "./schema";

export const csrf = { token: "" };

/**
 * The server's emergency stop line (docs/api.md): the stop on a process and port of its
 * own, which overload of the API cannot delay; `null` if the server runs without one.
 */
export const stopLine: { port: number | null } = { port: null };

/** false while the server cannot be reached. */
export const serverReachable = new Store(true);

/** Called on a 401 from anything but the login itself. */
export const onLoggedOut = { handler: (_message: string) => {} };

const SAFE = new Set(["GET", "HEAD", "OPTIONS"]);

/**
 * Headers of the page's own periodic polling (not of anything a person did): the
 * server does not count such a request as activity, so an unattended page still
 * idles out (docs/api.md).
 */
export const BACKGROUND_HEADERS: Readonly<Record<string, string>> = { "X-Pamdash-Background": "1" };

const auth: Middleware = {
  onRequest({ request }) {
    if (!SAFE.has(request.method) && csrf.token) request.headers.set("X-CSRF-Token", csrf.token);
    return request;
  },
  onResponse({ request, response }) {
    serverReachable.set(true);
    if (response.status === 401 && !new URL(request.url).pathname.startsWith("/api/v1/auth/login")) {
      onLoggedOut.handler("You were logged off (idle for too long, or logged out elsewhere).");
    }
    return response;
  },
  onError({ error }) {
    lostConnection();
    return error instanceof Error ? error : new Error(String(error));
  },
};

export const api = createClient<paths>({ baseUrl: "", credentials: "same-origin" });
api.use(auth);

export class ApiError extends Error {
  constructor(readonly info: ApiErrorInfo) {
    super(info.message);
  }
}

type Outcome<T> = { data?: T; error?: unknown; response: Response };

/** The response's data, or an ApiError with the server's message and field errors. */
export async function unwrap<T>(call: Promise<Outcome<T>>): Promise<T> {
  let outcome: Outcome<T>;
  try {
    outcome = await call;
  } catch {
    throw new ApiError({
      status: 0,
      message: defaultMessage(0),
      fields: {},
      context: {},
      retryAfterS: null,
    });
  }
  const { data, error, response } = outcome;
  if (!response.ok) {
    throw new ApiError(parseApiError(response.status, error, response.headers.get("Retry-After")));
  }
  return data as T;
}

export function errorInfo(e: unknown): ApiErrorInfo {
  if (e instanceof ApiError) return e.info;
  return { status: -1, message: String(e), fields: {}, context: {}, retryAfterS: null };
}

let probing: number | undefined;

/** The server did not answer: show the banner and probe /health until it does. */
export function lostConnection(): void {
  serverReachable.set(false);
  if (probing !== undefined) return;
  probing = window.setInterval(async () => {
    try {
      const r = await fetch("/api/v1/health", { cache: "no-store", headers: BACKGROUND_HEADERS });
      if (r.ok) {
        window.clearInterval(probing);
        probing = undefined;
        serverReachable.set(true);
      }
    } catch {
      /* still down */
    }
  }, 2000);
}
