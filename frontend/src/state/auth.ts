/**
 * Who is logged in, logging in and out, and the idle logoff.
 *
 * The server logs a login off after PAMDASH_IDLE_TIMEOUT_S unused (15 min); this
 * page's own polling is marked X-Pamdash-Background and does not count as use. The
 * page also counts the person's inactivity (no key, click, touch or wheel), warns a
 * minute before, and logs out. The warning is a banner, not a dialog: nothing may
 * cover the emergency stop.
 *
 * Presence, not input: a therapist watching a running session hands-off is at work. While
 * the page shows a live session's console (`watchingLive`), each second counts as
 * activity, and once a minute a request without the background header tells the server
 * so too. When the session ends, or the console is left, the login idles out again.
 */
import { api, csrf, onLoggedOut, stopLine, unwrap } from "../api/client";
import type { User } from "../api/types";
import { Store } from "../lib/store";

export type AuthState =
  | { kind: "loading" }
  | { kind: "anonymous"; message: string }
  | { kind: "user"; user: User; idleTimeoutS: number };

export const auth = new Store<AuthState>({ kind: "loading" });

/** Seconds left before the idle logoff, while the warning shows; else null. */
export const idleWarning = new Store<number | null>(null);

export const IDLE_WARNING_S = 60;

let lastActivity = Date.now();
let idleTimer: number | undefined;
let lastPresenceSent = 0;

/** How many consoles of running sessions this page shows now (set by the console). */
let watching = 0;

/** Seconds between the requests that tell the server someone is watching. */
export const PRESENCE_EVERY_S = 60;

/**
 * The console of a running session is on screen: count it as presence until the
 * returned function is called (the session ended or the console was left).
 */
export function watchingLive(): () => void {
  watching += 1;
  noteActivity();
  let done = false;
  return () => {
    if (done) return;
    done = true;
    watching -= 1;
    noteActivity(); // the idle clock starts when watching stops, not when it started
  };
}

/** "15 min", "1 min 30 s", "45 s": a duration as a person reads it, never rounded. */
export function formatDuration(totalS: number): string {
  const s = Math.max(0, Math.round(totalS));
  const minutes = Math.floor(s / 60);
  const seconds = s % 60;
  if (minutes === 0) return `${seconds} s`;
  return seconds === 0 ? `${minutes} min` : `${minutes} min ${seconds} s`;
}

function accept(user: User, token: string, idleTimeoutS: number, linePort?: number | null): void {
  csrf.token = token;
  stopLine.port = linePort ?? null;
  lastActivity = Date.now();
  auth.set({ kind: "user", user, idleTimeoutS });
  startIdleWatch();
}

function forget(message: string): void {
  csrf.token = "";
  stopLine.port = null;
  stopIdleWatch();
  idleWarning.set(null);
  auth.set({ kind: "anonymous", message });
}

onLoggedOut.handler = (message) => {
  if (auth.get().kind === "user") forget(message);
};

/** After a reload: the cookie may still be a login. */
export async function restore(): Promise<void> {
  try {
    const me = await unwrap(api.GET("/api/v1/auth/me"));
    accept(me.user, me.csrf_token, me.idle_timeout_s, me.stop_line_port);
  } catch {
    forget("");
  }
}

export async function login(username: string, password: string): Promise<void> {
  const out = await unwrap(api.POST("/api/v1/auth/login", { body: { username, password } }));
  accept(out.user, out.csrf_token, out.idle_timeout_s, out.stop_line_port);
}

export async function logout(message = "You have logged out."): Promise<void> {
  try {
    await unwrap(api.POST("/api/v1/auth/logout"));
  } catch {
    /* gone already */
  }
  forget(message);
}

export function noteActivity(): void {
  lastActivity = Date.now();
  if (idleWarning.get() !== null) idleWarning.set(null);
}

/** "Stay logged in": activity, and a request so the server's clock restarts too. */
export async function stayLoggedIn(): Promise<void> {
  noteActivity();
  try {
    await unwrap(api.GET("/api/v1/auth/me"));
  } catch {
    /* a 401 logs out by itself */
  }
}

const ACTIVITY = ["keydown", "pointerdown", "wheel", "touchstart"] as const;

function startIdleWatch(): void {
  stopIdleWatch();
  for (const ev of ACTIVITY) window.addEventListener(ev, noteActivity, { capture: true, passive: true });
  idleTimer = window.setInterval(checkIdle, 1000);
}

function stopIdleWatch(): void {
  for (const ev of ACTIVITY) window.removeEventListener(ev, noteActivity, { capture: true });
  window.clearInterval(idleTimer);
  idleTimer = undefined;
}

function checkIdle(): void {
  const a = auth.get();
  if (a.kind !== "user") return;
  if (watching > 0 && document.visibilityState !== "hidden") {
    noteActivity();
    if (Date.now() - lastPresenceSent >= PRESENCE_EVERY_S * 1000) {
      lastPresenceSent = Date.now();
      void api.GET("/api/v1/auth/me").catch(() => undefined); // a 401 logs out by itself
    }
    return;
  }
  const idleS = (Date.now() - lastActivity) / 1000;
  const left = a.idleTimeoutS - idleS;
  if (left <= 0) {
    void logout(`You were logged off after ${formatDuration(a.idleTimeoutS)} without activity.`);
  } else if (left <= Math.min(IDLE_WARNING_S, a.idleTimeoutS / 2)) {
    idleWarning.set(Math.ceil(left));
  } else if (idleWarning.get() !== null) {
    idleWarning.set(null);
  }
}
