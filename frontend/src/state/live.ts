/**
 * The stations and the live sessions this page follows.
 *
 * Every live session on a station that the user may see is followed (its WebSocket
 * open) while the user is logged in, whatever page is shown: the header's emergency
 * stop then always has its targets, and a session is never left unwatched because
 * the therapist opened the schedule.
 */
import { api, BACKGROUND_HEADERS, csrf, errorInfo, stopLine, unwrap } from "../api/client";
import { LIVE_STATUSES, type Session, type Station } from "../api/types";
import { Store } from "../lib/store";
import { LiveSession } from "../live/session";
import { auth } from "./auth";

export const stations = new Store<Station[]>([]);
/** Followed sessions, newest first; ended ones stay until replaced or dismissed. */
export const followed = new Store<LiveSession[]>([]);

const refused = new Set<number>(); // runs we may not see (another therapist's patient)
let pollTimer: number | undefined;

export function sessionOnStation(stationId: number): LiveSession | undefined {
  return followed.get().find((s) => s.info.get().stationId === stationId);
}

export function follow(run: Session): LiveSession {
  const existing = followed.get().find((s) => s.runId === run.id);
  if (existing) return existing;
  const live = new LiveSession(run.id, run.station_id ?? null, run);
  // One session per station: a new one replaces the ended one shown there.
  const others = followed.get().filter((s) => {
    const same = s.info.get().stationId === run.station_id;
    if (same) s.close();
    return !same;
  });
  followed.set([live, ...others]);
  live.start();
  return live;
}

export function dismiss(live: LiveSession): void {
  live.close();
  followed.set(followed.get().filter((s) => s !== live));
}

/**
 * Reads the stations and follows any new live session on them. `background`: the
 * page's own 2 s poll, marked so the server does not count it as the person's activity.
 */
export async function refreshStations({ background = false }: { background?: boolean } = {}): Promise<void> {
  const headers = background ? BACKGROUND_HEADERS : {};
  try {
    const list = await unwrap(api.GET("/api/v1/stations", { headers }));
    stations.set(list);
    for (const st of list) {
      const rid = st.run_id;
      if (rid === null || rid === undefined || refused.has(rid)) continue;
      if (followed.get().some((s) => s.runId === rid)) continue;
      try {
        const run = await unwrap(api.GET("/api/v1/sessions/{run_id}", { params: { path: { run_id: rid } }, headers }));
        if (LIVE_STATUSES.includes(run.status) && !run.ended_at) follow(run);
      } catch (e) {
        if (errorInfo(e).status === 403 || errorInfo(e).status === 404) refused.add(rid);
      }
    }
  } catch {
    /* the banner says the server is unreachable */
  }
}

export function startPolling(): void {
  stopPolling();
  void refreshStations({ background: true });
  pollTimer = window.setInterval(() => void refreshStations({ background: true }), 2000);
}

export function stopPolling(): void {
  window.clearInterval(pollTimer);
  pollTimer = undefined;
  for (const s of followed.get()) s.close();
  followed.set([]);
  stations.set([]);
  refused.clear();
}

auth.subscribe((a) => {
  if (a.kind === "user") startPolling();
  else stopPolling();
});

export interface EstopResult {
  runId: number;
  ok: boolean;
  message: string;
}

/**
 * The emergency stop on the server's stop line: the login's cookie, and its CSRF token as
 * a plain-text body (a request the browser sends without a preflight). Whether the line
 * signalled the session's loop; false without a line or an answer.
 */
async function stopOnLine(runId: number): Promise<boolean> {
  if (stopLine.port === null) return false;
  const line = `${location.protocol}//${location.hostname}:${stopLine.port}`;
  const url = `${line}/sessions/${runId}/emergency-stop`;
  try {
    const r = await fetch(url, {
      method: "POST",
      credentials: "include",
      headers: { "Content-Type": "text/plain" },
      body: csrf.token,
    });
    return r.ok;
  } catch {
    return false;
  }
}

/**
 * The emergency stop: every live session this page can see, at once, each on two paths:
 * the stop line and the API. The first to confirm answers; the API's answer, when it
 * comes, also updates the session's status on the page.
 */
export async function emergencyStopAll(): Promise<EstopResult[]> {
  const ids = new Set<number>();
  for (const s of followed.get()) {
    const i = s.info.get();
    if (i.stream !== "ended" && i.stream !== "refused") ids.add(s.runId);
  }
  for (const st of stations.get()) {
    if (st.run_id !== null && st.run_id !== undefined && !refused.has(st.run_id)) ids.add(st.run_id);
  }
  const results = await Promise.all(
    [...ids].map(async (runId): Promise<EstopResult> => {
      const byApi = stopByApi(runId);
      const vented = { runId, ok: true, message: `session ${runId}: glove vented (stop line)` };
      const byLine = stopOnLine(runId).then((ok) => (ok ? vented : byApi));
      return Promise.race([byApi, byLine]);
    }),
  );
  void refreshStations();
  return results;
}

/** The emergency stop through the API; its answer updates the session on the page. */
async function stopByApi(runId: number): Promise<EstopResult> {
  try {
    const run = await unwrap(
      api.POST("/api/v1/sessions/{run_id}/emergency-stop", { params: { path: { run_id: runId } } }),
    );
    const live = followed.get().find((s) => s.runId === runId);
    live?.info.set({ ...live.info.get(), status: run.status, fault: run.fault ?? null });
    return { runId, ok: true, message: `session ${runId}: ${run.status}, glove vented` };
  } catch (e) {
    const info = errorInfo(e);
    return { runId, ok: info.status === 409, message: `session ${runId}: ${info.message}` };
  }
}
