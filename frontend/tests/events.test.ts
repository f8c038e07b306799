import { describe, expect, it } from "vitest";
import { coalesce, type EventRow } from "../src/components/Events";

const row = (at: string, message: string, latched = false): EventRow => ({
  at,
  alarm: "angle_soft_limit",
  priority: "low",
  message,
  finger: "index",
  latched,
});

describe("safety events", () => {
  it("merge consecutive repeats into one run with a count and a span, and no others", () => {
    const edge = "index: at the flexion edge of its range (85.0°), holding";
    const runs = coalesce([
      row("2026-12-17T10:00:00Z", edge),
      row("2026-12-17T10:00:02Z", edge),
      row("2026-12-17T10:01:10Z", edge),
      row("2026-12-17T10:01:11Z", "index: at the extension edge of its range (-11.5°), holding"),
      row("2026-12-17T10:01:12Z", edge),
      row("2026-12-17T10:01:13Z", edge, true),
    ]);
    expect(runs.map((r) => r.count)).toEqual([3, 1, 1, 1]);
    expect(runs[0]?.first.at).toBe("2026-12-17T10:00:00Z");
    expect(runs[0]?.lastAt).toBe("2026-12-17T10:01:10Z");
    expect(runs[3]?.first.latched).toBe(true);
  });
});
