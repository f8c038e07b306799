import type { VNode } from "preact";
import { describe, expect, it } from "vitest";
import { parseLiveMessage } from "../src/live/messages";
import { instructionShown, secondsLeft } from "../src/live/session";
import { PatientInstruction } from "../src/pages/console/PatientInstruction";

const five = [0.1, 0.2, 0.3, 0.4, 0.5];
const sample = {
  type: "sample", sequence: 1, t_s: 0.1, desired_rad: five, measured_rad: five, error_rad: five,
  pressure_a_kpa: five, pressure_b_kpa: five, command_a_kpa: five, command_b_kpa: five,
  safety_state: "ok", status: "running",
};

/** The text a rendered element tree shows (the component is plain elements, no hooks). */
function textOf(node: unknown): string {
  if (node === null || node === undefined || typeof node === "boolean") return "";
  if (typeof node === "string" || typeof node === "number") return String(node);
  if (Array.isArray(node)) return node.map(textOf).join("");
  return textOf((node as VNode<{ children?: unknown }>).props.children);
}

const shown = (instruction: Parameters<typeof PatientInstruction>[0]["instruction"]) =>
  textOf(PatientInstruction({ instruction }));

describe("the patient's instruction in the console", () => {
  it("reads the sample's instruction, and none where the sample has none", () => {
    const said = { test: "active_range", action: "flex", remaining_s: 3.21 };
    const m = parseLiveMessage(JSON.stringify({ ...sample, instruction: said }));
    expect(m?.type === "sample" && m.instruction).toEqual(said);
    const relaxed = parseLiveMessage(JSON.stringify({ ...sample, instruction: { test: "passive_range", action: null, remaining_s: null } }));
    expect(relaxed?.type === "sample" && relaxed.instruction).toEqual({ test: "passive_range", action: null, remaining_s: null });
    const none = parseLiveMessage(JSON.stringify({ ...sample, instruction: null }));
    expect(none?.type === "sample" && none.instruction).toBeNull();
    const old = parseLiveMessage(JSON.stringify(sample));
    expect(old?.type === "sample" && old.instruction).toBeNull();
    const bad = parseLiveMessage(JSON.stringify({ ...sample, instruction: { action: "flex" } }));
    expect(bad?.type === "sample" && bad.instruction).toBeNull();
  });

  it("says each part of the active test with the whole seconds left in it", () => {
    expect(shown({ test: "active_range", action: "flex", remaining_s: 2.4 })).toBe(
      "Active range of motionFlex your fingers as far as you can — 3 s",
    );
    expect(shown({ test: "active_range", action: "relax", remaining_s: 2.0 })).toContain("Relax — 2 s");
    expect(shown({ test: "active_range", action: "extend", remaining_s: 0.01 })).toContain(
      "Open your hand as far as you can — 1 s",
    );
  });

  it("names the test where the patient only stays relaxed, and shows nothing outside a measurement", () => {
    const passive = shown({ test: "passive_range", action: null, remaining_s: null });
    expect(passive).toBe("Passive range of motionStay relaxed: the glove moves your hand");
    expect(shown({ test: "resistance", action: null, remaining_s: null })).toContain("Resistance index");
    expect(PatientInstruction({ instruction: null })).toBeNull();
  });

  it("re-renders the console only when what it shows changes", () => {
    const at = (remaining_s: number) => instructionShown({ test: "active_range", action: "flex", remaining_s });
    expect(at(3.99)).toBe(at(3.01));
    expect(at(3.0)).not.toBe(at(3.01));
    expect(instructionShown({ test: "active_range", action: "relax", remaining_s: 3.5 })).not.toBe(at(3.5));
    expect(instructionShown(null)).toBe("");
    expect([4.0, 3.5, 0.2, 0].map(secondsLeft)).toEqual([4, 4, 1, 1]);
  });
});
