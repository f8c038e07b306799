import { describe, expect, it } from "vitest";
import { DEG_PER_RAD, degToRad, degreesInText, floorDeg, formatDeg, formatNumber, radToDeg } from "../src/lib/units";

describe("degree conversion", () => {
  it("converts both ways", () => {
    expect(radToDeg(Math.PI)).toBeCloseTo(180, 12);
    expect(degToRad(90)).toBeCloseTo(Math.PI / 2, 12);
    expect(radToDeg(degToRad(37.5))).toBeCloseTo(37.5, 12);
    expect(DEG_PER_RAD).toBeCloseTo(57.29577951308232, 12);
  });

  it("keeps a missing reading missing", () => {
    expect(radToDeg(null)).toBeNull();
    expect(radToDeg(undefined)).toBeNull();
    expect(radToDeg(Number.NaN)).toBeNull();
    expect(degToRad(Number.POSITIVE_INFINITY)).toBeNull();
    expect(formatDeg(null)).toBe("—");
  });

  it("formats degrees as clinicians read them", () => {
    expect(formatDeg(1)).toBe("57.3°");
    expect(formatDeg(0.123456, 2)).toBe("7.07°");
    expect(formatDeg(-0.0001)).toBe("0.0°"); // never "-0.0°"
    expect(formatNumber(12.345, 1, "kPa")).toBe("12.3 kPa");
    expect(formatNumber(-0.04, 1, "kPa")).toBe("0.0 kPa");
  });

  it("rounds limits down, so a limit shown is never above the real one", () => {
    expect(floorDeg(1.0)).toBe(57.2);
    expect(floorDeg(Math.PI / 2)).toBe(90);
    expect(floorDeg(2.5)).toBe(143.2);
    expect(floorDeg(1.0) / DEG_PER_RAD).toBeLessThanOrEqual(1.0);
  });
});

describe("the server's sentences in degrees", () => {
  it("turns every angle in rad into degrees with one decimal, and nothing else", () => {
    expect(degreesInText("ring: 1.554 rad is beyond the range plus margin")).toBe(
      "ring: 89.0° is beyond the range plus margin",
    );
    expect(degreesInText("1.200 rad is beyond the thumb's measured flexion range of 0.800 rad")).toBe(
      "68.8° is beyond the thumb's measured flexion range of 45.8°",
    );
    // The server's own degrees beside its radians are not shown twice.
    expect(degreesInText("ring: 1.200 rad (68.8°) is beyond the ring's range of 0.800 rad (45.8°)")).toBe(
      "ring: 68.8° is beyond the ring's range of 45.8°",
    );
    expect(degreesInText("extension -0.2rad; radial 3 kPa")).toBe("extension -11.5°; radial 3 kPa");
    expect(degreesInText("no reading for 2 s")).toBe("no reading for 2 s");
  });
});
