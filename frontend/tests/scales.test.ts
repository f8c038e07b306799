import { describe, expect, it } from "vitest";
import schema from "../openapi.json";
import { FINGERS } from "../src/lib/fingers";
import {
  checkArat,
  checkAshworth,
  checkBoxAndBlock,
  checkFuglMeyer,
  FUGL_MEYER_ITEMS,
  FUGL_MEYER_MAX,
  MAS_GRADES,
  SCALE_LIMITS,
  SCALE_NAMES,
  type ScaleEntry,
  scaleTrend,
} from "../src/lib/scales";

type Schema = { properties: Record<string, Record<string, unknown>>; required?: string[] };
const model = (name: string): Schema => (schema.components.schemas as unknown as Record<string, Schema>)[name] as Schema;
const when = { date: "2026-11-02", time: "09:30", notes: "" };
const now = new Date(2026, 11, 1, 12, 0);

describe("the scales are the server's (openapi.json)", () => {
  it("Fugl-Meyer items and their labels", () => {
    for (const [part, name] of [["wrist", "FuglMeyerWrist"], ["hand", "FuglMeyerHand"]] as const) {
      const m = model(name);
      const keys = FUGL_MEYER_ITEMS[part].map(([k]) => k);
      expect(new Set(keys)).toEqual(new Set(Object.keys(m.properties)));
      expect(new Set(m.required)).toEqual(new Set(keys));
      for (const [key, label] of FUGL_MEYER_ITEMS[part]) {
        expect(String(m.properties[key]?.description)).toMatch(new RegExp(`^${label}: `));
        expect(m.properties[key]?.enum).toEqual([0, 1, 2]);
      }
      expect(FUGL_MEYER_MAX[part]).toBe(2 * keys.length);
    }
  });

  it("ranges, grades and routes", () => {
    expect(model("AratIn").properties.total?.maximum).toBe(SCALE_LIMITS.aratMax);
    expect(model("BoxAndBlockIn").properties.affected_blocks?.maximum).toBe(SCALE_LIMITS.blocksMax);
    const thumb = model("AshworthFingers").properties.thumb as { anyOf: { enum?: string[] }[] };
    expect(thumb.anyOf[0]?.enum).toEqual([...MAS_GRADES]);
    expect(new Set(Object.keys(model("AshworthFingers").properties))).toEqual(new Set(FINGERS));
    for (const s of SCALE_NAMES) expect(Object.keys(schema.paths)).toContain(`/api/v1/patients/{patient_id}/scales/${s}`);
  });
});

describe("the forms check before sending", () => {
  it("every Fugl-Meyer item must be scored", () => {
    const scores: Record<string, "" | "0" | "1" | "2"> = {};
    for (const [k] of FUGL_MEYER_ITEMS.wrist) scores[`wrist.${k}`] = "2";
    const r = checkFuglMeyer({ ...when, scores }, now);
    expect(r.ok).toBe(false);
    if (!r.ok) expect(Object.keys(r.errors)).toEqual(FUGL_MEYER_ITEMS.hand.map(([k]) => `hand.${k}`));
    for (const [k] of FUGL_MEYER_ITEMS.hand) scores[`hand.${k}`] = "1";
    const ok = checkFuglMeyer({ ...when, scores }, now);
    expect(ok.ok && ok.value.hand.pincer_grasp).toBe(1);
    expect(ok.ok && ok.value.wrist.circumduction).toBe(2);
  });

  it("ARAT, Box and Block and the Ashworth grades", () => {
    expect(checkArat({ ...when, total: "58" }, now)).toEqual({ ok: false, errors: { total: "must be a whole number from 0 to 57 points" } });
    expect(checkArat({ ...when, total: "30.5" }, now).ok).toBe(false);
    expect(checkArat({ ...when, total: "57", notes: "  tired  today " }, now)).toEqual({
      ok: true,
      value: { total: 57, notes: "tired today", assessed_at: new Date(2026, 10, 2, 9, 30).toISOString() },
    });
    const bbt = checkBoxAndBlock({ ...when, affected: "-1", unaffected: "151" }, now);
    expect(bbt.ok ? [] : Object.keys(bbt.errors)).toEqual(["affected_blocks", "unaffected_blocks"]);
    const none = { thumb: "", index: "", middle: "", ring: "", little: "" } as const;
    expect(checkAshworth({ ...when, grades: { ...none } }, now).ok).toBe(false);
    const graded = checkAshworth({ ...when, grades: { ...none, thumb: "1+" } }, now);
    expect(graded.ok && graded.value.fingers).toEqual({ thumb: "1+", index: null, middle: null, ring: null, little: null });
    expect(checkArat({ ...when, date: "2026-12-24", total: "3" }, now)).toEqual({ ok: false, errors: { assessed_at: "is in the future" } });
  });
});

describe("trends", () => {
  it("Ashworth grades become ranks, entries go oldest first", () => {
    const base = { patient_id: 1, notes: null, entered_by: "T", entered_at: "2026-11-10T00:00:00Z" };
    const entries: ScaleEntry[] = [
      { ...base, id: 2, scale: "modified-ashworth", assessed_at: "2026-11-09T10:00:00Z", fingers: { thumb: "1", index: null, middle: "3", ring: "0", little: "4" } },
      { ...base, id: 1, scale: "modified-ashworth", assessed_at: "2026-11-02T10:00:00Z", fingers: { thumb: "1+", index: "2", middle: "3", ring: "0", little: "4" } },
      { ...base, id: 3, scale: "arat", assessed_at: "2026-11-03T10:00:00Z", total: 20 },
    ];
    const d = scaleTrend(entries, "modified-ashworth");
    expect(d.t).toEqual([Date.parse("2026-11-02T10:00:00Z") / 1000, Date.parse("2026-11-09T10:00:00Z") / 1000]);
    expect(d.lines.thumb).toEqual([2, 1]);
    expect(d.lines.index).toEqual([3, null]);
    expect(d.lines.little).toEqual([5, 5]);
    expect(scaleTrend(entries, "arat").lines.total).toEqual([20]);
  });
});
