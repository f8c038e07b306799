/**
 * The live WebSocket's messages (docs/api.md, "Live telemetry"), checked before use:
 * a message that does not have the expected shape is dropped, never half-applied.
 * Angles rad, pressures kPa; a missing reading is null.
 */

export type Five = (number | null)[];

/** An active session's training state, in each of its samples (docs/active.md). */
export interface ActiveState {
  phase: string;
  repetitions: number;
  successes: number;
  /** Per finger, the assistance level 0-1 (the next movement's while waiting). */
  level: Five;
  target_rad: Five;
  /** The EMG envelope in rest baselines, or null. */
  emg_ratio: number | null;
}

/** One scored repetition of an active session. */
export interface RepetitionMessage {
  type: "repetition";
  repetition: number;
  assistance: Five;
  success: boolean[];
  initiated_by: string;
}

/** What a measurement asks of the patient now, from the protocol running (docs/assessments.md). */
export interface Instruction {
  /** The assessment's test: "active_range", "passive_range", "resistance". */
  test: string;
  /** "flex", "relax" or "extend"; null where the patient stays relaxed while the glove moves. */
  action: string | null;
  /** Seconds left in this part; null where the glove decides when it ends. */
  remaining_s: number | null;
}

export interface SampleMessage {
  type: "sample";
  sequence: number;
  t_s: number;
  desired_rad: Five;
  measured_rad: Five;
  error_rad: Five;
  pressure_a_kpa: Five;
  pressure_b_kpa: Five;
  command_a_kpa: Five;
  command_b_kpa: Five;
  safety_state: string;
  status: string;
  /** False while the glove is not tracking (paused, vented, identifying the hand). */
  tracking: boolean;
  /** While the hand is identified before tracking: how far (0-1); else null. */
  identifying: number | null;
  /** A measurement's instruction to the patient; null outside one and while paused. */
  instruction: Instruction | null;
  active?: ActiveState;
}

export interface EventMessage {
  type: "event";
  at: string;
  alarm: string;
  priority: string;
  message: string;
  finger: string | null;
  latched: boolean;
}

export interface StatusMessage {
  type: "status";
  status: string;
  fault: string | null;
  run_id: number | null;
  at: string | null;
}

export type LiveMessage = SampleMessage | EventMessage | StatusMessage | RepetitionMessage;

const FIVE_FIELDS = [
  "desired_rad",
  "measured_rad",
  "error_rad",
  "pressure_a_kpa",
  "pressure_b_kpa",
  "command_a_kpa",
  "command_b_kpa",
] as const;

function five(x: unknown): Five | null {
  if (!Array.isArray(x) || x.length !== 5) return null;
  for (const v of x) {
    if (v !== null && (typeof v !== "number" || !Number.isFinite(v))) return null;
  }
  return x as Five;
}

const str = (x: unknown): x is string => typeof x === "string";
const num = (x: unknown): x is number => typeof x === "number" && Number.isFinite(x);

/** One message from its JSON text, or null when it is not one we know. */
export function parseLiveMessage(text: string): LiveMessage | null {
  let m: unknown;
  try {
    m = JSON.parse(text);
  } catch {
    return null;
  }
  if (m === null || typeof m !== "object") return null;
  const o = m as Record<string, unknown>;
  if (o.type === "sample") {
    if (!num(o.sequence) || !num(o.t_s)) return null;
    const out: Record<string, unknown> = {
      type: "sample",
      sequence: o.sequence,
      t_s: o.t_s,
      safety_state: str(o.safety_state) ? o.safety_state : "",
      status: str(o.status) ? o.status : "",
      tracking: o.tracking !== false,
      identifying: num(o.identifying) ? o.identifying : null,
      instruction: instruction(o.instruction),
    };
    for (const f of FIVE_FIELDS) {
      const v = five(o[f]);
      if (v === null) return null;
      out[f] = v;
    }
    if (o.active !== undefined) {
      const a = activeState(o.active);
      if (a === null) return null;
      out.active = a;
    }
    return out as unknown as SampleMessage;
  }
  if (o.type === "repetition") {
    const assistance = five(o.assistance);
    const ok = Array.isArray(o.success) && o.success.length === 5 && o.success.every((x) => typeof x === "boolean");
    if (!num(o.repetition) || assistance === null || !ok) return null;
    return {
      type: "repetition",
      repetition: o.repetition,
      assistance,
      success: o.success as boolean[],
      initiated_by: str(o.initiated_by) ? o.initiated_by : "",
    };
  }
  if (o.type === "event") {
    if (!str(o.alarm) || !str(o.message)) return null;
    return {
      type: "event",
      at: str(o.at) ? o.at : "",
      alarm: o.alarm,
      priority: str(o.priority) ? o.priority : "",
      message: o.message,
      finger: str(o.finger) ? o.finger : null,
      latched: o.latched === true,
    };
  }
  if (o.type === "status") {
    if (!str(o.status)) return null;
    return {
      type: "status",
      status: o.status,
      fault: str(o.fault) ? o.fault : null,
      run_id: num(o.run_id) ? o.run_id : null,
      at: str(o.at) ? o.at : null,
    };
  }
  return null;
}

function activeState(x: unknown): ActiveState | null {
  if (x === null || typeof x !== "object") return null;
  const a = x as Record<string, unknown>;
  const level = five(a.level);
  const target = five(a.target_rad);
  if (!str(a.phase) || !num(a.repetitions) || !num(a.successes) || level === null || target === null) return null;
  return {
    phase: a.phase,
    repetitions: a.repetitions,
    successes: a.successes,
    level,
    target_rad: target,
    emg_ratio: num(a.emg_ratio) ? a.emg_ratio : null,
  };
}

function instruction(x: unknown): Instruction | null {
  if (x === null || typeof x !== "object") return null;
  const i = x as Record<string, unknown>;
  if (!str(i.test)) return null;
  return { test: i.test, action: str(i.action) ? i.action : null, remaining_s: num(i.remaining_s) ? i.remaining_s : null };
}
