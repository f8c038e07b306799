/**
 * Form validation before anything is sent. The limits mirror the server's schema
 * (the schemas.py of each backend package); tests/validation.test.ts checks them against the
 * generated openapi.json, so a change on the server that is not made here fails a test.
 * The server stays the authority: its 422s are shown beside the fields too.
 *
 * Each validator takes the form's text fields and gives either the request body
 * or the errors by field name.
 */
import { FINGERS, FINGER_LABEL, type Finger } from "./fingers";
import { parseDecimal, parseInteger } from "./numbers";
import { clockProblem, dayProblem } from "./time";
import { DEG_PER_RAD, floorDeg } from "./units";

export type FieldErrors = Record<string, string>;
export type Checked<T> = { ok: true; value: T } | { ok: false; errors: FieldErrors };

export const LIMITS = {
  codePattern: /^[A-Za-z0-9][A-Za-z0-9_-]{2,31}$/,
  fingerLengthMm: { min: 20, max: 150 },
  notesMax: 2000,
  flexionRad: { min: 0, max: 2.5 },
  extensionRad: { min: 0, max: 1 },
  peakRad: { exclusiveMin: 0, max: 2.5 },
  periodS: { min: 4, max: 120 },
  repetitions: { min: 1, max: 500 },
  holdS: { min: 0, max: 30 },
  nodes: { min: 2, max: 50 },
  seed: { min: 0, max: 2 ** 31 - 1 },
  bookingMaxS: 4 * 3600,
  reasonMax: 500,
  usernamePattern: /^[a-z0-9][a-z0-9._-]{1,63}$/,
  fullNameMax: 128,
  passwordMin: 12,
} as const;

function result<T>(errors: FieldErrors, build: () => T): Checked<T> {
  return Object.keys(errors).length > 0 ? { ok: false, errors } : { ok: true, value: build() };
}

function numberIn(
  errors: FieldErrors,
  field: string,
  text: string,
  min: number,
  max: number,
  unit: string,
  integer = false,
): number {
  const x = integer ? parseInteger(text) : parseDecimal(text);
  if (x === null) {
    errors[field] = integer ? "enter a whole number" : "enter a number";
    return Number.NaN;
  }
  if (x < min || x > max) {
    errors[field] = `must be between ${min} and ${max}${unit ? ` ${unit}` : ""}`;
  }
  return x;
}

// -- log in ----------------------------------------------------------------------------

export interface LoginForm {
  username: string;
  password: string;
}

export function checkLogin(f: LoginForm): Checked<LoginForm> {
  const errors: FieldErrors = {};
  if (f.username.trim() === "") errors.username = "enter your username";
  else if (f.username.length > 64) errors.username = "at most 64 characters";
  if (f.password === "") errors.password = "enter your password";
  else if (f.password.length > 256) errors.password = "at most 256 characters";
  return result(errors, () => ({ username: f.username.trim(), password: f.password }));
}

// -- accounts --------------------------------------------------------------------------

export interface AccountForm {
  username: string;
  full_name: string;
  role: "admin" | "therapist";
}

export function checkAccount(f: AccountForm): Checked<AccountForm> {
  const errors: FieldErrors = {};
  const username = f.username.trim();
  const fullName = f.full_name.trim();
  if (!LIMITS.usernamePattern.test(username)) {
    errors.username = "2–64 characters: lower-case letters, digits, “.”, “_” or “-”, starting with a letter or digit";
  }
  if (!fullName) errors.full_name = "enter the person's name";
  else if (fullName.length > LIMITS.fullNameMax) errors.full_name = `at most ${LIMITS.fullNameMax} characters`;
  return result(errors, () => ({ username, full_name: fullName, role: f.role }));
}

// Letters and digits a person cannot misread (no 0/O, 1/l/I).
const PASSWORD_ALPHABET = "abcdefghijkmnpqrstuvwxyzABCDEFGHJKLMNPQRSTUVWXYZ23456789";

/** A new password from the browser's cryptographic generator: 16 characters (about 93 bits). */
export function newPassword(length = 16): string {
  const out: string[] = [];
  const bytes = new Uint8Array(1);
  while (out.length < Math.max(length, LIMITS.passwordMin)) {
    crypto.getRandomValues(bytes);
    const b = bytes[0] ?? 255;
    // Rejection sampling: no character is likelier than another.
    if (b < 256 - (256 % PASSWORD_ALPHABET.length)) out.push(PASSWORD_ALPHABET[b % PASSWORD_ALPHABET.length] ?? "");
  }
  return out.join("");
}

// -- patients --------------------------------------------------------------------------

export interface PatientForm {
  code: string;
  affected_side: string;
  finger_lengths_mm: string[]; // five, in FINGERS order
  notes: string;
}

export interface PatientBody {
  code: string;
  affected_side: "left" | "right";
  finger_lengths_mm: number[];
  notes: string;
}

export function checkPatient(f: PatientForm): Checked<PatientBody> {
  const errors: FieldErrors = {};
  const code = f.code.trim();
  if (!LIMITS.codePattern.test(code)) {
    errors.code =
      "3–32 letters, digits, - or _, starting with a letter or digit (a code, never a name)";
  }
  if (f.affected_side !== "left" && f.affected_side !== "right") {
    errors.affected_side = "choose the affected side";
  }
  const { min, max } = LIMITS.fingerLengthMm;
  const lengths = FINGERS.map((_, i) =>
    numberIn(errors, `finger_lengths_mm.${i}`, f.finger_lengths_mm[i] ?? "", min, max, "mm"),
  );
  if (f.notes.length > LIMITS.notesMax) errors.notes = `at most ${LIMITS.notesMax} characters`;
  return result(errors, () => ({
    code,
    affected_side: f.affected_side as "left" | "right",
    finger_lengths_mm: lengths,
    notes: f.notes,
  }));
}

// -- range of motion (typed in degrees, sent in rad) -----------------------------------

/** How a range of motion was measured (the server's `RomMethod`). */
export const ROM_METHODS = ["goniometer, active", "goniometer, passive", "glove, active", "glove, passive"] as const;
export type RomMethod = (typeof ROM_METHODS)[number];

export interface RangeForm {
  flexion_deg: string[];
  extension_deg: string[];
  method: RomMethod;
  /** When it was measured: local date and time, as typed. */
  date: string;
  time: string;
}

export interface RangeBody {
  flexion_rad: number[];
  extension_rad: number[];
  source: RomMethod;
  measured_at: string;
}

export function checkRange(f: RangeForm, now: Date = new Date()): Checked<RangeBody> {
  const errors: FieldErrors = {};
  const at = checkedWhen(f.date, f.time, errors, "measured_at", "measured_time");
  // The server allows a few minutes for the clocks of a tablet and the server.
  if (at && at.getTime() > now.getTime() + 5 * 60_000) errors.measured_at = "is in the future";
  const flexMax = floorDeg(LIMITS.flexionRad.max);
  const extMax = floorDeg(LIMITS.extensionRad.max);
  const flex = FINGERS.map((_, i) =>
    numberIn(errors, `flexion_rad.${i}`, f.flexion_deg[i] ?? "", 0, flexMax, "°"),
  );
  const ext = FINGERS.map((_, i) =>
    numberIn(errors, `extension_rad.${i}`, f.extension_deg[i] ?? "", 0, extMax, "°"),
  );
  return result(errors, () => ({
    flexion_rad: flex.map((d) => d / DEG_PER_RAD),
    extension_rad: ext.map((d) => d / DEG_PER_RAD),
    source: f.method,
    // The time typed has minutes only: within the current minute it means now (a second
    // measurement in the same minute is then not "before the newest").
    measured_at: (at && now.getTime() - at.getTime() >= 0 && now.getTime() - at.getTime() < 60_000 ? now : (at as Date)).toISOString(),
  }));
}

// -- a two-point flex-sensor calibration -----------------------------------------------

export interface CalibrationForm {
  raw_straight: string[];
  raw_bent: string[];
  bent_deg: string[];
}

export interface CalibrationBody {
  fingers: { coefficients: number[]; raw_min: number; raw_max: number }[];
}

/** angle = a + b·raw through (raw_straight, 0) and (raw_bent, bent angle). */
export function checkCalibration(f: CalibrationForm): Checked<CalibrationBody> {
  const errors: FieldErrors = {};
  const big = 1e9;
  const fingers = FINGERS.map((_, i) => {
    const r0 = numberIn(errors, `raw_straight.${i}`, f.raw_straight[i] ?? "", -big, big, "");
    const r1 = numberIn(errors, `raw_bent.${i}`, f.raw_bent[i] ?? "", -big, big, "");
    const deg = numberIn(errors, `bent_deg.${i}`, f.bent_deg[i] ?? "", 1, 180, "°");
    if (Number.isFinite(r0) && Number.isFinite(r1) && r0 === r1) {
      errors[`raw_bent.${i}`] = "must differ from the straight reading";
    }
    const slope = deg / DEG_PER_RAD / (r1 - r0);
    return {
      coefficients: [-slope * r0, slope],
      raw_min: Math.min(r0, r1),
      raw_max: Math.max(r0, r1),
    };
  });
  return result(errors, () => ({ fingers }));
}

// -- session parameters ----------------------------------------------------------------

export interface PassiveForm {
  /** The peak of every chosen finger without its own, degrees. */
  peak_deg: string;
  /** A chosen finger's own peak, degrees; missing or empty: `peak_deg`. */
  finger_peaks_deg?: Partial<Record<Finger, string>>;
  period_s: string;
  repetitions: string;
  fingers: Finger[];
  hold_peak_s: string;
  hold_rest_s: string;
}

export interface PassiveBody {
  mode: "passive";
  peak_rad: number;
  /** Only the chosen fingers that have their own peak; left out when none has. */
  finger_peaks_rad?: Partial<Record<Finger, number>>;
  period_s: number;
  repetitions: number;
  fingers: Finger[];
  hold_peak_s: number;
  hold_rest_s: number;
}

/** The error field of a finger's own peak. */
export const fingerPeakField = (f: Finger): string => `peak_${f}`;

/** The chosen fingers that have a peak of their own in the form, in the API's order. */
export function ownPeakFingers(f: PassiveForm): Finger[] {
  return FINGERS.filter((x) => f.fingers.includes(x) && (f.finger_peaks_deg?.[x] ?? "").trim() !== "");
}

/** The largest peak a finger may have, degrees shown (rounded down), and why. */
function peakLimit(fingers: readonly Finger[], flexionRad: number[] | null): { maxDeg: number; limitedBy: string } {
  let maxDeg = floorDeg(LIMITS.peakRad.max);
  let limitedBy = "";
  for (const name of fingers) {
    const lim = flexionRad?.[FINGERS.indexOf(name)];
    if (lim !== undefined && floorDeg(lim) < maxDeg) {
      maxDeg = floorDeg(lim);
      limitedBy = `the ${FINGER_LABEL[name].toLowerCase()}'s measured flexion`;
    }
  }
  return { maxDeg, limitedBy };
}

function checkPeak(errors: FieldErrors, field: string, text: string, limit: { maxDeg: number; limitedBy: string }): number | null {
  const peak = parseDecimal(text);
  if (peak === null) errors[field] = "enter a number";
  else if (peak <= 0) errors[field] = "must be above 0°";
  else if (peak > limit.maxDeg) {
    errors[field] = `at most ${limit.maxDeg.toFixed(1)}°${limit.limitedBy ? ` (${limit.limitedBy})` : ""}`;
  }
  return peak;
}

/**
 * `flexionRad`: the patient's newest measured flexion per finger (the server refuses a
 * peak beyond it for any chosen finger), or null when none was measured. The common peak
 * is limited by the chosen fingers without a peak of their own; each own peak by its
 * finger alone.
 */
export function checkPassive(f: PassiveForm, flexionRad: number[] | null): Checked<PassiveBody> {
  const errors: FieldErrors = {};
  if (f.fingers.length === 0) errors.fingers = "choose at least one finger";
  const own = ownPeakFingers(f);
  const common = f.fingers.filter((x) => !own.includes(x));
  const peak = checkPeak(errors, "peak_deg", f.peak_deg, peakLimit(common, flexionRad));
  const ownPeaks: Partial<Record<Finger, number>> = {};
  for (const x of own) {
    const v = checkPeak(errors, fingerPeakField(x), f.finger_peaks_deg?.[x] ?? "", peakLimit([x], flexionRad));
    if (v !== null) ownPeaks[x] = v / DEG_PER_RAD;
  }
  const { periodS, repetitions, holdS } = LIMITS;
  const period = numberIn(errors, "period_s", f.period_s, periodS.min, periodS.max, "s");
  const reps = numberIn(
    errors,
    "repetitions",
    f.repetitions,
    repetitions.min,
    repetitions.max,
    "",
    true,
  );
  const holdPeak = numberIn(errors, "hold_peak_s", f.hold_peak_s || "0", holdS.min, holdS.max, "s");
  const holdRest = numberIn(errors, "hold_rest_s", f.hold_rest_s || "0", holdS.min, holdS.max, "s");
  if (!errors.period_s && !errors.hold_peak_s && !errors.hold_rest_s) {
    if (holdPeak + holdRest >= period) {
      errors.period_s = "must be longer than the two holds together";
    }
  }
  return result(errors, () => ({
    mode: "passive" as const,
    peak_rad: (peak as number) / DEG_PER_RAD,
    ...(own.length ? { finger_peaks_rad: ownPeaks } : {}),
    period_s: period,
    repetitions: reps,
    fingers: FINGERS.filter((x) => f.fingers.includes(x)),
    hold_peak_s: holdPeak,
    hold_rest_s: holdRest,
  }));
}

export interface ControllerForm {
  name: string;
  nodes: string;
  seed: string;
  /** "": the server's default (identify first, for a controller with a hand model). */
  hand_model?: "" | HandModelChoice;
}

export const HAND_MODEL_CHOICES = ["identify", "previous", "nominal"] as const;
export type HandModelChoice = (typeof HAND_MODEL_CHOICES)[number];
/** Controllers whose feed-forward uses the identified hand (pamcore.hand_model). */
export const HAND_MODEL_CONTROLLERS: readonly string[] = ["pamdash"];

export const CONTROLLER_NAMES = ["pamdash", "rbfnno", "rbfnn", "pid", "fuzzy-pid", "bpnn", "rbfnno-ff"] as const;
export type ControllerName = (typeof CONTROLLER_NAMES)[number];

export interface ControllerBody {
  name: ControllerName;
  nodes: number;
  seed: number;
  hand_model?: HandModelChoice;
}

export function checkController(f: ControllerForm): Checked<ControllerBody> {
  const errors: FieldErrors = {};
  if (!(CONTROLLER_NAMES as readonly string[]).includes(f.name)) {
    errors.name = "choose a controller";
  }
  const { nodes, seed } = LIMITS;
  const n = numberIn(errors, "nodes", f.nodes, nodes.min, nodes.max, "", true);
  const s = numberIn(errors, "seed", f.seed, seed.min, seed.max, "", true);
  const hand = f.hand_model && HAND_MODEL_CONTROLLERS.includes(f.name) ? { hand_model: f.hand_model } : {};
  return result(errors, () => ({ name: f.name as ControllerName, nodes: n, seed: s, ...hand }));
}

// -- bookings --------------------------------------------------------------------------

export interface SlotForm {
  date: string; // yyyy-mm-dd, local
  time: string; // hh:mm, local
  duration_min: string;
}

export interface Slot {
  starts_at: string; // ISO 8601 with the zone
  ends_at: string;
}

/** A local date and time → a Date, or null when either is not well formed. */
export function localDateTime(date: string, time: string): Date | null {
  const d = /^(\d{4})-(\d{2})-(\d{2})$/.exec(date.trim());
  const t = /^(\d{1,2}):(\d{2})$/.exec(time.trim());
  if (!d || !t) return null;
  const [y, mo, da] = [Number(d[1]), Number(d[2]), Number(d[3])];
  const [h, mi] = [Number(t[1]), Number(t[2])];
  if (mo < 1 || mo > 12 || da < 1 || da > 31 || h > 23 || mi > 59) return null;
  const out = new Date(y, mo - 1, da, h, mi, 0, 0);
  // 2026-02-31 rolls over to March: refuse it rather than book the wrong day.
  if (out.getFullYear() !== y || out.getMonth() !== mo - 1 || out.getDate() !== da) return null;
  return out;
}

/**
 * A typed local day (YYYY-MM-DD) and time (HH:MM, 24-hour) → a Date, or null with what is
 * wrong with each under its own field's key.
 */
export function checkedWhen(date: string, time: string, errors: FieldErrors, dateKey: string, timeKey: string): Date | null {
  const day = dayProblem(date);
  const clock = clockProblem(time);
  if (day) errors[dateKey] = day;
  if (clock) errors[timeKey] = clock;
  return day || clock ? null : localDateTime(date, time);
}

export function checkSlot(f: SlotForm): Checked<Slot> {
  const errors: FieldErrors = {};
  const start = checkedWhen(f.date, f.time, errors, "date", "time");
  const maxMin = LIMITS.bookingMaxS / 60;
  const minutes = numberIn(errors, "duration_min", f.duration_min, 1, maxMin, "minutes", true);
  return result(errors, () => {
    const s = start as Date;
    const e = new Date(s.getTime() + minutes * 60_000);
    return { starts_at: s.toISOString(), ends_at: e.toISOString() };
  });
}

export interface ActiveForm {
  target_deg: string;
  repetitions: string;
  movement_s: string;
  hold_s: string;
  fingers: Finger[];
  intent: "flex" | "emg";
  emg_name: string;
  emg_channels: string;
}

export const DEFAULT_ACTIVE: ActiveForm = {
  target_deg: "50",
  repetitions: "10",
  movement_s: "3",
  hold_s: "2",
  fingers: [...FINGERS],
  intent: "flex",
  emg_name: "",
  emg_channels: "1",
};

export interface ActiveBody {
  mode: "active";
  target_rad: number;
  repetitions: number;
  movement_s: number;
  hold_s: number;
  fingers: Finger[];
  intent: "flex" | "emg";
  emg?: { name: string; channels: number };
}

/** Active training's parameters, as the server checks them (docs/active.md). */
export function checkActive(f: ActiveForm, flexionRad: number[] | null): Checked<ActiveBody> {
  const errors: FieldErrors = {};
  if (f.fingers.length === 0) errors.fingers = "choose at least one finger";
  const target = checkPeak(errors, "target_deg", f.target_deg, peakLimit(f.fingers, flexionRad));
  const reps = numberIn(errors, "repetitions", f.repetitions, LIMITS.repetitions.min, LIMITS.repetitions.max, "", true);
  const movement = numberIn(errors, "movement_s", f.movement_s, 2, 10, "s");
  const hold = numberIn(errors, "hold_s", f.hold_s || "0", 0, 60, "s");
  const channels = f.intent === "emg" ? numberIn(errors, "emg_channels", f.emg_channels, 1, 16, "", true) : 1;
  if (f.intent === "emg" && !f.emg_name.trim()) errors.emg_name = "the EMG stream's LSL name";
  return result(errors, () => ({
    mode: "active" as const,
    target_rad: (target as number) / DEG_PER_RAD,
    repetitions: reps,
    movement_s: movement,
    hold_s: hold,
    fingers: FINGERS.filter((x) => f.fingers.includes(x)),
    intent: f.intent,
    ...(f.intent === "emg" ? { emg: { name: f.emg_name.trim(), channels } } : {}),
  }));
}
