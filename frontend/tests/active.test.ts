import { describe, expect, it } from "vitest";
import schema from "../openapi.json";
import { CUE, scaleTopDeg } from "../src/components/ActiveFeedback";
import { parseLiveMessage } from "../src/live/messages";
import { meanAssistance, repetitionsFromRows } from "../src/live/session";
import { DEFAULT_ACTIVE, checkActive } from "../src/lib/validation";

type Props = Record<string, Record<string, unknown>>;
const props = (name: string): Props =>
  (schema.components.schemas as unknown as Record<string, { properties: Props }>)[name]?.properties ?? {};

const five = [0.1, 0.2, 0.3, 0.4, 0.5];
const sample = {
  type: "sample", sequence: 1, t_s: 0.1, desired_rad: five, measured_rad: five, error_rad: five,
  pressure_a_kpa: five, pressure_b_kpa: five, command_a_kpa: five, command_b_kpa: five,
  safety_state: "ok", status: "running",
};

describe("active training", () => {
  it("reads an active sample's training state, and drops a malformed one whole", () => {
    const active = { phase: "moving", repetitions: 2, successes: 1, level: five, target_rad: five, emg_ratio: 3.5 };
    const m = parseLiveMessage(JSON.stringify({ ...sample, active, assistance: five }));
    expect(m?.type === "sample" && m.active).toEqual(active);
    expect(parseLiveMessage(JSON.stringify({ ...sample, active: { ...active, level: [1, 2] } }))).toBeNull();
    const passive = parseLiveMessage(JSON.stringify(sample));
    expect(passive?.type === "sample" && passive.active).toBeUndefined();
  });

  it("reads repetitions from the stream and from the API alike", () => {
    const m = parseLiveMessage(JSON.stringify({
      type: "repetition", repetition: 3, assistance: [0.5, 0.7, null, null, null],
      success: [true, false, true, true, true], initiated_by: "patient",
    }));
    expect(m?.type).toBe("repetition");
    if (m?.type === "repetition") expect(meanAssistance(m)).toBeCloseTo(0.6);
    const rows = [
      { repetition: 2, finger: "index", assistance: 0.9, success: true, initiated_by: "glove" },
      { repetition: 1, finger: "index", assistance: 1.0, success: false, initiated_by: "glove" },
      { repetition: 1, finger: "thumb", assistance: 0.8, success: true, initiated_by: "glove" },
    ];
    const reps = repetitionsFromRows(rows);
    expect(reps.map((r) => r.repetition)).toEqual([1, 2]);
    expect(reps[0]?.assistance).toEqual([0.8, 1.0, null, null, null]);
    expect(reps[0]?.success[1]).toBe(false);
  });

  it("checks the parameters as the server does, and names what is wrong", () => {
    const p = props("ActiveParameters");
    expect(p.movement_s?.minimum).toBe(2);
    expect(p.movement_s?.maximum).toBe(10);
    const ok = checkActive({ ...DEFAULT_ACTIVE, target_deg: "57.2958" }, [1.5, 1.5, 1.5, 1.5, 1.5]);
    expect(ok.ok && ok.value.target_rad).toBeCloseTo(1.0, 4);
    expect(ok.ok && ok.value.emg).toBeUndefined();
    const bad = checkActive({ ...DEFAULT_ACTIVE, target_deg: "100", movement_s: "1", intent: "emg" }, [1.5, 1.5, 1.5, 1.5, 1.5]);
    expect(bad.ok).toBe(false);
    if (!bad.ok) expect(Object.keys(bad.errors).sort()).toEqual(["emg_name", "movement_s", "target_deg"]);
    const emg = checkActive({ ...DEFAULT_ACTIVE, intent: "emg", emg_name: " FlexorEMG " }, null);
    expect(emg.ok && emg.value.emg).toEqual({ name: "FlexorEMG", channels: 1 });
  });

  it("cues every phase and scales the bars past the target", () => {
    for (const phase of ["baseline", "waiting", "moving", "holding", "releasing", "done"]) expect(CUE[phase]).toBeTruthy();
    expect(scaleTopDeg([1.0, 1.0, 0, 0, null])).toBe(80); // 57.3° × 1.25, to the next 10°
  });
});
