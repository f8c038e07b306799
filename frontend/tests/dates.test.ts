import { describe, expect, it } from "vitest";
import { checkArat } from "../src/lib/scales";
import { clockProblem, dayProblem, parseDay } from "../src/lib/time";
import { checkRange, checkSlot } from "../src/lib/validation";

describe("dates and times typed in one format (YYYY-MM-DD, HH:MM 24-hour)", () => {
  it("accepts the ISO day and the 24-hour time, and names what is wrong with anything else", () => {
    expect(dayProblem("2026-12-17")).toBe("");
    expect(dayProblem(" 2026-12-17 ")).toBe("");
    expect(parseDay(" 2026-12-17 ")?.getDate()).toBe(17);
    expect(dayProblem("")).toBe("enter a date (YYYY-MM-DD)");
    expect(dayProblem("12/17/2026")).toBe('write the date as YYYY-MM-DD, e.g. 2026-12-17 (not "12/17/2026")');
    expect(dayProblem("17.12.2026")).toContain("YYYY-MM-DD");
    expect(dayProblem("2026-02-31")).toBe("2026-02-31 is not a day of the calendar");
    expect(clockProblem("14:30")).toBe("");
    expect(clockProblem("9:05")).toBe("");
    expect(clockProblem("")).toBe("enter a time (HH:MM, 24-hour)");
    expect(clockProblem("2:30 PM")).toBe('write the time as HH:MM on the 24-hour clock, e.g. 14:30 (not "2:30 PM")');
    expect(clockProblem("24:00")).toBe("24:00 is not a time of day (00:00 to 23:59)");
  });

  it("puts each problem under its own field in the booking, the range and the scales", () => {
    const slot = checkSlot({ date: "12/17/2026", time: "2:30 PM", duration_min: "30" });
    expect(slot.ok).toBe(false);
    if (!slot.ok) {
      expect(slot.errors.date).toContain("YYYY-MM-DD");
      expect(slot.errors.time).toContain("HH:MM");
    }
    const booked = checkSlot({ date: "2026-12-17", time: "14:30", duration_min: "30" });
    expect(booked.ok && new Date(booked.value.starts_at).getHours()).toBe(14);
    const now = new Date(2026, 11, 17, 15, 0);
    const range = checkRange({ flexion_deg: ["80", "80", "80", "80", "80"], extension_deg: ["5", "5", "5", "5", "5"],
      method: "goniometer, active", date: "2026-12-17", time: "25:00" }, now);
    expect(!range.ok && range.errors).toEqual({ measured_time: "25:00 is not a time of day (00:00 to 23:59)" });
    const scale = checkArat({ date: "2026-13-01", time: "10:00", notes: "", total: "30" }, now);
    expect(!scale.ok && scale.errors.assessed_at).toBe("2026-13-01 is not a day of the calendar");
  });
});
