/**
 * The clinical scales a therapist enters (docs/assessments.md, "Clinical scales"): their
 * items and ranges as the server has them (backend/scales; tests/scales.test.ts checks
 * them against openapi.json), the forms' checks before sending, and the trends.
 */
import type { components } from "../api/schema";
import { FINGERS, type Finger } from "./fingers";
import { parseInteger } from "./numbers";
import { ascendingSeconds, parseIso } from "./time";
import { type Checked, checkedWhen, type FieldErrors } from "./validation";

type S = components["schemas"];
export type FuglMeyerBody = S["FuglMeyerIn"];
export type AratBody = S["AratIn"];
export type BoxAndBlockBody = S["BoxAndBlockIn"];
export type AshworthBody = S["AshworthIn"];
export type ScaleEntry = S["FuglMeyerOut"] | S["AratOut"] | S["BoxAndBlockOut"] | S["AshworthOut"];
export type ScaleName = ScaleEntry["scale"];

export const SCALE_TITLE: Record<ScaleName, string> = {
  "fugl-meyer": "Fugl-Meyer, wrist and hand",
  arat: "Action Research Arm Test",
  "box-and-block": "Box and Block Test",
  "modified-ashworth": "Modified Ashworth, finger flexors",
};
export const SCALE_NAMES = Object.keys(SCALE_TITLE) as ScaleName[];

/** The Fugl-Meyer items of each part, in the server's order, with their short labels. */
export const FUGL_MEYER_ITEMS = {
  wrist: [
    ["stability_elbow_90", "Wrist stability, elbow at 90°"],
    ["flexion_extension_elbow_90", "Wrist flexion and extension, elbow at 90°"],
    ["stability_elbow_0", "Wrist stability, elbow straight"],
    ["flexion_extension_elbow_0", "Wrist flexion and extension, elbow straight"],
    ["circumduction", "Wrist circumduction"],
  ],
  hand: [
    ["mass_flexion", "Fingers flex together"],
    ["mass_extension", "Fingers extend together"],
    ["hook_grasp", "Hook grasp"],
    ["thumb_adduction", "Thumb adduction grasp"],
    ["pincer_grasp", "Pincer grasp"],
    ["cylinder_grasp", "Cylinder grasp"],
    ["spherical_grasp", "Spherical grasp"],
  ],
} as const satisfies Record<"wrist" | "hand", readonly (readonly [string, string])[]>;
export type FuglMeyerPart = keyof typeof FUGL_MEYER_ITEMS;
export const FUGL_MEYER_MAX = { wrist: 10, hand: 14, total: 24 } as const;

export const SCALE_LIMITS = { aratMax: 57, blocksMax: 150, notesMax: 500 } as const;

/** Modified Ashworth grades, in order (ranks: 1+ lies between 1 and 2). */
export const MAS_GRADES = ["0", "1", "1+", "2", "3", "4"] as const;
export type MasGrade = (typeof MAS_GRADES)[number];

// -- the forms' checks -----------------------------------------------------------------

export interface EnteredForm {
  /** When the patient was assessed: local date and time, as typed. */
  date: string;
  time: string;
  notes: string;
}

/** Choices a form holds: "" until one is made. */
export type FuglMeyerForm = EnteredForm & { scores: Record<string, "" | "0" | "1" | "2"> };
export type AratForm = EnteredForm & { total: string };
export type BoxAndBlockForm = EnteredForm & { affected: string; unaffected: string };
export type AshworthForm = EnteredForm & { grades: Record<Finger, "" | MasGrade> };

function entered(f: EnteredForm, errors: FieldErrors, now: Date): { assessed_at: string; notes?: string } {
  const at = checkedWhen(f.date, f.time, errors, "assessed_at", "assessed_time");
  // The server allows a few minutes for the clocks of a tablet and the server.
  if (at && at.getTime() > now.getTime() + 5 * 60_000) errors.assessed_at = "is in the future";
  const notes = f.notes.trim().replace(/\s+/g, " ");
  if (notes.length > SCALE_LIMITS.notesMax) errors.notes = `at most ${SCALE_LIMITS.notesMax} characters`;
  return { assessed_at: (at ?? now).toISOString(), ...(notes ? { notes } : {}) };
}

function whole(errors: FieldErrors, field: string, text: string, max: number, unit: string): number {
  const x = parseInteger(text);
  if (x === null) errors[field] = `enter a whole number from 0 to ${max} ${unit}`;
  else if (x < 0 || x > max) errors[field] = `must be a whole number from 0 to ${max} ${unit}`;
  return x ?? Number.NaN;
}

function done<T>(errors: FieldErrors, value: T): Checked<T> {
  return Object.keys(errors).length > 0 ? { ok: false, errors } : { ok: true, value };
}

export function checkFuglMeyer(f: FuglMeyerForm, now: Date = new Date()): Checked<FuglMeyerBody> {
  const errors: FieldErrors = {};
  const base = entered(f, errors, now);
  const part = (name: FuglMeyerPart) =>
    Object.fromEntries(
      FUGL_MEYER_ITEMS[name].map(([key]) => {
        const v = f.scores[`${name}.${key}`] ?? "";
        if (v === "") errors[`${name}.${key}`] = "score it 0, 1 or 2";
        return [key, Number(v)];
      }),
    );
  const wrist = part("wrist") as FuglMeyerBody["wrist"];
  const hand = part("hand") as FuglMeyerBody["hand"];
  return done(errors, { ...base, wrist, hand });
}

export function checkArat(f: AratForm, now: Date = new Date()): Checked<AratBody> {
  const errors: FieldErrors = {};
  const base = entered(f, errors, now);
  const total = whole(errors, "total", f.total, SCALE_LIMITS.aratMax, "points");
  return done(errors, { ...base, total });
}

export function checkBoxAndBlock(f: BoxAndBlockForm, now: Date = new Date()): Checked<BoxAndBlockBody> {
  const errors: FieldErrors = {};
  const base = entered(f, errors, now);
  const affected_blocks = whole(errors, "affected_blocks", f.affected, SCALE_LIMITS.blocksMax, "blocks");
  const unaffected_blocks = whole(errors, "unaffected_blocks", f.unaffected, SCALE_LIMITS.blocksMax, "blocks");
  return done(errors, { ...base, affected_blocks, unaffected_blocks });
}

export function checkAshworth(f: AshworthForm, now: Date = new Date()): Checked<AshworthBody> {
  const errors: FieldErrors = {};
  const base = entered(f, errors, now);
  const fingers = Object.fromEntries(FINGERS.map((x) => [x, f.grades[x] || null])) as AshworthBody["fingers"];
  if (FINGERS.every((x) => !f.grades[x])) errors.fingers = "grade at least one finger";
  return done(errors, { ...base, fingers });
}

// -- trends ----------------------------------------------------------------------------

/** A scale's entries as chart lines: x in s since 1970 (strictly ascending, as uPlot
 * wants), a line per label. Modified Ashworth grades are their rank 0–5. */
export function scaleTrend(entries: ScaleEntry[], scale: ScaleName): { t: number[]; lines: Record<string, (number | null)[]> } {
  const own = entries
    .filter((e) => e.scale === scale)
    .sort((a, b) => (parseIso(a.assessed_at)?.getTime() ?? 0) - (parseIso(b.assessed_at)?.getTime() ?? 0));
  const t = ascendingSeconds(own.map((e) => e.assessed_at));
  const lines: Record<string, (number | null)[]> = {};
  const push = (label: string, v: number | null) => (lines[label] ??= []).push(v);
  for (const e of own) {
    if (e.scale === "fugl-meyer") {
      push("wrist", e.wrist_total);
      push("hand", e.hand_total);
      push("total", e.total);
    } else if (e.scale === "arat") {
      push("total", e.total);
    } else if (e.scale === "box-and-block") {
      push("affected hand", e.affected_blocks);
      push("other hand", e.unaffected_blocks);
    } else {
      for (const finger of FINGERS) {
        const g = e.fingers[finger];
        push(finger, g === null || g === undefined ? null : MAS_GRADES.indexOf(g));
      }
    }
  }
  return { t, lines };
}

/** The headline number of an entry: what its trend sentence compares. */
export function headline(e: ScaleEntry): string {
  if (e.scale === "fugl-meyer") return `${e.total} of ${FUGL_MEYER_MAX.total}`;
  if (e.scale === "arat") return `${e.total} of ${SCALE_LIMITS.aratMax}`;
  if (e.scale === "box-and-block") return `${e.affected_blocks} blocks (other hand ${e.unaffected_blocks})`;
  return FINGERS.map((f) => `${f} ${e.fingers[f] ?? "–"}`).join(", ");
}
