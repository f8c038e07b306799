import { describe, expect, it } from "vitest";
import schema from "../openapi.json";
import { FINGERS } from "../src/lib/fingers";
import {
  CONTROLLER_NAMES,
  LIMITS,
  checkAccount,
  checkCalibration,
  newPassword,
  checkController,
  checkLogin,
  checkPassive,
  checkPatient,
  checkRange,
  ROM_METHODS,
  checkSlot,
  localDateTime,
} from "../src/lib/validation";
import { parseDecimal, parseInteger } from "../src/lib/numbers";
import { DEFAULT_MIRROR, MIRROR_LIMITS, mirrorParameters, SOURCE_KINDS, TAKE_FORMATS } from "../src/components/mirror/form";

type Props = Record<string, Record<string, unknown>>;
const props = (name: string): Props =>
  (schema.components.schemas as unknown as Record<string, { properties: Props }>)[name]?.properties ?? {};

describe("the limits are the server's (openapi.json)", () => {
  it("patients", () => {
    const p = props("PatientCreate");
    expect(LIMITS.codePattern.source).toBe(p.code?.pattern);
    const items = p.finger_lengths_mm?.items as Record<string, number>;
    expect(LIMITS.fingerLengthMm).toEqual({ min: items.minimum, max: items.maximum });
    expect(LIMITS.notesMax).toBe(p.notes?.maxLength);
    expect(p.finger_lengths_mm?.minItems).toBe(FINGERS.length);
  });

  it("accounts", () => {
    const u = props("UserCreate");
    expect(LIMITS.usernamePattern.source).toBe(u.username?.pattern);
    expect(LIMITS.fullNameMax).toBe(u.full_name?.maxLength);
    expect(LIMITS.passwordMin).toBe(u.password?.minLength);
    expect(newPassword().length).toBeGreaterThanOrEqual(LIMITS.passwordMin);
    expect(newPassword()).not.toBe(newPassword());
    expect(checkAccount({ username: "Bad Name", full_name: " ", role: "therapist" })).toEqual({
      ok: false,
      errors: expect.objectContaining({ username: expect.any(String), full_name: expect.any(String) }),
    });
    expect(checkAccount({ username: " t.lind ", full_name: " Tove ", role: "admin" })).toEqual({
      ok: true,
      value: { username: "t.lind", full_name: "Tove", role: "admin" },
    });
  });

  it("range of motion", () => {
    const r = props("RangeOfMotionIn");
    const flex = r.flexion_rad?.items as Record<string, number>;
    const ext = r.extension_rad?.items as Record<string, number>;
    expect(LIMITS.flexionRad).toEqual({ min: flex.minimum, max: flex.maximum });
    expect(LIMITS.extensionRad).toEqual({ min: ext.minimum, max: ext.maximum });
  });

  it("passive sessions and controllers", () => {
    const p = props("PassiveParameters");
    expect(LIMITS.peakRad).toEqual({ exclusiveMin: p.peak_rad?.exclusiveMinimum, max: p.peak_rad?.maximum });
    expect(LIMITS.periodS).toEqual({ min: p.period_s?.minimum, max: p.period_s?.maximum });
    expect(LIMITS.repetitions).toEqual({ min: p.repetitions?.minimum, max: p.repetitions?.maximum });
    expect(LIMITS.holdS).toEqual({ min: p.hold_peak_s?.minimum, max: p.hold_peak_s?.maximum });
    expect((p.fingers?.items as { enum: string[] }).enum).toEqual([...FINGERS]);
    const c = props("ControllerSettings");
    expect(c.name?.enum).toEqual([...CONTROLLER_NAMES]);
    expect(LIMITS.nodes).toEqual({ min: c.nodes?.minimum, max: c.nodes?.maximum });
    expect(LIMITS.seed).toEqual({ min: c.seed?.minimum, max: c.seed?.maximum });
  });
});

describe("numbers people type", () => {
  it("accepts decimals with a point or a comma", () => {
    expect(parseDecimal("12.5")).toBe(12.5);
    expect(parseDecimal(" 12,5 ")).toBe(12.5);
    expect(parseDecimal("-3")).toBe(-3);
    expect(parseDecimal(".5")).toBe(0.5);
  });
  it("refuses the rest", () => {
    for (const t of ["", " ", "12abc", "1.2.3", "Infinity", "NaN", "0x10", "1e999", "<b>1</b>"]) {
      expect(parseDecimal(t)).toBeNull();
    }
    expect(parseInteger("10")).toBe(10);
    expect(parseInteger("10.5")).toBeNull();
    expect(parseInteger("99999999999999999999")).toBeNull();
  });
});

const patient = { code: "P-0042", affected_side: "right", finger_lengths_mm: ["60", "75", "80", "75", "60"], notes: "" };

describe("patient form", () => {
  it("builds the request body", () => {
    const r = checkPatient(patient);
    expect(r.ok && r.value).toEqual({
      code: "P-0042",
      affected_side: "right",
      finger_lengths_mm: [60, 75, 80, 75, 60],
      notes: "",
    });
  });
  it("names every bad field", () => {
    const r = checkPatient({ code: "x", affected_side: "", finger_lengths_mm: ["10", "", "abc", "75", "151"], notes: "n".repeat(2001) });
    expect(r.ok).toBe(false);
    if (r.ok) return;
    expect(Object.keys(r.errors).sort()).toEqual(
      ["affected_side", "code", "finger_lengths_mm.0", "finger_lengths_mm.1", "finger_lengths_mm.2", "finger_lengths_mm.4", "notes"].sort(),
    );
  });
  it("refuses markup as a code (and never renders it: Preact escapes text)", () => {
    expect(checkPatient({ ...patient, code: "<img src=x onerror=alert(1)>" }).ok).toBe(false);
  });
});

describe("passive parameters", () => {
  const form = { peak_deg: "45", period_s: "10", repetitions: "5", fingers: [...FINGERS], hold_peak_s: "0", hold_rest_s: "0" };
  const flexion = [1.55, 2.06, 2.1, 2.08, 1.6]; // rad

  it("converts the peak to rad", () => {
    const r = checkPassive(form, flexion);
    expect(r.ok).toBe(true);
    if (r.ok) {
      expect(r.value.peak_rad).toBeCloseTo(Math.PI / 4, 12);
      expect(r.value.mode).toBe("passive");
      expect(r.value.fingers).toEqual([...FINGERS]);
    }
  });
  it("limits the peak to the chosen fingers' measured flexion", () => {
    const r = checkPassive({ ...form, peak_deg: "100" }, flexion);
    expect(!r.ok && r.errors.peak_deg).toMatch(/at most 88\.8° \(the thumb's measured flexion\)/);
    // Without the thumb and the little finger, 100° is within range.
    expect(checkPassive({ ...form, peak_deg: "100", fingers: ["index", "middle", "ring"] }, flexion).ok).toBe(true);
  });
  it("never sends a peak above the limit it shows", () => {
    const r = checkPassive({ ...form, peak_deg: "88.8" }, flexion);
    expect(r.ok && r.value.peak_rad <= 1.55).toBe(true);
  });
  it("checks the rest", () => {
    const r = checkPassive({ ...form, peak_deg: "0", period_s: "3", repetitions: "1.5", fingers: [] }, null);
    expect(r.ok).toBe(false);
    if (!r.ok) expect(Object.keys(r.errors).sort()).toEqual(["fingers", "peak_deg", "period_s", "repetitions"]);
    const holds = checkPassive({ ...form, period_s: "10", hold_peak_s: "5", hold_rest_s: "5" }, null);
    expect(!holds.ok && holds.errors.period_s).toMatch(/longer than the two holds/);
  });
  it("gives each finger its own peak, limited by that finger alone", () => {
    // The thumb's and little finger's own lower peaks let the others go past their ranges.
    const own = checkPassive({ ...form, peak_deg: "100", finger_peaks_deg: { little: "90", thumb: "60", ring: "" } }, flexion);
    expect(own.ok).toBe(true);
    if (own.ok) {
      expect(own.value.peak_rad).toBeCloseTo(100 / (180 / Math.PI), 12);
      expect(Object.keys(own.value.finger_peaks_rad ?? {})).toEqual(["thumb", "little"]); // empty: the common peak
      expect(own.value.finger_peaks_rad?.thumb).toBeCloseTo(60 / (180 / Math.PI), 12);
    }
    const common = checkPassive({ ...form, peak_deg: "100", finger_peaks_deg: { thumb: "60" } }, flexion);
    expect(!common.ok && common.errors.peak_deg).toMatch(/at most 91\.6° \(the little's measured flexion\)/);
    const little = checkPassive({ ...form, peak_deg: "80", finger_peaks_deg: { ring: "120" } }, flexion);
    expect(!little.ok && little.errors.peak_ring).toMatch(/at most 119\.1° \(the ring's measured flexion\)/);
    const bad = checkPassive({ ...form, finger_peaks_deg: { index: "0", middle: "x" } }, flexion);
    expect(!bad.ok && [bad.errors.peak_index, bad.errors.peak_middle]).toEqual(["must be above 0°", "enter a number"]);
    // A finger not moved keeps no peak of its own: nothing is sent for it.
    const unmoved = checkPassive({ ...form, fingers: ["index"], finger_peaks_deg: { thumb: "30" } }, flexion);
    expect(unmoved.ok && unmoved.value.finger_peaks_rad).toBe(undefined);
  });
  it("keeps the fingers in the API's order", () => {
    const r = checkPassive({ ...form, fingers: ["ring", "thumb"] }, null);
    expect(r.ok && r.value.fingers).toEqual(["thumb", "ring"]);
  });
});

describe("the other forms", () => {
  it("login", () => {
    expect(checkLogin({ username: "", password: "" }).ok).toBe(false);
    const r = checkLogin({ username: " demo.therapist ", password: "x" });
    expect(r.ok && r.value.username).toBe("demo.therapist");
  });
  it("controller", () => {
    expect(checkController({ name: "rbfnno", nodes: "10", seed: "0" }).ok).toBe(true);
    const r = checkController({ name: "magic", nodes: "1", seed: "-1" });
    expect(!r.ok && Object.keys(r.errors).sort()).toEqual(["name", "nodes", "seed"]);
  });
  it("mirror: the sources and take formats are the server's", () => {
    const source = props("MirrorParameters").source as { discriminator: { mapping: Record<string, string> } };
    expect([...SOURCE_KINDS].sort()).toEqual(Object.keys(source.discriminator.mapping).sort());
    const form = (schema.paths["/api/v1/patients/{patient_id}/takes"].post.requestBody.content as Record<string, { schema: { $ref: string } }>)[
      "multipart/form-data"
    ];
    const upload = props(form?.schema.$ref.split("/").pop() ?? "").format as { anyOf: { enum?: string[] }[] };
    const formats = upload.anyOf.flatMap((a) => a.enum ?? []);
    expect(TAKE_FORMATS.map((f) => f.value).filter(Boolean).sort()).toEqual([...formats].sort());
  });
  it("mirror parameters, checked before sending", () => {
    const take = mirrorParameters({ ...DEFAULT_MIRROR, kind: "take", takeId: "7" });
    expect(take.ok && take.value).toEqual({ mode: "mirror", source: { kind: "take", take_id: 7 }, cutoff_hz: 4 });
    expect(mirrorParameters({ ...DEFAULT_MIRROR, kind: "take", takeId: "" }).ok).toBe(false);
    const lsl = mirrorParameters({ ...DEFAULT_MIRROR, kind: "lsl", lslName: "HealthyHand", duration_s: "60" });
    expect(lsl.ok && lsl.value).toEqual({ mode: "mirror", source: { kind: "lsl", name: "HealthyHand" }, duration_s: 60, cutoff_hz: 4 });
    expect(mirrorParameters({ ...DEFAULT_MIRROR, kind: "glove", stationId: "x" }).ok).toBe(false);
    const late = mirrorParameters({ ...DEFAULT_MIRROR, kind: "glove", stationId: "2", duration_s: "4000" });
    expect(!late.ok && Object.keys(late.errors)).toEqual(["duration_s"]);
  });
  it("mirror settings: smoothing and the healthy hand's flexion, within the server's limits", () => {
    const m = props("MirrorParameters");
    expect(MIRROR_LIMITS.cutoffHz).toEqual({ min: m.cutoff_hz?.minimum, max: m.cutoff_hz?.maximum });
    const live = { ...DEFAULT_MIRROR, kind: "lsl" as const, lslName: "HealthyHand", cutoff_hz: "2", healthy_flexion_deg: "90" };
    const ok = mirrorParameters(live);
    expect(ok.ok && ok.value.cutoff_hz).toBe(2);
    expect(ok.ok && (ok.value.healthy_flexion_rad as number[])[4]).toBeCloseTo(Math.PI / 2, 12);
    const bad = mirrorParameters({ ...live, cutoff_hz: "20", healthy_flexion_deg: "250" });
    expect(!bad.ok && Object.keys(bad.errors).sort()).toEqual(["cutoff_hz", "healthy_flexion_deg"]);
    const take = mirrorParameters({ ...live, kind: "take", takeId: "3" });
    expect(take.ok && "healthy_flexion_rad" in take.value).toBe(false); // a take has its own range
  });
  it("range of motion in degrees → rad, with its method and time", () => {
    const when = { method: "goniometer, passive" as const, date: "2026-12-16", time: "09:30" };
    const now = new Date(2026, 11, 17, 12, 0);
    const r = checkRange({ flexion_deg: ["90", "100", "100", "100", "90"], extension_deg: ["0", "0", "0", "0", "10"], ...when }, now);
    expect(r.ok).toBe(true);
    if (r.ok) {
      expect(r.value.flexion_rad[0]).toBeCloseTo(Math.PI / 2, 12);
      expect(r.value.extension_rad[4]).toBeCloseTo(10 / 57.29577951308232, 12);
      expect(r.value.source).toBe("goniometer, passive");
      expect(new Date(r.value.measured_at).getTime()).toBe(new Date(2026, 11, 16, 9, 30).getTime());
    }
    const bad = checkRange({ flexion_deg: ["150", "", "1", "1", "1"], extension_deg: ["60", "0", "0", "0", "0"], ...when, date: "2026-12-18" }, now);
    expect(!bad.ok && Object.keys(bad.errors).sort()).toEqual(["extension_rad.0", "flexion_rad.0", "flexion_rad.1", "measured_at"]);
  });
  it("range-of-motion methods are the server's", () => {
    const source = props("RangeOfMotionIn").source as { enum?: string[] };
    expect([...ROM_METHODS, "manual"].sort()).toEqual([...(source.enum ?? [])].sort());
  });
  it("two-point calibration", () => {
    const r = checkCalibration({
      raw_straight: ["1000", "1000", "1000", "1000", "1000"],
      raw_bent: ["2000", "2000", "2000", "2000", "2000"],
      bent_deg: ["90", "90", "90", "90", "90"],
    });
    expect(r.ok).toBe(true);
    if (r.ok) {
      const [a, b] = r.value.fingers[0]?.coefficients ?? [];
      expect((a as number) + (b as number) * 1000).toBeCloseTo(0, 12);
      expect((a as number) + (b as number) * 2000).toBeCloseTo(Math.PI / 2, 12);
    }
    const same = checkCalibration({ raw_straight: ["5", "1", "1", "1", "1"], raw_bent: ["5", "2", "2", "2", "2"], bent_deg: ["90", "90", "90", "90", "90"] });
    expect(!same.ok && same.errors["raw_bent.0"]).toMatch(/differ/);
  });
  it("booking slots", () => {
    const r = checkSlot({ date: "2026-12-15", time: "09:30", duration_min: "30" });
    expect(r.ok).toBe(true);
    if (r.ok) {
      expect(new Date(r.value.ends_at).getTime() - new Date(r.value.starts_at).getTime()).toBe(30 * 60_000);
      expect(new Date(r.value.starts_at).getHours()).toBe(9);
    }
    expect(localDateTime("2026-02-31", "10:00")).toBeNull();
    expect(checkSlot({ date: "2026-12-15", time: "25:00", duration_min: "30" }).ok).toBe(false);
    const long = checkSlot({ date: "2026-12-15", time: "09:00", duration_min: "241" });
    expect(!long.ok && long.errors.duration_min).toMatch(/between 1 and 240/);
  });
});
