/**
 * Following one live session: its WebSocket, the last 30 s of samples in a ring, the
 * running statistics, the safety events, and the state of the stream and the glove.
 *
 * The session outlives page changes (the app keeps one LiveSession while it is live):
 * navigating to the schedule must not leave the session unwatched, which would pause
 * it after PAMDASH_UNATTENDED_PAUSE_S. A lost stream reconnects with back-off; what
 * the samples mean stays with the server (the run's status comes in the stream).
 */
import { api, unwrap } from "../api/client";
import type { Session } from "../api/types";
import { FINGERS, type Finger } from "../lib/fingers";
import { LiveStatistics, type ErrorStatistics } from "../lib/livestats";
import { SampleRing } from "../lib/ringbuffer";
import { Store } from "../lib/store";
import {
  type ActiveState,
  type EventMessage,
  type Instruction,
  parseLiveMessage,
  type RepetitionMessage,
  type SampleMessage,
} from "./messages";

export const WINDOW_S = 30;
/** 30 s at up to 60 Hz (PAMDASH_TELEMETRY_HZ), with room to spare. */
export const RING_CAPACITY = 2048;

/** The plotted series of each finger, in ring channel order (series * 5 + finger). */
export const SERIES = ["desired_rad", "measured_rad", "error_rad", "pressure_a_kpa", "pressure_b_kpa"] as const;
export type SeriesName = (typeof SERIES)[number];
export const channelOf = (series: number, finger: number): number => series * 5 + finger;

export type StreamState = "connecting" | "live" | "reconnecting" | "ended" | "refused";

export interface LiveInfo {
  runId: number;
  stationId: number | null;
  stream: StreamState;
  streamDetail: string;
  reconnects: number;
  status: string;
  fault: string | null;
  safetyState: string;
  events: EventMessage[];
  stats: ErrorStatistics[];
  samples: number;
  session: Session | null;
  /** An active session's training state (newest sample's) and its scored repetitions. */
  active: ActiveState | null;
  repetitions: RepetitionMessage[];
  /** A measurement's instruction to the patient (newest sample's), or null. */
  instruction: Instruction | null;
}

const MAX_EVENTS = 500;

export class LiveSession {
  readonly ring = new SampleRing(RING_CAPACITY, SERIES.length * 5);
  readonly stats = new LiveStatistics(5);
  readonly info: Store<LiveInfo>;
  /** The newest sample (the readouts), and a counter the plots watch for new data. */
  newest: SampleMessage | null = null;
  version = 0;
  /** performance.now() of the newest sample's arrival. */
  lastSampleAt = 0;
  /** Received, in order, for the benchmark: sequence of the newest sample. */
  lastSequence = -1;

  /** With the benchmark's flag: (t_s, arrival ms) pairs, to see whether we fall behind. */
  readonly arrivals: number[] | null = window.__PAMDASH_PERF__ === true ? [] : null;

  private ws: WebSocket | null = null;
  private closed = false;
  private retryTimer: number | undefined;
  private statsTimer: number | undefined;
  private backoffMs = 500;
  private lost = false;
  private readonly row = new Array<number | null>(SERIES.length * 5).fill(null);

  constructor(runId: number, stationId: number | null, session: Session | null = null) {
    this.info = new Store<LiveInfo>({
      runId,
      stationId,
      stream: "connecting",
      streamDetail: "",
      reconnects: 0,
      status: session?.status ?? "running",
      fault: session?.fault ?? null,
      safetyState: "",
      events: [],
      stats: this.stats.result(),
      samples: 0,
      session,
      active: null,
      repetitions: [],
      instruction: null,
    });
  }

  get runId(): number {
    return this.info.get().runId;
  }

  start(): void {
    this.connect();
    // Statistics and counters change with every sample; the page re-renders them 4×/s.
    this.statsTimer = window.setInterval(() => this.publishStats(), 250);
    void this.loadEvents();
    void this.loadRepetitions();
  }

  /** Stop following (the page closes it when the session has ended or on logout). */
  close(): void {
    this.closed = true;
    window.clearTimeout(this.retryTimer);
    window.clearInterval(this.statsTimer);
    this.ws?.close(1000);
    this.ws = null;
  }

  private patch(p: Partial<LiveInfo>): void {
    this.info.set({ ...this.info.get(), ...p });
  }

  private received = 0;
  private published = -1;

  private publishStats(): void {
    if (this.received === this.published) return;
    this.published = this.received;
    this.patch({ stats: this.stats.result(), samples: this.received });
  }

  private async loadEvents(): Promise<void> {
    // Events from before we joined (a reload, or a second laptop): the stream only
    // sends the newest of each type to a late viewer.
    try {
      const past = await unwrap(
        api.GET("/api/v1/sessions/{run_id}/events", { params: { path: { run_id: this.runId } } }),
      );
      const known = new Set(this.info.get().events.map((e) => `${e.at}|${e.alarm}|${e.message}`));
      const older: EventMessage[] = past
        .map((e) => ({
          type: "event" as const,
          at: e.at,
          alarm: e.alarm,
          priority: e.priority,
          message: e.message,
          finger: e.finger ?? null,
          latched: e.latched,
        }))
        .filter((e) => !known.has(`${e.at}|${e.alarm}|${e.message}`));
      this.patch({ events: [...older, ...this.info.get().events].slice(-MAX_EVENTS) });
    } catch {
      /* shown as they come */
    }
  }

  private connect(): void {
    if (this.closed) return;
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    const ws = new WebSocket(`${proto}//${location.host}/api/v1/sessions/${this.runId}/live`);
    this.ws = ws;
    ws.onopen = () => {
      this.backoffMs = 500;
      const again = this.lost;
      this.lost = false;
      this.patch({
        stream: "live",
        streamDetail: "",
        reconnects: this.info.get().reconnects + (again ? 1 : 0),
      });
    };
    ws.onmessage = (ev: MessageEvent) => {
      if (typeof ev.data === "string") this.handle(ev.data);
    };
    ws.onclose = (ev: CloseEvent) => {
      if (this.ws !== ws) return;
      this.ws = null;
      void this.closedWith(ev.code);
    };
  }

  private async closedWith(code: number): Promise<void> {
    if (this.closed) return;
    if (code === 4401) {
      this.patch({ stream: "refused", streamDetail: "not logged in" });
      return;
    }
    if (code === 4403 || code === 4404) {
      this.patch({
        stream: "refused",
        streamDetail: code === 4403 ? "this patient is not assigned to you" : "no such session",
      });
      return;
    }
    // Ended, or lost? The server closes with 1000 after a session's last status.
    try {
      const run = await unwrap(
        api.GET("/api/v1/sessions/{run_id}", { params: { path: { run_id: this.runId } } }),
      );
      if (run.ended_at) {
        this.patch({ stream: "ended", streamDetail: "", status: run.status, session: run, fault: null });
        window.clearInterval(this.statsTimer);
        this.publishStats();
        return;
      }
    } catch {
      /* the server itself is unreachable: keep trying */
    }
    const why = code === 1013 ? "the page fell behind the stream" : "connection lost";
    this.lost = true;
    this.patch({ stream: "reconnecting", streamDetail: why });
    this.retryTimer = window.setTimeout(() => this.connect(), this.backoffMs);
    this.backoffMs = Math.min(this.backoffMs * 2, 5000);
  }

  /** One message's text (public for the benchmark's synthetic feed and the tests). */
  handle(text: string): void {
    const m = parseLiveMessage(text);
    if (m === null) return;
    if (m.type === "sample") this.onSample(m);
    else if (m.type === "repetition") this.onRepetition(m);
    else if (m.type === "event") {
      this.patch({ events: [...this.info.get().events, m].slice(-MAX_EVENTS) });
    } else {
      this.patch({ status: m.status, fault: m.fault });
    }
  }

  private onSample(m: SampleMessage): void {
    // A late joiner (or a reconnect) first gets the newest sample again.
    if (m.sequence <= this.lastSequence) return;
    if (this.ring.length > 0 && m.t_s < this.ring.newestTime) this.ring.clear();
    this.lastSequence = m.sequence;
    const row = this.row;
    for (let s = 0; s < SERIES.length; s++) {
      const values = m[SERIES[s] as SeriesName];
      for (let f = 0; f < 5; f++) row[s * 5 + f] = values[f] ?? null;
    }
    this.ring.push(m.t_s, row);
    if (m.tracking) this.stats.add(m.error_rad, m.measured_rad); // as the server's statistics
    this.received++;
    this.newest = m;
    this.version++;
    this.lastSampleAt = performance.now();
    if (this.arrivals) this.arrivals.push(m.t_s, this.lastSampleAt);
    const i = this.info.get();
    if (i.status !== m.status || i.safetyState !== m.safety_state) {
      this.patch({ status: m.status || i.status, safetyState: m.safety_state });
    }
    // The phase and counts re-render the page; the fingers' angles are read from
    // `newest` at display rate by the biofeedback itself.
    const a = m.active;
    const was = i.active;
    if (a && (!was || was.phase !== a.phase || was.repetitions !== a.repetitions || was.successes !== a.successes)) {
      this.patch({ active: a });
    }
    // The instruction re-renders the page when what it shows changes: the test, the
    // action, or the whole seconds left.
    if (instructionShown(m.instruction) !== instructionShown(i.instruction)) {
      this.patch({ instruction: m.instruction });
    }
  }

  private onRepetition(m: RepetitionMessage): void {
    const reps = this.info.get().repetitions;
    if (reps.some((r) => r.repetition === m.repetition)) return; // a reconnect sends it again
    this.patch({ repetitions: [...reps, m].sort((a, b) => a.repetition - b.repetition) });
  }

  /** Repetitions scored before we joined (a reload): the stream sends only new ones. */
  private async loadRepetitions(): Promise<void> {
    try {
      const rows = await unwrap(
        api.GET("/api/v1/sessions/{run_id}/repetitions", { params: { path: { run_id: this.runId } } }),
      );
      for (const m of repetitionsFromRows(rows)) this.onRepetition(m);
    } catch {
      // Not fatal: the live ones still come.
    }
  }
}

/** What of an instruction the console shows, as a key: it changes when the screen does. */
export function instructionShown(i: Instruction | null): string {
  if (i === null) return "";
  return `${i.test}|${i.action ?? ""}|${i.remaining_s === null ? "" : secondsLeft(i.remaining_s)}`;
}

/** The whole seconds left shown for a part with `remaining_s` to go (3.2 s left: "4 s"). */
export function secondsLeft(remainingS: number): number {
  return Math.max(1, Math.ceil(remainingS));
}

/** The API's per-finger repetition rows as the stream's per-repetition messages. */
export function repetitionsFromRows(
  rows: { repetition: number; finger: string; assistance: number; success: boolean; initiated_by: string }[],
): RepetitionMessage[] {
  const by = new Map<number, RepetitionMessage>();
  for (const r of rows) {
    const f = FINGERS.indexOf(r.finger as Finger);
    if (f < 0) continue;
    let m = by.get(r.repetition);
    if (!m) {
      m = {
        type: "repetition",
        repetition: r.repetition,
        assistance: [null, null, null, null, null],
        success: [true, true, true, true, true],
        initiated_by: r.initiated_by,
      };
      by.set(r.repetition, m);
    }
    m.assistance[f] = r.assistance;
    m.success[f] = r.success;
  }
  return [...by.values()].sort((a, b) => a.repetition - b.repetition);
}

/** The mean assistance over the fingers that were trained (null ones left out), 0-1. */
export function meanAssistance(m: RepetitionMessage): number | null {
  const known = m.assistance.filter((v): v is number => v !== null);
  return known.length ? known.reduce((a, b) => a + b, 0) / known.length : null;
}
